#!/usr/bin/env python3
# Multi-seed spread: adaptive_cases over plant seeds (default 11-16) x 11 cases x 5 holds
# of the second sequence; totals, worst error, misses per hold (error / switch-only), with the
# issue's fixed switch window (16 mm waiver) and with switches counted while holding (the fmpy
# suite's metric, the example's "alternative reading" line).
# Build first: cargo build -p clutch-control --release --examples. Env overrides as in the example.
import subprocess, re, sys
import os
B = os.path.join(os.environ.get("CARGO_TARGET_DIR", "target"), "release/examples/adaptive_cases")
seeds = [int(s) for s in sys.argv[1:]] or [11, 12, 13, 14, 15, 16]
ok = n = 0; held = 0; worst = (0, None); miss = [0]*5; err_miss = [0]*5; sw_miss=[0]*5
for s in seeds:
    out = subprocess.run([B, str(s)], capture_output=True, text=True).stdout
    for line in out.splitlines():
        m = re.match(r"alternative reading.*: (\d+)/\d+", line)
        if m: held += int(m.group(1))
        if not line.startswith("["): continue
        case = line.split()[0]
        cells = line.split("|")[1].split()
        # cells like 0.028/ 0 -> tokens: "0.028/" "0" or "0.028/" "15w"
        toks = re.findall(r"(\d+\.\d+)/\s*(\d+)([*w ]?)", line.split("|")[1])
        for i, (e, sw, f) in enumerate(toks):
            e = float(e); sw = float(sw); n += 1
            if f == "*":
                miss[i] += 1
                if e >= 0.2: err_miss[i] += 1
                else: sw_miss[i] += 1
            else: ok += 1
            if e > worst[0]: worst = (e, (s, case, i))
print(f"SPREAD {ok}/{n} (while holding: {held}/{n}) worst {worst[0]:.3f} mm at {worst[1]}; misses per hold {miss} (err {err_miss}, sw-only {sw_miss})")

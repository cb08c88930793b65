#!/usr/bin/env python3
"""Ablation of the adaptive controller's mechanisms in the Rust spread.

For each mechanism, runs `adaptive_cases` (11 load cases x 5 holds of the second clutch sequence per
plant seed) with that one mechanism switched off (through the example's SET overrides) and
compares, seed by seed, the holds on target (< 0.2 mm, < 5 switches/s while holding) with the full
adaptive controller. A mechanism earns its place when the paired mean loss per seed exceeds twice
its standard error (the seed-to-seed scatter of the difference).

Build first: cargo build -p clutch-control --release --examples
Usage: scripts/ablation.py [first_seed last_seed] (default 11 34); SET=ref_preview=0.03 for the preview
"""
import json, math, os, re, subprocess, sys
from concurrent.futures import ThreadPoolExecutor

B = os.path.join(os.environ.get("CARGO_TARGET_DIR", "target"), "release/examples/adaptive_cases")
# Each mechanism switched off (or set to the value named), as flat parameters (see env_overrides in
# control/tests/plant_sim). x3_average off also switches off what needs the averaged air (the
# boundary layer, the rest prediction): alone it is a contradictory setting the controller refuses.
ABLATIONS = {
    "full": "",
    "adapt_moving": "adapt_moving=0",
    "adapt_move_v_max (0.06)": "adapt_move_v_max=0.06",
    "adapt_gain (0.05)": "adapt_gain=0.05",
    "adapt_param": "adapt_param=0",
    "adapt_stop_tol (0.5 mm)": "adapt_stop_tol=0.5e-3",
    "ramp_band_scale (1)": "ramp_band_scale=1",
    "rest_predict": "rest_predict=0",
    "adapt_integral_force": "adapt_integral_force=0",
    "correction_pulse": "correction_pulse=0",
    "sp_memory": "sp_memory=0",
    "x3_track": "x3_track=0",
    "x3_average": "x3_average=0,boundary_layer=0,boundary_layer_leave=0,rest_predict=0",
    "boundary_layer leave (= enter)": "boundary_layer_leave=0",
    "boundary_layer": "boundary_layer=0,boundary_layer_leave=0",
    "adapt_integral": "adapt_integral=0",
}


def run(settings, seed):
    # SET from the caller's environment (e.g. SET=ref_preview=0.03) applies to every run.
    base = os.environ.get("SET", "")
    env = dict(os.environ, SET=",".join(x for x in (base, settings) if x))
    out = subprocess.run([B, str(seed)], capture_output=True, text=True, env=env, check=True).stdout
    held = int(re.search(r"alternative reading.*: (\d+)/\d+", out).group(1))
    worst = float(re.search(r"total \d+/\d+, worst ([\d.]+) mm", out).group(1))
    return held, worst


def main():
    a, b = (int(sys.argv[1]), int(sys.argv[2])) if len(sys.argv) > 2 else (11, 34)
    seeds = list(range(a, b + 1))
    res = {}
    with ThreadPoolExecutor(max_workers=os.cpu_count()) as ex:
        for name, env in ABLATIONS.items():
            res[name] = list(ex.map(lambda s: run(env, s), seeds))
            print(f"  {name}: {sum(h for h, _ in res[name])}", file=sys.stderr, flush=True)
    base = [h for h, _ in res["full"]]
    n = 55 * len(seeds)
    rows = []
    for name, r in res.items():
        held = [h for h, _ in r]
        d = [x - y for x, y in zip(base, held)]
        mean = sum(d) / len(d)
        sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1)) if len(d) > 1 else 0.0
        se = sd / math.sqrt(len(d))
        rows.append({"mechanism off": name, "holds on target": sum(held), "of": n,
                     "worst mm": max(w for _, w in r), "loss per seed": round(mean, 3),
                     "standard error": round(se, 3), "earns its place": name != "full" and mean > 2 * se})
    print(json.dumps({"seeds": [a, b], "rows": rows}, indent=1))


if __name__ == "__main__":
    main()

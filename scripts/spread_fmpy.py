#!/usr/bin/env python3
# fmpy spread over several sensor-noise seeds: the 37 load cases of
# tests/python/test_adaptive.py (3x3x3 grid + 10 draws), the adaptive controller (cosim.ADAPTIVE),
# two clutch sequences each, the 4 holds of the second measured as the suite measures them, with the
# plant's noise seed varied (the suite itself uses 11). Prints the holds on target (< 0.2 mm and
# < 5 switches/s while holding) and the same counted from each hold's second sample, per seed and in
# total. Run after `cargo xtask package --no-win64`, with the repo's venv:
#   .venv/bin/python scripts/spread_fmpy.py 11 12 13 14 15 16
# With --preview: the adaptive controller with a 30 ms reference preview (cosim.ADAPTIVE_PREVIEW).
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import cosim  # noqa: E402
import test_adaptive as ta  # noqa: E402

args = sys.argv[1:]
preview = "--preview" in args  # the adaptive controller with its reference preview (cosim.ADAPTIVE_PREVIEW)
controller = cosim.ADAPTIVE_PREVIEW if preview else cosim.ADAPTIVE
seeds = [int(s) for s in args if s != "--preview"] or [11]
total = total_held = n_total = 0
misses = {f"{sp * 1e3:.0f} mm": 0 for _, _, sp in ta.HOLDS}
for seed in seeds:
    ok = held = n = 0
    worst = 0.0
    for sc in ta.CASES:
        for r in ta._holds(ta._run(sc, controller, seed)):
            n += 1
            on = ta._on_target(r)
            ok += on
            misses[f"{r['to'] * 1e3:.0f} mm"] += not on
            held += ta._on_target(r, "held_sw")
            worst = max(worst, r["err"])
    print(f"noise seed {seed}: {ok}/{n} on target ({held}/{n} from the hold's second sample), "
          f"worst steady error {worst * 1e3:.3f} mm", flush=True)
    total += ok
    total_held += held
    n_total += n
print(f"TOTAL {total}/{n_total} on target ({total_held}/{n_total} from the hold's second sample); "
      f"misses per hold: {misses}")

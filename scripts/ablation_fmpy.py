#!/usr/bin/env python3
"""Ablation of the adaptive controller's mechanisms in the fmpy spread over sensor-noise seeds.

The 37 load cases of tests/python/test_adaptive.py, two clutch sequences each, the 4 holds of the
second; per mechanism (switched off through its FMU parameter) and noise seed the holds on target
(< 0.2 mm, < 5 switches/s while holding), paired with the full adaptive controller seed by seed.
Run after `cargo xtask package --no-win64`, with the repo's venv:
  .venv/bin/python scripts/ablation_fmpy.py [seeds...]   (default 11-16)
"""
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import cosim  # noqa: E402
import test_adaptive as ta  # noqa: E402

ABLATIONS = {
    "full": {},
    "ramp_band_scale (1)": {"ramp_band_scale": 1.0},
    "adapt_integral_force": {"adapt_integral_force": False},
    "correction_pulse": {"correction_pulse": False},
    "x3_track": {"x3_track": False},
    "boundary_layer leave (= enter)": {"boundary_layer_leave": 0.0},
}


def one(job):
    name, seed = job
    controller = {**cosim.ADAPTIVE, **ABLATIONS[name]}
    ok = fixed = 0
    worst = 0.0
    for sc in ta.CASES:
        for r in ta._holds(ta._run(sc, controller, seed)):
            ok += ta._on_target(r)
            fixed += ta._on_target(r, "fixed_sw")
            worst = max(worst, r["err"])
    return name, seed, ok, fixed, worst


def main():
    seeds = [int(s) for s in sys.argv[1:]] or list(range(11, 17))
    only = os.environ.get("ABLATIONS")
    names = [n for n in ABLATIONS if not only or n == "full" or n in only.split(",")]
    jobs = [(n, s) for n in names for s in seeds]
    res = {}
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as ex:
        for name, seed, ok, fixed, worst in ex.map(one, jobs):
            res[(name, seed)] = (ok, fixed, worst)
            print(f"  {name} seed {seed}: {ok} ({fixed} fixed window), worst {worst * 1e3:.3f} mm",
                  file=sys.stderr, flush=True)
    rows = []
    n = 4 * len(ta.CASES) * len(seeds)
    for name in names:
        d = [res[("full", s)][0] - res[(name, s)][0] for s in seeds]
        mean = sum(d) / len(d)
        se = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d)) if len(d) > 1 else 0.0
        rows.append({"mechanism off": name, "holds on target": sum(res[(name, s)][0] for s in seeds),
                     "fixed window": sum(res[(name, s)][1] for s in seeds), "of": n,
                     "worst mm": round(max(res[(name, s)][2] for s in seeds) * 1e3, 3),
                     "loss per seed": round(mean, 3), "standard error": round(se, 3),
                     "earns its place": name != "full" and mean > 2 * se})
    print(json.dumps({"seeds": seeds, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()

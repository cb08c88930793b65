"""Ablation of the adaptive controller's mechanisms in the fmpy spread over sensor-noise seeds:
`python -m clutchsim.experiments.ablation_fmpy [seeds...]` (default 11-16), after
`cargo xtask package --no-win64`; ABLATIONS=name,... in the environment runs only those.

The 37 load cases of the fmpy suite (adaptive_spread.CASES), two clutch sequences each, the 4 holds
of the second; per mechanism (switched off through its FMU parameter) and noise seed the holds on
target (< 0.2 mm, < 5 switches/s while holding), paired with the full adaptive controller seed by
seed. One line per (mechanism, seed) as it finishes (stderr), then the table as JSON.
"""

from __future__ import annotations

import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor

from .. import scenarios
from .adaptive_spread import CASES, holds, on_target, run_case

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
    controller = {**scenarios.preset("adaptive"), **ABLATIONS[name]}
    ok = fixed = 0
    worst = 0.0
    for sc in CASES:
        for r in holds(run_case(sc, controller, seed)):
            ok += on_target(r)
            fixed += on_target(r, "fixed_sw")
            worst = max(worst, r["err"])
    return name, seed, ok, fixed, worst


def main(argv=None) -> int:
    seeds = [int(s) for s in (sys.argv[1:] if argv is None else argv)] or list(range(11, 17))
    only = os.environ.get("ABLATIONS")
    names = [n for n in ABLATIONS if not only or n == "full" or n in only.split(",")]
    jobs = [(n, s) for n in names for s in seeds]
    print(f"{len(jobs)} jobs of {2 * len(CASES)} co-simulated sequences each on {os.cpu_count()} processes",
          file=sys.stderr, flush=True)
    res = {}
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as ex:
        for k, (name, seed, ok, fixed, worst) in enumerate(ex.map(one, jobs)):
            res[(name, seed)] = (ok, fixed, worst)
            print(f"  [{k + 1}/{len(jobs)}] {name} seed {seed}: {ok} ({fixed} fixed window), worst {worst * 1e3:.3f} mm",
                  file=sys.stderr, flush=True)
    rows = []
    n = 4 * len(CASES) * len(seeds)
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
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Ablation of the adaptive controller's mechanisms in the Rust spread:
`python -m clutchsim.experiments.ablation [first_seed last_seed]` (default 11 34); SET=ref_preview=0.03
in the environment for the preview.

For each mechanism, runs `adaptive_cases` (11 load cases x 5 holds of the second clutch sequence per
plant seed) with that one mechanism switched off (through the example's SET overrides) and
compares, seed by seed, the holds on target while holding (< 0.2 mm, < 5 switches/s) with the full
adaptive controller. A mechanism earns its place when the paired mean loss per seed exceeds twice
its standard error (the seed-to-seed scatter of the difference). Prints one line per mechanism as
it finishes (stderr), then the table as JSON.
"""

from __future__ import annotations

import json
import math
import os
import sys
from concurrent.futures import ThreadPoolExecutor

from . import rust_spread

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


def run(settings: str, seed: int) -> tuple[int, float]:
    """(holds on target while holding, worst steady error [mm]) of one seed."""
    rows = rust_spread.holds(rust_spread.run(seed, settings))
    return sum(h["on_target_while_holding"] for h in rows), max(h["ss_err"] for h in rows) * 1e3


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    a, b = (int(args[0]), int(args[1])) if len(args) > 1 else (11, 34)
    seeds = list(range(a, b + 1))
    rust_spread.build()
    res = {}
    with ThreadPoolExecutor(max_workers=os.cpu_count()) as ex:
        for k, (name, settings) in enumerate(ABLATIONS.items()):
            res[name] = list(ex.map(lambda s: run(settings, s), seeds))
            print(f"  [{k + 1}/{len(ABLATIONS)}] {name}: {sum(h for h, _ in res[name])} holds on target",
                  file=sys.stderr, flush=True)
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
                     "worst mm": round(max(w for _, w in r), 3), "loss per seed": round(mean, 3),
                     "standard error": round(se, 3), "earns its place": name != "full" and mean > 2 * se})
    print(json.dumps({"seeds": [a, b], "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

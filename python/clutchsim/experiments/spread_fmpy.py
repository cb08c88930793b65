"""fmpy spread over sensor-noise seeds: `python -m clutchsim.experiments.spread_fmpy [--preview] [seeds...]`
(default 11), after `cargo xtask package --no-win64`.

The 37 load cases of the fmpy suite (adaptive_spread.CASES: 3x3x3 grid + 10 draws), the adaptive
preset (with --preview: adaptive_preview, the 30 ms reference preview), two clutch sequences each,
the 4 holds of the second measured as the suite measures them, with the plant's noise seed varied
(the suite itself uses 11). Prints the holds on target (< 0.2 mm and < 5 switches/s while holding)
and the same counted from each hold's second sample, per seed and in total; a progress bar over
the cases on stderr.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

from .. import figures, scenarios
from .adaptive_spread import CASES, HOLDS, holds, on_target, run_case


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    preview = "--preview" in args
    controller = scenarios.preset("adaptive_preview" if preview else "adaptive")
    seeds = [int(s) for s in args if s != "--preview"] or [11]
    total = total_held = n_total = 0
    misses = {f"{sp * 1e3:.0f} mm": 0 for _, _, sp in HOLDS}
    for seed in seeds:
        ok = held = n = 0
        worst = 0.0
        for sc in tqdm(CASES, desc=f"noise seed {seed}", unit="case", file=sys.stderr, leave=False):
            for r in holds(run_case(sc, controller, seed)):
                n += 1
                on = on_target(r)
                ok += on
                misses[f"{r['to'] * 1e3:.0f} mm"] += not on
                held += on_target(r, "held_sw")
                worst = max(worst, r["err"])
        print(f"noise seed {seed}: {ok}/{n} on target ({held}/{n} from the hold's second sample), "
              f"worst steady error {worst * 1e3:.3f} mm", flush=True)
        total += ok
        total_held += held
        n_total += n
    print(f"TOTAL {total}/{n_total} on target ({total_held}/{n_total} from the hold's second sample); "
          f"misses per hold: {misses}")
    figures.record("fmpy_spread", seeds=seeds, preview=preview, on_target=total, holds=n_total,
                   from_second_sample=total_held, misses=misses)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How often the adaptive controller opens a valve while it tracks the 16 -> 8 mm ramp, and how often
at the 8 mm hold's first sample (the ramp's last step of x1*), in the fmpy spread (adaptive_spread:
37 load cases, second sequence): `python -m clutchsim.experiments.ramp_openings [seeds...]`
(default 11), after `cargo xtask package --no-win64`.

An opening at the hold's first sample is counted as the hold's (two switches in its 0.2 s: 10/s),
and a causal controller sees that sample as one more ramp sample. One line per noise seed, a
progress bar over the cases on stderr.
"""

from __future__ import annotations

import sys

import numpy as np
from tqdm import tqdm

from .. import scenarios
from .adaptive_spread import CASES, run_case


def second_ramp() -> tuple[float, float]:
    """The second sequence's ramp [s] (4.3-5.3 s); the hold at 8 mm starts at its end."""
    seq = scenarios.scenario("clutch_sequence")
    t0, t1 = next((a, b) for a, b, sp in seq.segments() if sp is None)
    return seq.duration + t0, seq.duration + t1


def main(argv=None) -> int:
    seeds = [int(s) for s in (sys.argv[1:] if argv is None else argv)] or [11]
    ramp = second_ramp()
    adaptive = scenarios.preset("adaptive")
    tot_open = tot_samples = tot_first = tot_holds = 0
    for seed in seeds:
        opens = samples = first = 0
        for sc in tqdm(CASES, desc=f"noise seed {seed}", unit="case", file=sys.stderr, leave=False):
            res = run_case(sc, adaptive, seed)
            i0, i1 = (int(np.searchsorted(res.t, t - 1e-9)) for t in ramp)  # i1: the hold's first row
            for k in ("valve_supply", "valve_exhaust"):
                v = res[k].astype(bool)
                opened = v[i0:i1] & ~v[i0 - 1:i1 - 1]  # a valve opens at ramp row i0..i1-1
                opens += int(np.count_nonzero(opened))
                first += int(v[i1] and not v[i1 - 1])
            samples += i1 - i0
        print(f"noise seed {seed}: {opens} openings on {samples} ramp samples ({100 * opens / samples:.2f} % of samples); "
              f"a valve opens at the 8 mm hold's first sample in {first}/{len(CASES)} cases", flush=True)
        tot_open += opens
        tot_samples += samples
        tot_first += first
        tot_holds += len(CASES)
    print(f"TOTAL {100 * tot_open / tot_samples:.2f} % of ramp samples open a valve; "
          f"the hold's first sample in {tot_first}/{tot_holds}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

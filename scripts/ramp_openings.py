#!/usr/bin/env python3
# How often the adaptive controller opens a valve while it tracks the 16 -> 8 mm ramp, and how
# often at the 8 mm hold's first sample (the ramp's last step of x1*), in the fmpy co-simulation of
# tests/python/test_adaptive.py (37 load cases, second sequence: ramp samples 4.300-5.299 s, hold from
# 5.300 s). An opening at the hold's first sample is counted as the hold's (two switches in its 0.2 s:
# 10/s), and a causal controller sees that sample as one more ramp sample. Run after
# `cargo xtask package --no-win64`, with the repo's venv:
#   .venv/bin/python scripts/ramp_openings.py 11 12 13 14 15 16
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import cosim  # noqa: E402
import test_adaptive as ta  # noqa: E402

RAMP = (4.3, 5.3)  # the second sequence's ramp [s]; its hold at 8 mm starts at 5.3 s

seeds = [int(s) for s in sys.argv[1:]] or [11]
tot_open = tot_samples = tot_first = tot_holds = 0
for seed in seeds:
    opens = samples = first = 0
    for sc in ta.CASES:
        res = ta._run(sc, cosim.ADAPTIVE, seed)
        i0, i1 = (int(np.searchsorted(res.t, t - 1e-9)) for t in RAMP)  # i1: the hold's first row
        for k in ("valve_supply", "valve_exhaust"):
            v = res[k].astype(bool)
            opened = v[i0:i1] & ~v[i0 - 1:i1 - 1]  # a valve opens at ramp row i0..i1-1
            opens += int(np.count_nonzero(opened))
            first += int(v[i1] and not v[i1 - 1])
        samples += i1 - i0
    print(f"noise seed {seed}: {opens} openings on {samples} ramp samples ({100 * opens / samples:.2f} % of samples); "
          f"a valve opens at the 8 mm hold's first sample in {first}/{len(ta.CASES)} cases", flush=True)
    tot_open += opens
    tot_samples += samples
    tot_first += first
    tot_holds += len(ta.CASES)
print(f"TOTAL {100 * tot_open / tot_samples:.2f} % of ramp samples open a valve; "
      f"the hold's first sample in {tot_first}/{tot_holds}")

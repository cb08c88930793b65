"""Multi-seed Rust spread: `python -m clutchsim.experiments.spread [seeds...]` (default 11-16).

adaptive_cases over plant seeds x 11 cases x 5 holds of the second sequence: holds on target (the
fixed switch window, with the 16 mm waiver) and while holding (switches counted from settling, the
fmpy suite's metric), the worst error and where, misses per hold (by error / by switches only).
`SET=name=value,...` in the environment overrides flat parameters (e.g. SET=ref_preview=0.03).
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor

from .. import figures
from . import rust_spread


def main(argv=None) -> int:
    seeds = [int(s) for s in (sys.argv[1:] if argv is None else argv)] or [11, 12, 13, 14, 15, 16]
    rust_spread.build()
    ok = n = held = 0
    worst = (0.0, None)
    miss, err_miss, sw_miss = [0] * 5, [0] * 5, [0] * 5
    with ThreadPoolExecutor(max_workers=os.cpu_count()) as ex:
        for seed, result in zip(seeds, ex.map(rust_spread.run, seeds)):
            rows = rust_spread.holds(result)
            seed_ok = sum(h["on_target"] for h in rows)
            print(f"  plant seed {seed}: {seed_ok}/{len(rows)} on target", file=sys.stderr, flush=True)
            for case in result["cases"]:
                for i, h in enumerate(case["holds"]):
                    n += 1
                    held += h["on_target_while_holding"]
                    if h["on_target"]:
                        ok += 1
                    else:
                        miss[i] += 1
                        if h["ss_err"] >= 0.2e-3:
                            err_miss[i] += 1
                        else:
                            sw_miss[i] += 1
                    if h["ss_err"] > worst[0]:
                        worst = (h["ss_err"], (seed, case["scale"], i))
    print(f"SPREAD {ok}/{n} (while holding: {held}/{n}) worst {worst[0] * 1e3:.3f} mm at {worst[1]}; "
          f"misses per hold {miss} (err {err_miss}, sw-only {sw_miss})")
    figures.record("rust_spread", seeds=seeds, set=os.environ.get("SET", ""), on_target=ok, holds=n,
                   while_holding=held, worst=worst[0], misses=miss)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The adaptive controller's spread in the fmpy co-simulation: the load cases, the runs and the
per-hold figures that tests/python/test_adaptive.py asserts on and the experiment tools
(spread_fmpy, ablation_fmpy, ramp_openings) count over more noise seeds.

Noisy sensors, the plant's clutch load Kl, Ll, Ml each scaled within +/-30 % of the controller's
nominal; two clutch sequences back to back, the first learns, the holds of the second are measured.
"""

from __future__ import annotations

import itertools

import numpy as np

from .. import master, metrics, scenarios


def _second_sequence_holds():
    """The holds of the second sequence: (t0, t1, set point); the 0.1 s hold at 6 mm that opens the
    sequence is the end of the previous sequence's last hold and is not counted."""
    d = scenarios.scenario("clutch_sequence").duration
    return [(d + t0, d + t1, sp) for t0, t1, sp in scenarios.sequence_segments() if sp is not None]


HOLDS = _second_sequence_holds()  # 3.1-3.8 s at 24 mm, 3.8-4.3 s at 16 mm, 5.3-5.5 s at 8 mm, 5.5-6 s at 6 mm
SS_WINDOW = 0.1
SWITCH_WINDOW = 0.2


def _cases():
    grid = [tuple(c) for c in itertools.product((0.7, 1.0, 1.3), repeat=3)]
    rng = np.random.default_rng(0x5EED_0008)
    draws = [tuple(float(v) for v in rng.uniform(0.7, 1.3, 3)) for _ in range(10)]
    return grid + draws


CASES = _cases()


def run_case(scale, controller, noise_seed=11):
    """Two clutch sequences with the plant's load scaled by `scale` (Kl, Ll, Ml) and noisy sensors."""
    load = {k: v * s for (k, v), s in zip(scenarios.NOMINAL_LOAD.items(), scale)}
    plant = {**load, **scenarios.NOISY_SENSORS, "noise_seed": noise_seed}
    return master.cosimulate(reference=scenarios.clutch_sequences, t_end=6.0, controller=controller, plant=plant)


def holds(res):
    """Per hold of the second sequence: steady error, switch rates (while holding, fixed window,
    from the hold's second sample) and settling time."""
    rows = []
    h = float(np.median(np.diff(res.t)))
    for t0, t1, sp in HOLDS:
        rows.append({
            "to": sp,
            "err": metrics.steady_error(res, t0, t1, sp, SS_WINDOW),
            "sw": metrics.holding_switch_rate(res, t0, t1, sp, SWITCH_WINDOW),
            "fixed_sw": metrics.holding_switch_rate(res, t0, t1, sp, SWITCH_WINDOW, from_arrival=False),
            # The hold from its second sample, the first at which the controller sees x1* held
            # (at the first, x1* has moved: by a step, or by the 8 mm hold's ramp's last step).
            "held_sw": metrics.holding_switch_rate(res, t0 + h, t1, sp, SWITCH_WINDOW),
            "settle": metrics.settling_time(res, t0, t1, sp),
        })
    return rows


def on_target(r, sw="sw"):
    """< 0.2 mm and < 5 switches/s by the switch count `sw` ("sw", "fixed_sw" or "held_sw")."""
    return r["err"] < metrics.TOL and r[sw] < 5.0

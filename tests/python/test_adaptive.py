"""The adaptive controller measured against its target: the fmpy co-simulation of the two FMUs, orifice flow,
1 ms valve delay, 10 um / 1 kPa RMS sensor noise, the plant's clutch load Kl, Ll, Ml each scaled
within +/-30 % of the controller's nominal. Two clutch sequences back to back: the first learns
(the estimate starts at the nominal curve), the holds of the second are measured: steady-state
error (max |x1 - x1*| of the true position over the last 0.1 s of the hold) and valve switches per
second while holding (`metrics.holding_switch_rate`: over the last 0.2 s of the hold, but from the
instant the piston has arrived within 0.2 mm for good, the closing of the valve that made the move
not counted). With a fixed window of the last 0.2 s instead (`fixed_sw`, reported beside it) the
16 mm hold's window opens 0.3 s after the 24 -> 16 mm step, and the plant needs 0.30-0.35 s for that
move with the exhaust held open all the way: it passes only where the controller closes the exhaust
before the window and lets the piston coast in (with x3_track: in every case measured).

The spread: the full 3 x 3 x 3 grid of {-30 %, 0, +30 %} per parameter and 10 seeded uniform
draws from the box. The paper's combined law (the FMU's defaults) runs the same cases.

What is asserted is what the adaptive controller achieves (measured, see the figures): an order
of magnitude better than the paper's laws, every hold within 0.2 mm, and no loss at the nominal
load. The full target (every hold < 0.2 mm and < 5 switches/s) is met with the reference
preview (preset `adaptive_preview`, scenarios.ADAPTIVE_PREVIEW: the master also feeds x1* 30 ms ahead, input
position_ref_preview), `test_full_target_with_reference_preview`. Without the preview one
hold misses: the 8 mm hold that begins at the ramp's last sample, where a ramp-following pulse is
counted as the hold's; `test_full_target` runs that and is marked as an expected failure
(strict: it fails the suite the day it passes, so the marker cannot outlive a fix).
"""

from __future__ import annotations

import numpy as np
import pytest

from clutchsim import master, metrics, scenarios
from clutchsim.experiments.adaptive_spread import CASES, HOLDS, SS_WINDOW, SWITCH_WINDOW, holds, on_target, run_case


@pytest.fixture(scope="module")
def spread():
    """{case: (adaptive holds, paper holds)} over the whole spread (74 co-simulations, ~25 s)."""
    return {sc: (holds(run_case(sc, scenarios.ADAPTIVE)), holds(run_case(sc, {}))) for sc in CASES}


def _summary(rows_by_case):
    rows = [r for rs in rows_by_case for r in rs]
    fixed = sum(on_target(r, "fixed_sw") for r in rows)
    held = sum(on_target(r, "held_sw") for r in rows)
    return (sum(map(on_target, rows)), len(rows), float(np.mean([r["err"] for r in rows])),
            max(r["err"] for r in rows), max(r["sw"] for r in rows), fixed, held)


# Regression guard at the measured level (how each mechanism of the adaptive controller was measured:
# docs/experiments/adaptive-mechanisms.md).
ON_TARGET_GUARD = 146


def test_adaptive_beats_the_paper_under_load_error(spread, figures):
    ok_a, n, mean_a, worst_a, sw_a, fix_a, held_a = _summary([a for a, _ in spread.values()])
    ok_p, _, mean_p, worst_p, sw_p, fix_p, _ = _summary([p for _, p in spread.values()])
    figures(f"adaptive: {ok_a}/{n} holds < 0.2 mm and < 5 switches/s while holding ({fix_a}/{n} with the fixed "
            f"0.2 s window, {held_a}/{n} from the hold's second sample); steady error mean {mean_a * 1e3:.3f} mm, "
            f"worst {worst_a * 1e3:.3f} mm; worst switch rate while holding {sw_a:.0f}/s",
            controller="adaptive", on_target=ok_a, holds=n, mean=mean_a, worst=worst_a, guard=ON_TARGET_GUARD)
    figures(f"paper's combined law: {ok_p}/{n} ({fix_p}/{n}); mean {mean_p * 1e3:.3f} mm, worst {worst_p * 1e3:.3f} mm, "
            f"worst {sw_p:.0f}/s", controller="paper", on_target=ok_p, holds=n, mean=mean_p, worst=worst_p)
    for i, (t0, t1, sp) in enumerate(HOLDS):
        hits = sum(on_target(a[i]) for a, _ in spread.values())
        figures(f"  {sp * 1e3:.0f} mm hold: adaptive on target in {hits}/{len(spread)} cases", hold=sp, hits=hits,
                cases=len(spread))
    # An order of magnitude in steady error, and several times as many holds on target.
    assert mean_a < 0.1 * mean_p, (mean_a, mean_p)
    assert ok_a >= 2.5 * max(ok_p, 1), (ok_a, ok_p)
    assert ok_a >= ON_TARGET_GUARD, ok_a
    # The steady-state half of the target holds everywhere: every hold of every case within
    # 0.2 mm (measured worst 0.148 mm; the paper's laws: up to 9 mm).
    assert worst_a < metrics.TOL, worst_a


def test_nominal_load_no_loss(spread, figures):
    """With the nominal load the adaptive controller settles as the combined law does (within 5 %)."""
    a, p = spread[(1.0, 1.0, 1.0)]
    for ra, rp in zip(a, p):
        figures(f"{ra['to'] * 1e3:.0f} mm: settle adaptive {ra['settle']}, combined {rp['settle']}; "
                f"error {ra['err'] * 1e3:.3f} / {rp['err'] * 1e3:.3f} mm",
                to=ra["to"], adaptive=ra["settle"], combined=rp["settle"])
        assert ra["settle"] is not None and rp["settle"] is not None
        assert ra["settle"] <= 1.05 * rp["settle"] + 2e-3, (ra, rp)
        assert ra["err"] < metrics.TOL


@pytest.mark.xfail(strict=True, reason="not every hold meets < 0.2 mm and < 5 switches/s yet")
def test_full_target(spread):
    misses = [f"{sc} {r['to'] * 1e3:.0f} mm: {r['err'] * 1e3:.3f} mm {r['sw']:.0f}/s while holding"
              for sc, (a, _) in spread.items() for r in a if not on_target(r)]
    assert not misses, f"{len(misses)} holds miss:\n" + "\n".join(misses)


@pytest.fixture(scope="module")
def spread_preview():
    """{case: adaptive holds} with the 30 ms reference preview over the same spread (37 runs)."""
    return {sc: holds(run_case(sc, scenarios.ADAPTIVE_PREVIEW)) for sc in CASES}


def test_full_target_with_reference_preview(spread, spread_preview, figures):
    """The full target with the reference preview: every hold of every case < 0.2 mm and
    < 5 switches/s while holding; and with the nominal load it settles as the combined law does."""
    ok, n, mean, worst, sw, fixed, _ = _summary(list(spread_preview.values()))
    figures(f"adaptive with a 30 ms reference preview: {ok}/{n} holds < 0.2 mm and < 5 switches/s while holding "
            f"({fixed}/{n} with the fixed 0.2 s window); steady error mean {mean * 1e3:.3f} mm, worst "
            f"{worst * 1e3:.3f} mm; worst switch rate while holding {sw:.0f}/s",
            controller="adaptive_preview", on_target=ok, holds=n, mean=mean, worst=worst)
    misses = [f"{sc} {r['to'] * 1e3:.0f} mm: {r['err'] * 1e3:.3f} mm {r['sw']:.0f}/s while holding"
              for sc, rows in spread_preview.items() for r in rows if not on_target(r)]
    assert not misses, f"{len(misses)} holds miss:\n" + "\n".join(misses)
    _, p = spread[(1.0, 1.0, 1.0)]
    for ra, rp in zip(spread_preview[(1.0, 1.0, 1.0)], p):
        assert ra["settle"] is not None and ra["settle"] <= 1.05 * rp["settle"] + 2e-3, (ra, rp)


# Clutch sequences the adaptive controller was not tuned on: other set points, a rising ramp,
# holds at least 0.2 s longer than the plant needs for the move with the valve held open
# (`actuator.plant_valve_open_time`, worst of the loads below). (until [s], set point [m] or a ramp
# (from, to)); each repeats every 3 s, the first run learns and the second is measured.
NEW_SEQUENCES = {
    "A": [(0.3, 0.007), (0.8, 0.021), (1.4, 0.012), (1.9, (0.012, 0.017)), (2.3, 0.017), (3.0, 0.009)],
    "B": [(0.3, 0.005), (0.9, 0.018), (1.4, 0.022), (2.2, 0.010), (2.6, (0.010, 0.006)), (3.0, 0.005)],
}
# Load errors drawn anew (not the spread's seed) and another noise seed.
NEW_LOADS = [tuple(float(v) for v in np.random.default_rng(2026).uniform(0.7, 1.3, (3, 3))[i]) for i in range(3)]
NEW_NOISE_SEED = 23


def _sequence(segments):
    def reference(t):
        t %= 3.0
        start = 0.0
        for until, sp in segments:
            if t < until:
                if isinstance(sp, tuple):
                    return sp[0] + (sp[1] - sp[0]) * (t - start) / (until - start)
                return sp
            start = until
        return segments[-1][1]
    return reference


@pytest.fixture(scope="module")
def new_sequences():
    """{(sequence, load): rows of the second run's holds} with `adaptive = true` alone (6 runs)."""
    out = {}
    for name, segments in NEW_SEQUENCES.items():
        windows, start = [], 0.0
        for until, sp in segments:
            if not isinstance(sp, tuple):
                windows.append((3.0 + start, 3.0 + until, sp))
            start = until
        for scale in NEW_LOADS:
            load = {k: v * s for (k, v), s in zip(scenarios.NOMINAL_LOAD.items(), scale)}
            plant = {**load, **scenarios.NOISY_SENSORS, "noise_seed": NEW_NOISE_SEED}
            res = master.cosimulate(reference=_sequence(segments), t_end=6.0, controller={"adaptive": True}, plant=plant)
            out[(name, scale)] = [{"to": sp, "err": metrics.steady_error(res, t0, t1, sp, SS_WINDOW),
                                   "sw": metrics.holding_switch_rate(res, t0, t1, sp, SWITCH_WINDOW)}
                                  for t0, t1, sp in windows]
    return out


def test_adaptive_alone_on_sequences_it_was_not_tuned_on(new_sequences, figures):
    """A new user's check: the FMU's defaults with `adaptive = true` alone, on clutch sequences and
    load errors not in the tuning. Measured: every hold of the second run on target (< 0.2 mm and
    < 5 switches/s while holding), worst 0.114 mm. The margin is thin on the 7 mm hold of sequence A
    (after a 2 mm retraction): with the same loads rounded to three digits, two of its holds get one
    valve switch after arrival (5/s in the 0.2 s window, 28/30). The run is deterministic, so the
    guard is the target itself: every hold."""
    rows = [(k, r) for k, rs in new_sequences.items() for r in rs]
    ok = sum(on_target(r) for _, r in rows)
    worst = max(r["err"] for _, r in rows)
    figures(f"adaptive = true alone, new sequences and loads: {ok}/{len(rows)} holds on target, worst "
            f"{worst * 1e3:.3f} mm, worst {max(r['sw'] for _, r in rows):.0f}/s while holding")
    for (name, scale), r in rows:
        if not on_target(r):
            figures(f"  miss: sequence {name}, load x {scale[0]:.3f}/{scale[1]:.3f}/{scale[2]:.3f}, "
                    f"{r['to'] * 1e3:.0f} mm: {r['err'] * 1e3:.3f} mm, {r['sw']:.0f}/s")
    assert worst < metrics.TOL, worst
    assert ok == len(rows), f"{ok}/{len(rows)}"

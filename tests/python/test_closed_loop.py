"""The controller and the actuator co-simulated (master.CoSimulation, Gauss-Seidel, fixed steps).

Every run checks what must hold for any controller (metrics.invariant_violations: valves never
both open, no fault, finite signals, 0 <= x1 <= stroke, P0 <= p <= PS with the orifice law).
Speed is measured against the physical bounds: |dx3*|/(R*T0*Umax) with the ideal law, the plant's
own valve-held-open time with the orifice law (venting is flow-limited, so that bound is longer).
"""

import numpy as np
import pytest

from clutchsim import actuator, master, metrics, scenarios

LAW_IDS = {0: "combined", 1: "local", 2: "global"}
DEACT_IDS = {0: "none", 1: "lyapunov", 2: "position", 3: "hysteresis"}
FLOW_IDS = {0: "ideal", 1: "orifice"}
# The speed targets are asserted for the laws meant to move across the stroke: the combined law
# (the paper's proposal) and the global law. The local law w1 alone is only locally stable by
# design (section II of the paper); its figures are printed, not asserted.
FAST_LAWS = (0, 2)
SPEED_MARGIN = 1.2
# Full strokes and the clutch sequence's moves, by flow law: measured at most 1.04x the bound with
# the ideal valves and 1.02x with the orifice valves (docs/results.md); asserted with 2 % over that.
MOVE_MARGIN = {0: 1.06, 1: 1.04}
# The parameter grids the tests share.
EVERY_LAW = pytest.mark.parametrize("law", [0, 1, 2], ids=LAW_IDS.get)
# The position band of the paper (2) and the product's band with hysteresis (3).
BAND_DEACTIVATIONS = pytest.mark.parametrize("deact", [2, 3], ids=DEACT_IDS.get)
BOTH_FLOW_LAWS = pytest.mark.parametrize("flow_model", [0, 1], ids=FLOW_IDS.get)


def steps(cases):
    """Parametrizes over set-point steps from x0 to x1 [m], given (and named) in mm."""
    return pytest.mark.parametrize("x0, x1", [(a * 1e-3, b * 1e-3) for a, b in cases],
                                   ids=[f"{a:g}mm-{b:g}mm" for a, b in cases])


def _bound(x_from, x_to, flow_model, load=scenarios.NOMINAL_LOAD):
    """The physical bound the requirements compare against for this flow law [s].

    Ideal law: |dx3*|/(R*T0*Umax), the requirement's bound (it ignores the valve dead time and the
    piston's inertia, which dominate short moves). Orifice law: the plant's valve-open time.
    """
    if flow_model == 0:
        return metrics.ideal_bound(x_from, x_to, load=load)
    return actuator.plant_valve_open_time(x_from, x_to, 1, load)


def _plant_bound(x_from, x_to, flow_model, load=scenarios.NOMINAL_LOAD):
    """The larger of the ideal bound and what the plant itself needs with the valve held open:
    the fair bound for moves of any size."""
    return max(metrics.ideal_bound(x_from, x_to, load=load), actuator.plant_valve_open_time(x_from, x_to, flow_model, load))


def _assert_physical(res):
    assert metrics.invariant_violations(res) == []


# The set point of every step test steps at this time [s].
STEP_TIME = 0.05


def _step(x0, x1, t_end, law, deact, flow_model):
    """The closed loop through a set-point step from x0 to x1 [m] at STEP_TIME, run to t_end [s],
    its invariants checked."""
    res = master.cosimulate(reference=scenarios.step_reference(x0, x1, STEP_TIME), t_end=t_end,
                            controller={"law": law, "deactivation": deact}, plant={"flow_model": flow_model})
    _assert_physical(res)
    return res


# ------------------------------------------------------------------------------------------------
# Steps across the stroke in both directions


STEP_3MM = [(a, a + 3.0) for a in (2.0, 5.0, 8.0, 11.0, 14.0, 17.0, 21.0)]
STEP_3MM = STEP_3MM + [(b, a) for a, b in STEP_3MM]


@EVERY_LAW
@BAND_DEACTIVATIONS
@steps(STEP_3MM)
def test_3mm_step_ideal(x0, x1, law, deact, figures):
    # The paper's requirement: within 0.2 mm of the set point within 0.1 s. With the ideal law
    # that is physically possible only where the plant itself, valve held open, gets there in
    # 0.1 s / 1.2 (the 2 <-> 5 mm steps need ~111-118 ms): there the 1.2x bound applies instead.
    res = _step(x0, x1, 0.45, law, deact, flow_model=0)
    settle = metrics.settling_time(res, STEP_TIME, res.t[-1], x1)
    plant_time = actuator.plant_valve_open_time(x0, x1, 0)
    limit = 0.1 if plant_time <= 0.1 / SPEED_MARGIN else SPEED_MARGIN * max(plant_time, metrics.ideal_bound(x0, x1))
    figures(f"settle {'never' if settle is None else f'{settle * 1e3:.0f} ms'} (limit {limit * 1e3:.0f} ms; "
            f"plant valve-open {plant_time * 1e3:.0f} ms, ideal bound {metrics.ideal_bound(x0, x1) * 1e3:.0f} ms)",
            settle=settle, limit=limit, plant_time=plant_time, margin=SPEED_MARGIN, guarded=law in FAST_LAWS)
    if law in FAST_LAWS:
        assert settle is not None and settle <= limit


FULL_STROKE = [(1.0, 24.0), (24.0, 1.0), (0.5, 24.5), (24.5, 0.5)]


@BOTH_FLOW_LAWS
@EVERY_LAW
@BAND_DEACTIVATIONS
@steps(FULL_STROKE)
def test_full_stroke(x0, x1, law, deact, flow_model, figures):
    # Ideal law: against |x3*(end) - x3*(start)|/(R*T0*Umax). Orifice law: against the time the plant
    # needs with the right valve held open (retracting takes ~2.4x longer than extending).
    res = _step(x0, x1, 1.0 if flow_model == 0 else 1.8, law, deact, flow_model)
    settle = metrics.settling_time(res, STEP_TIME, res.t[-1], x1)
    bound = _bound(x0, x1, flow_model)
    figures(f"settle {'never' if settle is None else f'{settle * 1e3:.0f} ms ({settle / bound:.2f}x)'}, "
            f"bound {bound * 1e3:.0f} ms", flow_model=flow_model, settle=settle, bound=bound,
            margin=MOVE_MARGIN[flow_model], guarded=law in FAST_LAWS)
    if law in FAST_LAWS:
        assert settle is not None and settle <= MOVE_MARGIN[flow_model] * bound, f"{settle / bound:.3f}x"


# ------------------------------------------------------------------------------------------------
# Holds: with the nominal load and position deactivation the piston must come to rest inside the
# band and the valves must stop switching. "Position deactivation" is the product's rule, position
# with hysteresis (deactivation 3, the default). The paper's plain 0.04 mm band (deactivation 2)
# is narrower than one 1 ms pulse moves the piston (0.01-0.06 mm), so it chatters in some holds,
# exactly the trade-off the paper reports (its Fig. 7): there accuracy is asserted and the switch
# rate is printed. The local law w1 alone limit-cycles 0.3-0.4 mm around the far end of the stroke
# (24 mm): it is only locally stable by design, so its figures are printed, not asserted.

HOLDS = [(20.0, 4.0), (22.0, 10.0), (4.0, 16.0), (1.0, 24.0)]
QUIET_DEACTIVATION = 3


@BOTH_FLOW_LAWS
@EVERY_LAW
@BAND_DEACTIVATIONS
@steps(HOLDS)
def test_hold_is_quiet_and_accurate(x0, x1, law, deact, flow_model, figures):
    t_end = STEP_TIME + 2.0 * _plant_bound(x0, x1, flow_model) + 0.6  # the move, then a hold of at least 0.6 s
    res = _step(x0, x1, t_end, law, deact, flow_model)
    t1 = res.t[-1]
    err = metrics.steady_error(res, STEP_TIME, t1, x1, window=0.2)
    rate = metrics.valve_transitions_per_second(res, t1 - 0.2, t1)
    figures(f"last 0.2 s: max |error| {err * 1e3:.3f} mm, {rate:.0f} valve switches/s")
    if law in FAST_LAWS:
        assert err < metrics.TOL, f"steady-state error {err * 1e3:.3f} mm"
        if deact == QUIET_DEACTIVATION:
            assert rate == 0.0, f"valves still switching in the hold: {rate:.0f} switches/s"


# ------------------------------------------------------------------------------------------------
# Start states spread over the operating region (the plant starts at rest at x_from)


@BOTH_FLOW_LAWS
@pytest.mark.parametrize("x_from", [0.5, 4.0, 9.0, 14.0, 19.0, 24.5], ids=lambda v: f"from{v:g}mm")
@pytest.mark.parametrize("x_to", [6.0, 16.0, 23.0], ids=lambda v: f"to{v:g}mm")
def test_start_states(x_from, x_to, flow_model, figures):
    x0, x1 = x_from * 1e-3, x_to * 1e-3
    res = master.cosimulate(reference=lambda t: x1, t_end=1.6, start_position=x0, plant={"flow_model": flow_model})
    _assert_physical(res)
    settle = metrics.settling_time(res, 0.0, res.t[-1], x1)
    bound = _plant_bound(x0, x1, flow_model) if abs(x1 - x0) > metrics.TOL else 0.0
    figures(f"default controller: settle {'never' if settle is None else f'{settle * 1e3:.0f} ms'}, "
            f"bound {bound * 1e3:.0f} ms, final error {metrics.steady_error(res, 0, res.t[-1], x1) * 1e3:.3f} mm")
    # The valve-open bound ignores braking: a short move overshoots and, with the orifice law, has
    # to vent back slowly (14 -> 16 mm: ~1.6x). 1.2x is required for moves over 3 mm, 2x below.
    margin = SPEED_MARGIN if abs(x1 - x0) > 3e-3 else 2.0
    assert settle is not None and settle <= margin * bound


# ------------------------------------------------------------------------------------------------
# The clutch sequence: every law with every deactivation, both flow laws


@BOTH_FLOW_LAWS
@EVERY_LAW
@pytest.mark.parametrize("deact", [0, 1, 2, 3], ids=DEACT_IDS.get)
def test_clutch_sequence(law, deact, flow_model, figures):
    res = master.cosimulate(controller={"law": law, "deactivation": deact}, plant={"flow_model": flow_model})
    figures(_assert_sequence(res, law, deact, MOVE_MARGIN[flow_model]), law=law, deact=deact, flow_model=flow_model,
            margin=MOVE_MARGIN[flow_model], guarded=law in FAST_LAWS, segments=metrics.segment_figures(res))


def _assert_sequence(res, law, deact, margin=SPEED_MARGIN):
    """The clutch-sequence requirements; returns the figures."""
    _assert_physical(res)
    rows = metrics.segment_figures(res)
    # every hold ends within 0.2 mm, for the laws that move across the stroke, with every rule
    if law in FAST_LAWS:
        for r in rows:
            if r["to"] is not None:
                assert r["steady_error"] < metrics.TOL, f"{r['to'] * 1e3:.0f} mm hold: {r['steady_error'] * 1e3:.3f} mm"
        for r in rows:
            if r["to"] is not None and abs(r["to"] - r["from"]) > metrics.TOL:
                bound = max(r["ideal_bound"], r["valve_open_time"])
                assert r["settle"] is not None and r["settle"] <= margin * bound, f"{r['to'] * 1e3:.0f} mm: {r['settle'] / bound:.3f}x"
        if deact == QUIET_DEACTIVATION:
            # the holds are quiet once settled (the last 0.1 s of every hold)
            for r in rows:
                if r["to"] is not None:
                    assert r["switch_rate"] == 0.0, f"{r['to'] * 1e3:.0f} mm hold: {r['switch_rate']:.0f} sw/s"
    return metrics.compact_figures(rows)


@pytest.mark.parametrize("load_error", [0.0, 0.25])
@pytest.mark.parametrize("law", [0, 2], ids=LAW_IDS.get)
def test_single_precision(law, load_error, figures):
    """precision = 1: the controller in f32, the ECU firmware's arithmetic. The same
    requirements as in double precision, and the same settling within 5 ms per move."""
    load = {k: v * (1.0 + load_error) for k, v in scenarios.NOMINAL_LOAD.items()}
    runs = {}
    for precision in (0, 1):
        res = master.cosimulate(controller={"law": law, "precision": precision}, plant={"flow_model": 1, **load})
        if load_error == 0.0:
            figures(f"precision {precision}: " + _assert_sequence(res, law, QUIET_DEACTIVATION))
        else:
            _assert_physical(res)
        runs[precision] = metrics.segment_figures(res)
    for a, b in zip(runs[0], runs[1]):
        if a["to"] is not None and a["settle"] is not None and b["settle"] is not None:
            assert abs(a["settle"] - b["settle"]) <= 5e-3, (a, b)
        if a["to"] is not None and load_error == 0.0:
            assert abs(a["steady_error"] - b["steady_error"]) < 0.05e-3, (a, b)


def test_switch_counter_matches_applied_commands():
    # With 1 ms steps (= Ts) the controller's switch counter counts exactly the transitions the
    # plant receives, so either can be used for switch rates.
    res = master.cosimulate(controller={"deactivation": 0})
    for t0, t1 in ((0.1, 0.8), (1.3, 2.3), (2.5, 3.0)):
        assert metrics.valve_transitions_per_second(res, t0, t1) == pytest.approx(
            metrics.switches_per_second(res, t0, t1), abs=2.0 / (t1 - t0))


# ------------------------------------------------------------------------------------------------
# Communication step: 0.5 ms and 5 ms against 1 ms (the controller samples at its Ts = 1 ms)


@BOTH_FLOW_LAWS
def test_communication_steps(flow_model, figures):
    plant = {"flow_model": flow_model}
    runs = {h: master.cosimulate(h=h, plant=plant) for h in (0.5e-3, 1e-3, 5e-3)}
    for h, res in runs.items():
        _assert_physical(res)
        figures(f"h = {h * 1e3:g} ms:\n" + metrics.format_figures(metrics.segment_figures(res)))
    # 0.5 ms: the controller takes the same samples with the same inputs, and the plant's
    # integrator steps on its own grid whatever the communication points: the same run, bit for
    # bit (test_half_step_bit_identical runs the other scenarios).
    half, one = runs[0.5e-3], runs[1e-3]
    dx = np.max(np.abs(half["position_true"][::2] - one["position_true"]))
    assert dx == 0.0, dx
    for k in ("valve_supply", "valve_exhaust"):
        assert np.array_equal(half[k][::2], one[k])
    assert half["switch_count"][-1] == one["switch_count"][-1]
    # 5 ms: the plant only sees the command of the last sample in each step, so the control is
    # coarser: stable and physical, every hold within 0.5 mm, moves within 2x the bound.
    coarse = runs[5e-3]
    for r in metrics.segment_figures(coarse):
        if r["to"] is None:
            continue
        assert r["steady_error"] < 0.5e-3
        if abs(r["to"] - r["from"]) > 0.5e-3:
            settle = metrics.settling_time(coarse, r["t0"], r["t1"], r["to"], tol=0.5e-3)
            assert settle is not None and settle <= 2.0 * max(r["ideal_bound"], r["valve_open_time"])
    figures(f"0.5 ms vs 1 ms: max |dx1| = {dx:.2e} m, switches {one['switch_count'][-1]:.0f} both")


# The sliding regimes (the global law with the plain position band, the local law, no
# deactivation), the adaptive controller with sensor noise, a load error: 0.5 ms and 1 ms steps
# give the same valve decision in every sample and the same plant outputs to the bit.
HALF_STEP_SCENARIOS = {
    "global-position": ({"law": 2, "deactivation": 2}, {}),
    "local-position": ({"law": 1, "deactivation": 2}, {}),
    "combined-none-ideal": ({"deactivation": 0}, {"flow_model": 0}),
    "global-lyapunov-load+30%": ({"law": 2, "deactivation": 1}, "load+0.3"),
    "adaptive-noise-load-20%": ({"adaptive": True}, "noise-load-0.2"),
}


@pytest.mark.parametrize("name", list(HALF_STEP_SCENARIOS))
def test_half_step_bit_identical(name, figures):
    ctrl, plant = HALF_STEP_SCENARIOS[name]
    if plant == "load+0.3":
        plant = scenarios.scaled_load(0.3)
    elif plant == "noise-load-0.2":
        plant = {**scenarios.scaled_load(-0.2), "position_noise": 1e-5, "pressure_noise": 1e3, "noise_seed": 3}
    half = master.cosimulate(h=0.5e-3, controller=ctrl, plant=plant)
    one = master.cosimulate(h=1e-3, controller=ctrl, plant=plant)
    for k in ("valve_supply", "valve_exhaust", "position_true", "position", "pressure"):
        assert np.array_equal(half[k][::2], one[k]), k
    figures(f"{name}: 0.5 ms and 1 ms bit-identical over {len(one['valve_supply'])} samples, {one['switch_count'][-1]:.0f} switches")


# ------------------------------------------------------------------------------------------------
# Load-model error: the plant's Kl, Ll, Ml 20-30 % off the controller's (nominal) ones.
# Known limitation (design note): without integral action the paper's laws may stop 1-8 mm off or
# chatter; only what must hold for any controller is asserted, the errors are printed.


@pytest.mark.parametrize("load_error", [-0.3, -0.2, 0.2, 0.3], ids=lambda v: f"load{v:+.0%}")
@EVERY_LAW
@BAND_DEACTIVATIONS
def test_load_model_error(load_error, law, deact, figures):
    res = master.cosimulate(controller={"law": law, "deactivation": deact}, plant=scenarios.scaled_load(load_error))
    _assert_physical(res)  # includes: valves never both open, no fault, inside the stroke, P0..PS
    rows = metrics.segment_figures(res)
    figures(metrics.compact_figures(rows), load_error=load_error, law=law, segments=rows)

"""Sensors gone bad in the closed loop: the position or pressure measurement the
controller FMU receives is NaN/Inf, out of range, stuck or spiking for 50 ms, once in the middle of
a hold and once in the middle of a move. The corruption is injected between the plant's sensor
outputs and the controller's inputs (master.CoSimulation's `sensor` hook); the plant is untouched.

Expected of the controller FMU, for every fault it detects: it reports it (output `fault` true,
`fault_code` nonzero, `mode` 3), holds both valves closed while it does, clears the fault when the
signals recover and then brings the piston to the set point within 0.2 mm.

What the controller detects, and these tests assert: NaN/Inf (only with nan_is_sensor_fault = true;
otherwise NaN is refused with fmi2Error, which fmpy raises), position outside [-pos_margin,
stroke + pos_margin], pressure outside [p_min, p_max], pressure bit-identical for stuck_samples
samples while a valve is open, position stuck while a valve is open away from the end stops, and
single-sample jumps larger than max_position_jump / max_pressure_jump inside the plausible range.
A stuck measurement in a hold (valves closed, piston still) is no evidence of anything: it must
leave the hold alone.

Row i of a result is the controller's sample at t_i = i*h (taken with the measurement at t_i).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Real, fmi2ValueReference

from clutchsim import master, metrics

H = 1e-3
T_END = 1.0
X_FROM, X_TO = 0.010, 0.016
T_STEP = 0.05
WINDOW = 0.05  # duration of each corruption [s]
TOL = metrics.TOL  # 0.2 mm
RECOVERY_SAMPLES = 10  # the controller's recovery_samples parameter (default)
STUCK_SAMPLES = 20  # stuck_samples (default)
HOLD_T0 = 0.5  # the hold window starts here (the move is over by ~0.2 s)

# Fault codes (control crate FaultCode).
POSITION_INVALID, PRESSURE_INVALID, POSITION_OUT_OF_RANGE, PRESSURE_OUT_OF_RANGE, PRESSURE_STUCK = 1, 2, 3, 4, 6
FAULT_MODE = 3


def reference(t: float) -> float:
    return X_FROM if t < T_STEP else X_TO


def run(sensor=None, controller=None, t_end=T_END):
    with master.CoSimulation(reference, t_end=t_end, h=H, controller=controller, start_position=X_FROM,
                            sensor=sensor) as sim:
        sim.initialize()
        sim.run()
        return sim.result()


def rows(t0: float, t1: float) -> slice:
    return slice(int(round(t0 / H)), int(round(t1 / H)))


@pytest.fixture(scope="module")
def windows():
    """The two 50 ms windows, from an undisturbed run: the middle of the move (around the time
    the piston crosses half the step, a valve open) and the middle of the hold."""
    res = run()
    x, t = res["position_true"], res.t
    cross = t[np.argmax((t > T_STEP) & (x >= (X_FROM + X_TO) / 2))]
    move = (round(cross - WINDOW / 2, 3), round(cross + WINDOW / 2, 3))
    w = rows(*move)
    sup, exh = res["valve_supply"].astype(bool), res["valve_exhaust"].astype(bool)
    assert np.all(sup[w] | exh[w]), "the move window must be a move (a valve open)"
    hold = (HOLD_T0, HOLD_T0 + WINDOW)
    h = rows(hold[0] - 0.05, hold[1] + 0.05)
    assert np.all(np.abs(x[h] - X_TO) <= TOL) and not np.any(sup[h] | exh[h]), \
        "the hold window must be a hold (settled, valves closed)"
    assert not np.any(res["fault"].astype(bool)), "no fault without corruption"
    return {"move": move, "hold": hold}


# ------------------------------------------------------------------------------------------------
# Corruptions: sensor(t, position, pressure) -> (position, pressure), active on [t0, t1)

def replace(t0, t1, position=None, pressure=None):
    def sensor(t, pos, pres):
        if t0 <= t < t1:
            return (pos if position is None else position), (pres if pressure is None else pressure)
        return pos, pres
    return sensor


def stuck(t0, t1, which):
    held = {}

    def sensor(t, pos, pres):
        if t0 <= t < t1:
            held.setdefault("v", (pos, pres))
            return (held["v"][0], pres) if which == "position" else (pos, held["v"][1])
        return pos, pres
    return sensor


def spikes(t0, t1, which, jump, every=0.01):
    """Single-sample jumps by `jump` every `every` seconds inside the window (the first at t0)."""
    k = int(round(every / H))

    def sensor(t, pos, pres):
        i = int(round((t - t0) / H))
        if t0 <= t < t1 and i % k == 0:
            return (pos + jump, pres) if which == "position" else (pos, pres + jump)
        return pos, pres
    return sensor


# ------------------------------------------------------------------------------------------------
# Checks

def check_fault_handling(res, t0, t1, codes, detect_within=0, whole_window=True):
    """The fault is reported within `detect_within` samples of t0 with one of `codes`, held (if
    `whole_window`) to the end of the window, valves closed whenever it is reported, cleared after
    the window, and the piston then reaches the set point within 0.2 mm. Returns figures."""
    fault, code, mode = res["fault"].astype(bool), res["fault_code"].astype(int), res["mode"].astype(int)
    sup, exh = res["valve_supply"].astype(bool), res["valve_exhaust"].astype(bool)
    i0, i1 = rows(t0, t1).start, rows(t0, t1).stop
    assert not np.any(fault[:i0]), "no fault before the corruption"
    first = i0 + int(np.argmax(fault[i0:i1])) if np.any(fault[i0:i1]) else None
    assert first is not None, f"no fault reported during the corruption [{t0}, {t1}) s"
    assert first - i0 <= detect_within, f"fault reported {first - i0} samples after the onset (at most {detect_within})"
    assert set(np.unique(code[fault])) <= set(codes), f"fault codes {np.unique(code[fault])}, expected {codes}"
    if whole_window:
        assert np.all(fault[first:i1]), "the fault must be reported as long as the signal is bad"
    # While reported: fault mode, both valves closed.
    assert np.all(mode[fault] == FAULT_MODE), f"mode while faulted: {np.unique(mode[fault])}"
    assert np.all(code[fault] != 0) and np.all(code[~fault] == 0), "fault_code nonzero exactly while fault"
    assert not np.any(sup[fault] | exh[fault]), "a valve was open while the fault was reported"
    assert not np.any(sup & exh), "both valves open"
    # Recovery: the fault clears after the window...
    after = np.flatnonzero(~fault[i1:])
    assert after.size, "the fault never cleared"
    cleared = i1 + int(after[0])
    assert cleared - i1 <= RECOVERY_SAMPLES + 5, f"fault cleared {cleared - i1} samples after the signal recovered"
    assert not np.any(fault[cleared:]), "the fault came back after recovery"
    # ...and the piston reaches the set point within 0.2 mm and stays.
    x, ref = res["position_true"], res.ref
    err = np.abs(x - ref)
    within = np.flatnonzero(err[cleared:] <= TOL)
    assert within.size, f"the piston never came back within {TOL * 1e3} mm (final error {err[-1] * 1e3:.3f} mm)"
    tail = rows(T_END - 0.1, T_END)
    assert np.all(err[tail] <= TOL), f"not within {TOL * 1e3} mm at the end (max {err[tail].max() * 1e3:.3f} mm)"
    return {"detected_ms": (first - i0) * H * 1e3, "cleared_ms": (cleared - i1) * H * 1e3,
            "back_within_tol_ms": within[0] * H * 1e3, "final_error_mm": err[-1] * 1e3}


def check_harmless(res):
    """An undetectable corruption must at least not harm: no fault, no both-open, set point held."""
    assert not np.any(res["valve_supply"].astype(bool) & res["valve_exhaust"].astype(bool))
    err = np.abs(res["position_true"] - res.ref)
    tail = rows(T_END - 0.1, T_END)
    assert np.all(err[tail] <= TOL), f"not within {TOL * 1e3} mm at the end (max {err[tail].max() * 1e3:.3f} mm)"
    assert np.all((res["position_true"] >= 0) & (res["position_true"] <= metrics.STROKE))


NAN_ON = {"nan_is_sensor_fault": True}

# (name, corruption factory(t0, t1), controller parameters, accepted fault codes)
IMMEDIATE = [
    ("position NaN", lambda a, b: replace(a, b, position=math.nan), NAN_ON, [POSITION_INVALID]),
    ("pressure NaN", lambda a, b: replace(a, b, pressure=math.nan), NAN_ON, [PRESSURE_INVALID]),
    ("position +Inf", lambda a, b: replace(a, b, position=math.inf), NAN_ON, [POSITION_INVALID]),
    ("pressure -Inf", lambda a, b: replace(a, b, pressure=-math.inf), NAN_ON, [PRESSURE_INVALID]),
    ("position above the stroke", lambda a, b: replace(a, b, position=metrics.STROKE + 5e-3), None, [POSITION_OUT_OF_RANGE]),
    ("position below 0", lambda a, b: replace(a, b, position=-5e-3), None, [POSITION_OUT_OF_RANGE]),
    ("pressure above 12 bar", lambda a, b: replace(a, b, pressure=15e5), None, [PRESSURE_OUT_OF_RANGE]),
    ("pressure below 0.5 bar", lambda a, b: replace(a, b, pressure=0.2e5), None, [PRESSURE_OUT_OF_RANGE]),
]


@pytest.mark.parametrize("where", ["hold", "move"])
@pytest.mark.parametrize("name,make,params,codes", IMMEDIATE, ids=[c[0] for c in IMMEDIATE])
def test_invalid_or_out_of_range_measurement_is_a_fault(windows, figures, where, name, make, params, codes):
    t0, t1 = windows[where]
    res = run(make(t0, t1), params)
    f = check_fault_handling(res, t0, t1, codes, detect_within=0)
    figures(f"{name} in the {where} [{t0}, {t1}) s: detected after {f['detected_ms']:.0f} ms, cleared "
            f"{f['cleared_ms']:.0f} ms after recovery, within 0.2 mm {f['back_within_tol_ms']:.0f} ms later, "
            f"final error {f['final_error_mm']:.3f} mm")


def test_stuck_pressure_during_a_move_is_a_fault(windows, figures):
    """Pressure frozen while a valve is open: detected after stuck_samples samples. With the
    valves closed by the fault the stuck pressure is no longer evidence, so the controller may
    retry after recovery_samples (the fault need not cover the whole window)."""
    t0, t1 = windows["move"]
    res = run(stuck(t0, t1, "pressure"))
    f = check_fault_handling(res, t0, t1, [PRESSURE_STUCK], detect_within=STUCK_SAMPLES + 1, whole_window=False)
    figures(f"pressure stuck in the move [{t0}, {t1}) s: detected after {f['detected_ms']:.0f} ms, "
            f"within 0.2 mm {f['back_within_tol_ms']:.0f} ms after the fault cleared, final error {f['final_error_mm']:.3f} mm")


@pytest.mark.parametrize("which", ["position", "pressure"])
def test_stuck_measurement_during_a_hold_is_harmless(windows, which):
    """In a hold the valves are closed and the piston still: a frozen measurement is not evidence
    of anything (and cannot be detected); it must not disturb the hold."""
    t0, t1 = windows["hold"]
    res = run(stuck(t0, t1, which))
    check_harmless(res)
    assert not np.any(res["fault"].astype(bool))


def test_nan_is_refused_with_an_error_by_default(windows):
    """Without nan_is_sensor_fault a NaN measurement is refused with fmi2Error: fmpy raises."""
    t0, t1 = windows["hold"]
    with master.CoSimulation(reference, t_end=T_END, h=H, start_position=X_FROM,
                            sensor=replace(t0, t1, position=math.nan)) as sim:
        sim.initialize()
        with pytest.raises(FMICallException) as e:
            sim.run()
        assert e.value.status == 3  # fmi2Error
        assert abs(sim.i * H - t0) < H / 2, "refused at the first corrupted sample"


@pytest.mark.parametrize("flag,status", [(True, 1), (False, 3)])
def test_nan_status_depends_on_nan_is_sensor_fault(flag, status):
    """fmi2SetReal(position = NaN): fmi2Warning with nan_is_sensor_fault, fmi2Error without."""
    with master.CoSimulation(reference, t_end=0.01, h=H, controller={"nan_is_sensor_fault": flag},
                            start_position=X_FROM) as sim:
        sim.initialize()
        sim.run(until=2)
        s = sim.ctrl.slave
        vr = (fmi2ValueReference * 1)(sim.ctrl.vrs["position"])
        val = (fmi2Real * 1)(math.nan)
        if status == 3:
            with pytest.raises(FMICallException) as e:
                s.fmi2SetReal(s.component, vr, 1, val)
            assert e.value.status == status
        else:
            assert s.fmi2SetReal(s.component, vr, 1, val) == status
            s.doStep(2 * H, H)
            assert sim.ctrl.boolean("fault")[0] and sim.ctrl.integer("fault_code")[0] == POSITION_INVALID


# ------------------------------------------------------------------------------------------------
# Stuck position while moving, spikes inside the plausible range (the plausibility checks)

def test_stuck_position_during_a_move_is_a_fault(windows):
    t0, t1 = windows["move"]
    res = run(stuck(t0, t1, "position"))
    check_fault_handling(res, t0, t1, codes=range(1, 100), detect_within=30, whole_window=False)


SPIKES = [("position", 3e-3), ("pressure", 3e5)]


@pytest.mark.parametrize("where", ["hold", "move"])
@pytest.mark.parametrize("which,jump", SPIKES, ids=[s[0] for s in SPIKES])
def test_spikes_are_a_fault(windows, where, which, jump):
    """Single-sample jumps (3 mm / 300 kPa, inside the plausible range) every 10 ms for 50 ms."""
    t0, t1 = windows[where]
    res = run(spikes(t0, t1, which, jump), None)
    check_fault_handling(res, t0, t1, codes=range(1, 100), detect_within=0, whole_window=False)


@pytest.mark.parametrize("where", ["hold", "move"])
@pytest.mark.parametrize("which,jump", SPIKES, ids=[s[0] for s in SPIKES])
def test_spikes_do_not_break_the_loop(windows, where, which, jump):
    """Whatever the controller makes of spikes, the loop must survive them."""
    t0, t1 = windows[where]
    check_harmless(run(spikes(t0, t1, which, jump), None))

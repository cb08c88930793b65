"""Each FMU alone through fmpy.simulate_fmu with input signals."""

import numpy as np
import pytest
from fmpy import simulate_fmu

from clutchsim import actuator, master, metrics
from clutchsim.scenarios import PLANT_DEFAULTS

UMAX = PLANT_DEFAULTS["Umax"]
RT0_UMAX = PLANT_DEFAULTS["R"] * PLANT_DEFAULTS["T0"] * UMAX  # x3 rate of one open valve with the ideal law [J/s]
# valve pattern: closed, supply 50 ms, closed, exhaust 50 ms, closed (the plant adds 1 ms dead time)
PATTERN = [(0.0, False, False), (0.05, True, False), (0.10, False, False), (0.20, False, True),
           (0.25, False, False), (0.40, False, False)]


def _at(r, t):
    return int(np.argmin(np.abs(r["time"] - t)))


@pytest.mark.parametrize("flow_model", [0, 1], ids=["ideal", "orifice"])
def test_actuator_valve_pattern(flow_model, figures):
    r = actuator.simulate_actuator(PATTERN, 0.4, {"flow_model": flow_model, "position_start": 0.012})
    t, x, x3, w = r["time"], r["position_true"], r["x3"], r["mass_flow"]
    # the valve dead time: a command at 50 ms acts from 51 ms to 101 ms
    closed = (t < 0.0505) | ((t > 0.1015) & (t < 0.2005)) | (t > 0.2515)
    supply = (t > 0.0515) & (t < 0.1005)
    exhaust = (t > 0.2015) & (t < 0.2505)
    assert np.all(w[closed] == 0.0)
    assert np.all(x3[t < 0.0505] == x3[0]), "no air moves before the supply valve acts"
    x3_gain = x3[_at(r, 0.15)] - x3[0]
    if flow_model == 0:
        # eq. 2: w = +-Umax exactly, so 50 ms of supply adds exactly 0.05 * R*T0*Umax
        assert np.all(w[supply] == UMAX) and np.all(w[exhaust] == -UMAX)
        assert x3_gain == pytest.approx(0.05 * RT0_UMAX, rel=1e-9)
    else:
        # filling from PS = 9.5 bar into ~4 bar is choked: the full capacity; venting to ambient
        # is limited by the chamber pressure (choked flow capacity * p/PS)
        assert np.allclose(w[supply], UMAX, rtol=1e-9)
        p = r["pressure_true"][exhaust]
        assert np.allclose(-w[exhaust], UMAX * p / metrics.PS, rtol=0.02)
    # the piston extends while air comes in, retracts while it goes out, and comes to rest
    assert x[_at(r, 0.15)] > x[0] + 2e-3
    assert x[_at(r, 0.39)] < x[_at(r, 0.19)] - 0.5e-3
    assert abs(r["velocity"][-1]) < 1e-5
    # the rest position is the equilibrium of the air left in the chamber (reading I2)
    assert metrics.x3_rest(x[-1]) == pytest.approx(x3[-1], rel=1e-4)
    assert np.all((x >= 0) & (x <= metrics.STROKE))
    figures(f"flow_model {flow_model}: 50 ms supply adds {x3_gain:.3f} J and moves "
            f"{(x[_at(r, 0.15)] - x[0]) * 1e3:.2f} mm; exhaust flow "
            f"{-w[exhaust].min() / UMAX:.2f}..{-w[exhaust].max() / UMAX:.2f} Umax; 50 ms exhaust "
            f"moves {(x[-1] - x[_at(r, 0.19)]) * 1e3:.2f} mm")


def _controller_alone(position, position_ref, pressure=None, parameters=None, stop_time=0.05):
    """ClutchController alone, inputs held constant (two rows: fmpy needs a time span)."""
    if pressure is None:
        pressure = metrics.rest_pressure(position)
    dtype = [("time", np.float64), ("position", np.float64), ("pressure", np.float64),
             ("position_ref", np.float64)]
    sig = np.array([(0.0, position, pressure, position_ref), (stop_time, position, pressure, position_ref)],
                   dtype=dtype)
    return simulate_fmu(str(master.CONTROLLER_FMU), start_values=dict(parameters or {}), input=sig,
                        output=["valve_supply", "valve_exhaust", "flow_cmd", "mode", "fault", "fault_code",
                                "velocity_est"],
                        stop_time=stop_time, output_interval=1e-3)


@pytest.mark.parametrize("law", [0, 1, 2], ids=["combined", "local", "global"])
@pytest.mark.parametrize("x, ref, expect", [
    (0.008, 0.012, "supply"), (0.016, 0.024, "supply"), (0.020, 0.014, "exhaust"), (0.012, 0.004, "exhaust"),
    (0.014, 0.014, "hold"),
], ids=["8to12", "16to24", "20to14", "12to4", "at_ref"])
def test_controller_decides_the_valve(law, x, ref, expect):
    # The piston held at rest at x (pressure of its equilibrium): below the set point the supply
    # valve must open, above it the exhaust valve; at the set point the controller holds.
    # A pressure that does not move while a valve is open is rightly a sensor fault (tested
    # below), so the stuck detector is off here: held inputs are not a physical plant.
    r = _controller_alone(x, ref, parameters={"law": law, "deactivation": 2, "stuck_samples": 0})
    s, e = r["valve_supply"].astype(bool), r["valve_exhaust"].astype(bool)
    assert not np.any(s & e)
    assert not r["fault"].any()
    if expect == "supply":
        assert np.all(s) and not np.any(e)
        assert np.all(r["flow_cmd"] == UMAX)
    elif expect == "exhaust":
        assert np.all(e) and not np.any(s)
        assert np.all(r["flow_cmd"] == -UMAX)
    else:
        assert not np.any(s | e)
        assert np.all(r["mode"] == 0)


@pytest.mark.parametrize("pressure, code", [(2.0e6, 4), (1.0e4, 4)], ids=["p_high", "p_low"])
def test_controller_fault_holds_valves_closed(pressure, code):
    # An implausible pressure measurement (outside [p_min, p_max]) is a fault: both valves closed.
    r = _controller_alone(0.008, 0.020, pressure=pressure)
    assert np.all(r["fault"]) and np.all(r["fault_code"] == code) and np.all(r["mode"] == 3)
    assert not np.any(r["valve_supply"]) and not np.any(r["valve_exhaust"])


def test_controller_position_out_of_range_is_a_fault():
    r = _controller_alone(0.030, 0.010, pressure=4e5)  # 5 mm beyond the stroke, margin 1 mm
    assert np.all(r["fault"]) and np.all(r["fault_code"] == 3)
    assert not np.any(r["valve_supply"]) and not np.any(r["valve_exhaust"])


def test_controller_stuck_pressure_detector():
    # Bit-identical pressure while the supply valve is open (a dead sensor): after stuck_samples
    # samples beyond the valve dead time the controller faults and closes both valves. Driven
    # through FMU2Slave because fmpy's input interpolation may change the last bit of a "held" input.
    f = master.Fmu(master.CONTROLLER_FMU, "stuck")
    try:
        f.slave.setupExperiment(startTime=0.0)
        f.slave.enterInitializationMode()
        x = 0.010
        f.set(position=x, pressure=metrics.rest_pressure(x), position_ref=0.016)
        f.slave.exitInitializationMode()
        codes, supply = [], []
        for i in range(40):
            f.slave.doStep(i * 1e-3, 1e-3)
            codes.append(f.integer("fault_code")[0])
            supply.append(f.boolean("valve_supply")[0])
    finally:
        f.close()
    first = codes.index(6)
    assert supply[0] and all(supply[:first])
    assert 20 <= first <= 23, first  # 20 stuck samples after the 1 ms dead time
    # while the fault holds, both valves stay closed (it recovers after recovery_samples good
    # samples: with the valve closed the unchanged pressure is no longer suspicious)
    assert not any(s for s, c in zip(supply, codes) if c == 6)
    assert codes[first:first + 5] == [6] * 5

"""The plant (ClutchActuator) as Model Exchange, FMI 2.0 and 3.0, in fmpy with CVode.

The reference is the Co-Simulation plant in the closed loop of the clutch sequence (fmpy's
FMU2Slave, our own integrator): its valve trace, one command per 1 ms communication step, is fed
as an input table to the ME plant, whose states fmpy integrates with CVode (BDF) and whose events
it handles (valve commands after the dead time, contacts). The requirement is 1e-6 m and 1 kPa.
"""

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from clutchsim import actuator, master, metrics

ARCHIVES = {"2.0": master.ACTUATOR_FMU, "3.0": master.ACTUATOR_FMU3}
# CVode's relative tolerance (the absolute tolerance is this times the FMU's state nominals:
# the stroke, its crossing velocity in 10 ms and the air of a full chamber).
RTOL = 1e-9
# What the comparisons assert: the requirement (1e-6 m, 1 kPa) would pass with a much looser
# solver; these bounds guard the measured errors (at most 1.3e-9 m and 1.1e-2 Pa, printed under
# "measured figures") with a margin of about 8.
MAX_DX1 = 1e-8  # [m]
MAX_DP = 0.1  # [Pa]


@pytest.fixture(scope="module")
def cs_run():
    """The closed loop through FMI 2.0 Co-Simulation: valve trace and plant trajectory."""
    return master.cosimulate(t_end=3.0)


def valve_table(res):
    """fmpy input table: row i holds the command applied over [t_i, t_i + h]."""
    rows = zip(res.t, res["valve_supply"].astype(bool), res["valve_exhaust"].astype(bool))
    return actuator.valve_input(rows)


@pytest.mark.parametrize("version", ARCHIVES)
def test_model_exchange_interface(version):
    path = str(ARCHIVES[version])
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "ClutchActuator"
    assert md.numberOfContinuousStates == 3
    assert md.numberOfEventIndicators == 4
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["position_true", "velocity", "x3"]


@pytest.mark.parametrize("version", ARCHIVES)
def test_model_exchange_matches_co_simulation(version, cs_run, figures):
    res = cs_run
    assert res["valve_supply"].sum() > 50 and res["valve_exhaust"].sum() > 50  # a real valve trace
    me = simulate_fmu(
        str(ARCHIVES[version]),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=RTOL,
        start_values={"position_start": res.plant_params["position_start"]},
        input=valve_table(res),
        output=["position_true", "pressure_true", "position", "velocity", "x3"],
        stop_time=3.0,
        output_interval=1e-3,
        record_events=False,
    )
    # One row per communication point (fmpy records the regular grid, after its events).
    assert len(me) == len(res.t)
    assert np.allclose(me["time"], res.t, rtol=0, atol=1e-12)
    dx1 = np.abs(me["position_true"] - res["position_true"])
    dp = np.abs(me["pressure_true"] - res["pressure_true"])
    figures(f"FMI {version} ME (CVode, rtol {RTOL:g}) vs CS over the clutch sequence: "
            f"max |dx1| = {dx1.max():.2e} m, max |dp| = {dp.max():.2e} Pa")
    assert np.ptp(res["position_true"]) > 0.015  # the sequence moves the piston over most of the stroke
    assert dx1.max() < MAX_DX1, f"max |dx1| = {dx1.max():e} m at t = {res.t[dx1.argmax()]}"
    assert dp.max() < MAX_DP, f"max |dp| = {dp.max():e} Pa at t = {res.t[dp.argmax()]}"


def test_model_exchange_versions_agree(cs_run):
    """The same binary behind both faces: the same trajectory in fmpy, to the last bit."""
    runs = [simulate_fmu(str(ARCHIVES[v]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-6,
                         input=valve_table(cs_run), output=["position_true", "pressure_true"], stop_time=0.5,
                         output_interval=1e-3) for v in ARCHIVES]
    assert runs[0].tobytes() == runs[1].tobytes()


# Valve trace into both end stops and back, with stiction and Coulomb friction: every contact
# event (stops, release, reversal, sticking) through the event indicators. (time, supply, exhaust)
STOPS_TRACE = [(0.0, False, False), (0.05, True, False), (0.4, False, False), (0.45, False, True),
               (1.2, False, False), (1.25, True, False), (1.32, False, True), (1.36, False, False),
               (1.5, True, False), (1.53, False, False), (1.6, False, True), (1.65, False, False)]
CONTACT_CASES = {
    "orifice-friction": {"flow_model": 1, "coulomb_friction": 150.0, "static_friction": 250.0},
    "ideal-friction": {"flow_model": 0, "coulomb_friction": 150.0, "static_friction": 250.0},
}


@pytest.mark.parametrize("version", ARCHIVES)
@pytest.mark.parametrize("case", CONTACT_CASES)
def test_model_exchange_contacts_match_co_simulation(version, case, figures):
    params = dict(CONTACT_CASES[case], position_start=0.01)
    cs = actuator.simulate_actuator(STOPS_TRACE, 2.0, params)
    me = simulate_fmu(str(ARCHIVES[version]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=RTOL,
                      start_values=params, input=actuator.valve_input(STOPS_TRACE),
                      output=["position_true", "pressure_true", "velocity"], stop_time=2.0, output_interval=1e-3,
                      record_events=False)
    assert len(me) == len(cs)
    x1 = cs["position_true"]
    assert x1.max() == metrics.STROKE  # held at the upper stop
    if params["flow_model"] == 0:
        assert x1.min() == 0.0  # the ideal law vents into the lower stop
    dx1 = np.abs(me["position_true"] - x1)
    dp = np.abs(me["pressure_true"] - cs["pressure_true"])
    figures(f"FMI {version} ME vs CS, {case}, into the stops: max |dx1| = {dx1.max():.2e} m, "
            f"max |dp| = {dp.max():.2e} Pa")
    assert dx1.max() < MAX_DX1, f"max |dx1| = {dx1.max():e} m at t = {cs['time'][dx1.argmax()]}"
    assert dp.max() < MAX_DP, f"max |dp| = {dp.max():e} Pa at t = {cs['time'][dp.argmax()]}"

"""The FMI 3.0 archives in fmpy: the same behaviour as FMI 2.0, to the last bit.

Both archives hold the same binary (it exports both APIs) and descriptions derived from one
source, so any difference here is a difference of the two faces of the FMI layer.
"""

import numpy as np
from fmpy import read_model_description, simulate_fmu

from clutchsim import actuator, master, metrics
from test_single_fmu import PATTERN

# Sensor noise on: its counters are part of the state that must carry over.
PLANT = {"position_noise": 5e-6, "pressure_noise": 300.0, "position_quantum": 1e-6}
SAVE_AT = 1234


def _differing(a, b, start=0):
    """Names of the signals whose bytes differ from row `start` on."""
    return [k for k in master.ALL_SIGNALS if a[k][start:].tobytes() != b[k][start:].tobytes()]


def test_same_interface_in_both_versions():
    for fmu2, fmu3 in zip((master.CONTROLLER_FMU, master.ACTUATOR_FMU), master.FMI3_PAIR):
        md2, md3 = read_model_description(str(fmu2)), read_model_description(str(fmu3))
        assert md3.fmiVersion == "3.0"
        type3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
        v2 = [(v.name, v.valueReference, type3[v.type], v.causality, v.variability, v.unit, v.description,
               v.start) for v in md2.modelVariables]
        v3 = [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit, v.description, v.start)
              for v in md3.modelVariables if v.causality != "independent"]
        assert v2 == v3
        assert md3.guid != md2.guid  # each version's token is derived from its own text


def test_actuator_alone_identical_in_both_versions():
    a = actuator.simulate_actuator(PATTERN, 0.4, {"flow_model": 1, "position_start": 0.012})
    b = actuator.simulate_actuator(PATTERN, 0.4, {"flow_model": 1, "position_start": 0.012}, fmu=master.ACTUATOR_FMU3)
    assert a.dtype.names == b.dtype.names
    assert a.tobytes() == b.tobytes()
    assert np.ptp(a["position_true"]) > 1e-3  # the valves moved the piston


def test_controller_alone_in_fmi3():
    r = simulate_fmu(str(master.CONTROLLER_FMU3), start_values={"position_ref": 0.02}, stop_time=0.05,
                     output_interval=1e-3, output=["valve_supply", "mode", "flow_cmd"])
    r2 = simulate_fmu(str(master.CONTROLLER_FMU), start_values={"position_ref": 0.02}, stop_time=0.05,
                      output_interval=1e-3, output=["valve_supply", "mode", "flow_cmd"])
    assert r.tobytes() == r2.tobytes()
    assert r["valve_supply"].any()  # 10 mm below the set point: the supply valve opens


def test_closed_loop_fmi3_bit_identical_to_fmi2(figures):
    with master.CoSimulation(plant=PLANT) as sim:
        r2 = sim.initialize().run().result()
    with master.CoSimulation(plant=PLANT, fmus=master.FMI3_PAIR) as sim:
        r3 = sim.initialize().run().result()
    assert _differing(r2, r3) == []
    assert metrics.invariant_violations(r3) == []
    figures(f"clutch sequence, FMI 3.0 pair vs FMI 2.0 pair: {len(r3.t)} rows x {len(master.ALL_SIGNALS)} "
            f"signals bit-identical, {int(r3['switch_count'][-1])} valve switches")


def test_fmi3_state_restores_in_fmi2_and_back():
    # One portable byte format for both faces: a state serialised by the FMI 3.0 pair mid-run
    # continues bit for bit in fresh FMI 2.0 instances, and the other way round.
    for source, target in ((master.FMI3_PAIR, None), (None, master.FMI3_PAIR)):
        with master.CoSimulation(plant=PLANT, fmus=source) as sim:
            sim.initialize().run(SAVE_AT)
            blobs = sim.serialize()
            a = sim.run().result()
        with master.CoSimulation(plant=PLANT, fmus=target) as fresh:
            fresh.initialize()
            fresh.deserialize(blobs, SAVE_AT)
            b = fresh.run().result()
        assert _differing(a, b, SAVE_AT) == []

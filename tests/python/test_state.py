"""Determinism of the pair: fmi2Reset reruns, and FMU state save/restore (in place and serialised
into fresh instances) reproduce the continuation bit for bit.

Sensor noise and quantisation are on, so the noise counters are part of what must be restored.
"""

import numpy as np
import pytest

from clutchsim import master, metrics

PLANT = {"position_noise": 5e-6, "pressure_noise": 300.0, "position_quantum": 1e-6}
SAVE_AT = 1234  # step index mid-run (t = 1.234 s: in the approach to the touch point)


def _identical(a, b, start=0):
    """Names of the signals that differ (exact comparison) from row `start` on."""
    return [k for k in master.ALL_SIGNALS if not np.array_equal(a[k][start:], b[k][start:])]


@pytest.mark.parametrize("flow_model", [0, 1], ids=["ideal", "orifice"])
def test_rerun_after_reset_is_identical(flow_model):
    plant = dict(PLANT, flow_model=flow_model)
    with master.CoSimulation(plant=plant) as sim:
        first = sim.initialize().run().result()
        assert metrics.invariant_violations(first) == []
        second = sim.reset().run().result()
    assert _identical(first, second) == []
    # and a fresh pair of instances agrees as well
    assert _identical(first, master.cosimulate(plant=plant)) == []


def test_get_set_fmu_state_reproduces_the_continuation():
    with master.CoSimulation(plant=PLANT) as sim:
        sim.initialize().run(SAVE_AT)
        state = sim.save()
        a = sim.run().result()
        sim.restore(state, SAVE_AT)
        b = sim.run().result()
    assert _identical(a, b, SAVE_AT) == []
    assert a["switch_count"][-1] > a["switch_count"][SAVE_AT]  # the continuation is not trivial


def test_serialized_state_into_fresh_instances():
    with master.CoSimulation(plant=PLANT) as sim:
        sim.initialize().run(SAVE_AT)
        blobs = sim.serialize()
        a = sim.run().result()
    # fresh instances, initialised from their own start values, then overwritten by the state
    with master.CoSimulation(plant=PLANT) as fresh:
        fresh.initialize()
        fresh.deserialize(blobs, SAVE_AT)
        b = fresh.run().result()
    assert _identical(a, b, SAVE_AT) == []


def test_cosimulate_on_save_hook():
    # cosimulate's public hook: save both states at t = 1.0 s, restore them after the run into
    # fresh instances and continue: the tail matches the uninterrupted run.
    saved = {}

    def on_save(ctrl, act, i):
        saved["blobs"] = tuple(bytes(f.slave.serializeFMUstate(f.slave.getFMUstate())) for f in (ctrl, act))
        saved["i"] = i

    a = master.cosimulate(save_state_at=1.0, on_save=on_save)
    with master.CoSimulation() as fresh:
        fresh.initialize()
        fresh.deserialize(saved["blobs"], saved["i"])
        b = fresh.run().result()
    assert saved["i"] == 1000
    assert _identical(a, b, saved["i"]) == []

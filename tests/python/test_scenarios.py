"""The scenarios and presets the Python side loads from `cargo xtask export` (target/fmu/*.json):
what they say, and that every preset is a set of parameters the controller FMU accepts."""

from __future__ import annotations

import pytest
from fmpy import read_model_description

from clutchsim import master, scenarios


def test_clutch_sequence_pieces():
    seq = scenarios.scenario("clutch_sequence")
    assert seq.duration == 3.0
    mm = [seq.reference(t) * 1e3 for t in (0.0, 0.5, 1.0, 1.8, 2.4, 2.9, 3.5)]
    assert mm == pytest.approx([6.0, 24.0, 16.0, 12.0, 8.0, 6.0, 6.0], abs=1e-12)
    # the ramp: 16 -> 8 mm over 1.3-2.3 s, continuous at both ends
    assert seq.reference(1.3) == 0.016 and seq.reference(2.3 - 1e-12) == pytest.approx(0.008, abs=1e-14)
    assert [s[2] for s in scenarios.sequence_segments()] == [0.024, 0.016, None, 0.008, 0.006]
    # repeated every 3 s (the learning runs)
    assert scenarios.clutch_sequences(4.8) == seq.reference(4.8 - 3.0)
    assert scenarios.clutch_sequence(4.8) == 0.006


def test_presets():
    p = scenarios.presets()
    assert list(p) == ["paper", "adaptive", "pwm_pid", "adaptive_preview"]  # the firmware's preset codes
    assert p["paper"] == {}
    assert p["adaptive"] == {"adaptive": True}
    assert p["pwm_pid"] == {"law": 3}
    assert p["adaptive_preview"] == {"adaptive": True, "ref_preview": 0.03}


@pytest.mark.parametrize("name", ["paper", "adaptive", "pwm_pid", "adaptive_preview"])
def test_every_preset_is_accepted_by_the_controller_fmu(name):
    params = {v.name: v for v in read_model_description(str(master.CONTROLLER_FMU)).modelVariables
              if v.causality == "parameter"}
    preset = scenarios.preset(name)
    assert set(preset) <= set(params), set(preset) - set(params)
    res = master.cosimulate(t_end=0.2, controller=preset)
    assert res.controller_params == preset and len(res.t) == 201

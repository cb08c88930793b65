"""The clutch sequences and the controller presets, defined once in Rust (plant/src/sequence.rs,
control/src/config.rs) and exported by `cargo xtask export` as scenarios.json and presets.json next
to the FMUs; the test scenarios built from them (steps, load errors, noisy sensors).

A scenario is a list of pieces: from the previous piece's end (0 s for the first) until `until`,
x1* = x0 + (t - start) * rate; past the last piece's end the last piece goes on. The evaluation is
the Rust one (clutch_plant::sequence::Scenario::reference), operation for operation, so both give
the same bits.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "fmu"



def _plant_defaults() -> dict[str, float]:
    """The ClutchActuator's Real parameters and their start values, from its modelDescription source."""
    xml = ET.parse(ROOT / "modelDescription" / "ClutchActuator.xml").getroot()
    return {v.get("name"): float(v.find("Real").get("start")) for v in xml.iter("ScalarVariable")
            if v.get("causality") == "parameter" and v.find("Real") is not None}


# The plant's defaults: the paper's appendix (A, P0, T0, R, V0, Umax, PS, ...) and the stroke.
PLANT_DEFAULTS = _plant_defaults()
# The appendix clutch load (eq. 17): the plant's default, and what the controller assumes by default.
NOMINAL_LOAD = {k: PLANT_DEFAULTS[k] for k in ("Kl", "Ll", "Ml")}

# Noisy sensors: 10 um RMS position noise, 1 kPa RMS pressure noise, sampled every 1 ms.
NOISY_SENSORS = {"position_noise": 10e-6, "pressure_noise": 1e3, "sensor_period": 1e-3}

# Names of the enumerated controller parameters, as the demo's command line spells them.
LAWS = {"combined": 0, "local": 1, "global": 2}
DEACTIVATIONS = {"none": 0, "lyapunov": 1, "position": 2, "hysteresis": 3}
FLOW_MODELS = {"ideal": 0, "orifice": 1}

_exports = {"dir": FMU_DIR}


def use_exports(directory: Path) -> None:
    """Load presets.json and scenarios.json from `directory` from now on (a Dask worker's copy)."""
    _exports["dir"] = Path(directory)
    _load.cache_clear()
    scenario.cache_clear()


@cache
def _load(name: str) -> dict:
    path = _exports["dir"] / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run `cargo xtask package` (or `cargo xtask export`)")
    return json.loads(path.read_text())


def export_files() -> dict[str, bytes]:
    """The exported JSON files by name (sent to remote workers with the FMUs)."""
    return {n: (_exports["dir"] / n).read_bytes() for n in ("presets.json", "scenarios.json")}


def presets() -> dict[str, dict]:
    """{preset name: ClutchController parameters that differ from the FMU's defaults}, in the
    order of Config::PRESETS (paper, adaptive, pwm_pid, adaptive_preview)."""
    return {k: dict(v) for k, v in _load("presets.json").items()}


def preset(name: str) -> dict:
    """The ClutchController parameters of one preset (a fresh dict)."""
    return presets()[name]


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    pieces: tuple  # ((until, x0, rate), ...)

    @property
    def duration(self) -> float:
        return self.pieces[-1][0]

    def reference(self, t: float) -> float:
        """x1* at t [m]."""
        start = 0.0
        last = len(self.pieces) - 1
        for i, (until, x0, rate) in enumerate(self.pieces):
            if t < until or i == last:
                return x0 + (t - start) * rate
            start = until
        raise ValueError("a scenario without pieces")

    def repeated(self, t: float) -> float:
        """x1* at t [m] with the scenario repeated every `duration` (learning runs)."""
        return self.reference(t % self.duration)

    def segments(self) -> list[tuple]:
        """(start, end, set point or None for a ramp) per piece."""
        out, start = [], 0.0
        for until, x0, rate in self.pieces:
            out.append((start, until, x0 if rate == 0.0 else None))
            start = until
        return out


@cache
def scenario(name: str) -> Scenario:
    s = _load("scenarios.json")[name]
    return Scenario(name, s["description"], tuple((p["until"], p["x0"], p["rate"]) for p in s["pieces"]))


def clutch_sequence(t: float) -> float:
    """The clutch sequence of the paper's Fig. 2, in our numbers [m] (scenario clutch_sequence)."""
    return scenario("clutch_sequence").reference(t)


def clutch_sequences(t: float) -> float:
    """The clutch sequence repeated every 3 s (learning runs: the first sequence learns)."""
    return scenario("clutch_sequence").repeated(t)


def sequence_segments() -> list[tuple]:
    """The clutch sequence's segments after the opening 6 mm hold: (start, end, set point or None
    for the ramp), for the summary table."""
    return scenario("clutch_sequence").segments()[1:]


def step_reference(x_from: float, x_to: float, t_step: float = 0.05):
    """A set point held at `x_from`, stepping to `x_to` at `t_step` (the plant starts at rest at x_from)."""

    def reference(t: float) -> float:
        return x_from if t < t_step else x_to

    return reference


def scaled_load(load_error: float) -> dict:
    """The plant's Kl, Ll, Ml scaled by 1 + load_error (the controller keeps NOMINAL_LOAD)."""
    return {k: v * (1.0 + load_error) for k, v in NOMINAL_LOAD.items()}


def __getattr__(name: str):
    # The presets by the names the tests and tools use, loaded when first asked for.
    lazy = {"ADAPTIVE": "adaptive", "ADAPTIVE_PREVIEW": "adaptive_preview", "PWM_PID": "pwm_pid", "PAPER": "paper"}
    if name in lazy:
        return preset(lazy[name])
    if name == "SEQUENCE_SEGMENTS":
        return sequence_segments()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

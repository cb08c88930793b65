"""A fixed-step co-simulation master for the ClutchController + ClutchActuator pair (fmpy's FMU2Slave).

Gauss-Seidel order in each communication step: the controller reads the plant outputs at t and
steps first (its outputs have no direct feedthrough), then the plant receives the valve commands
and integrates across the step. The controller samples at its own Ts inside its steps.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "fmu"
CONTROLLER_FMU = FMU_DIR / "ClutchController.fmu"
ACTUATOR_FMU = FMU_DIR / "ClutchActuator.fmu"

# The paper's appendix clutch load (eq. 17): what the controller assumes by default.
NOMINAL_LOAD = {"Kl": 4000.0, "Ll": 500.0, "Ml": 20000.0}

CONTROLLER_SIGNALS = ["flow_cmd", "V1", "V2", "velocity_est", "x3_est", "eps"]
CONTROLLER_INTS = ["mode", "switch_count", "fault_code"]
CONTROLLER_BOOLS = ["valve_supply", "valve_exhaust", "fault"]
PLANT_SIGNALS = ["position", "velocity", "pressure", "x3", "mass_flow", "position_true", "pressure_true"]


def clutch_sequence(t: float) -> float:
    """The clutch sequence of the paper's Fig. 2, in our numbers [m].

    Engaged near 6 mm, disengage to 24 mm, hold, approach the touch point near 16 mm, slip ramp to
    8 mm over about 1 s, fully engaged at 6 mm.
    """
    if t < 0.1:
        return 0.006
    if t < 0.8:
        return 0.024
    if t < 1.3:
        return 0.016
    if t < 2.3:
        return 0.016 - (t - 1.3) * 0.008  # ramp 16 -> 8 mm over 1 s
    if t < 2.5:
        return 0.008
    return 0.006


SEQUENCE_SEGMENTS = [  # (start, end, set point or None for the ramp) for the summary table
    (0.1, 0.8, 0.024),
    (0.8, 1.3, 0.016),
    (1.3, 2.3, None),
    (2.3, 2.5, 0.008),
    (2.5, 3.0, 0.006),
]


class Fmu:
    """One FMU instance with name-based access."""

    def __init__(self, path: Path, name: str, unzipdir: str | None = None):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.unzipdir = unzipdir or extract(str(self.path))
        self._own_dir = unzipdir is None
        self.vrs = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate()

    def set(self, **values):
        for name, value in values.items():
            vr = [self.vrs[name]]
            t = self.types[name]
            if t == "Real":
                self.slave.setReal(vr, [float(value)])
            elif t == "Integer":
                self.slave.setInteger(vr, [int(value)])
            else:
                self.slave.setBoolean(vr, [bool(value)])

    def real(self, *names):
        return self.slave.getReal([self.vrs[n] for n in names])

    def integer(self, *names):
        return self.slave.getInteger([self.vrs[n] for n in names])

    def boolean(self, *names):
        return self.slave.getBoolean([self.vrs[n] for n in names])

    def close(self):
        try:
            self.slave.terminate()
        except Exception:
            pass
        self.slave.freeInstance()
        if self._own_dir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


@dataclass
class Result:
    t: np.ndarray
    ref: np.ndarray
    signals: dict = field(default_factory=dict)
    controller_params: dict = field(default_factory=dict)
    plant_params: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.signals[name]


def cosimulate(
    reference=clutch_sequence,
    t_end: float = 3.0,
    h: float = 1e-3,
    controller: dict | None = None,
    plant: dict | None = None,
    start_position: float | None = None,
    save_state_at: float | None = None,
    on_save=None,
) -> Result:
    """Runs the closed loop from rest at `start_position` (default: the reference at t = 0).

    `controller` and `plant` are parameter dicts by variable name. If `save_state_at` is given,
    `on_save(ctrl, act, step_index)` is called once at that time (for state save/restore tests).
    """
    controller = dict(controller or {})
    plant = dict(plant or {})
    x_start = reference(0.0) if start_position is None else start_position
    plant.setdefault("position_start", x_start)
    ctrl = Fmu(CONTROLLER_FMU, "controller")
    act = Fmu(ACTUATOR_FMU, "actuator")
    try:
        n = int(round(t_end / h))
        for f in (ctrl, act):
            f.slave.setupExperiment(startTime=0.0, stopTime=n * h)
        act.set(**plant)
        ctrl.set(**controller)
        for f in (act, ctrl):
            f.slave.enterInitializationMode()
        pos, pres = act.real("position", "pressure")
        ctrl.set(position=pos, pressure=pres, position_ref=reference(0.0))
        for f in (act, ctrl):
            f.slave.exitInitializationMode()
        cols = {k: np.empty(n + 1) for k in CONTROLLER_SIGNALS + CONTROLLER_INTS + CONTROLLER_BOOLS + PLANT_SIGNALS}
        ts = np.arange(n + 1) * h
        ref = np.array([reference(t) for t in ts])

        def record(i):
            for k, v in zip(PLANT_SIGNALS, act.real(*PLANT_SIGNALS)):
                cols[k][i] = v
            for k, v in zip(CONTROLLER_SIGNALS, ctrl.real(*CONTROLLER_SIGNALS)):
                cols[k][i] = v
            for k, v in zip(CONTROLLER_INTS, ctrl.integer(*CONTROLLER_INTS)):
                cols[k][i] = v
            for k, v in zip(CONTROLLER_BOOLS, ctrl.boolean(*CONTROLLER_BOOLS)):
                cols[k][i] = v

        t = 0.0
        for i in range(n):
            if save_state_at is not None and on_save is not None and abs(t - save_state_at) < h / 2:
                on_save(ctrl, act, i)
            pos, pres = act.real("position", "pressure")
            ctrl.set(position=pos, pressure=pres, position_ref=ref[i])
            ctrl.slave.doStep(t, h)
            # The valve commands valid over [t, t+h] are the ones decided at the samples in it.
            record(i)
            supply, exhaust = ctrl.boolean("valve_supply", "valve_exhaust")
            act.set(valve_supply=supply, valve_exhaust=exhaust)
            act.slave.doStep(t, h)
            t = (i + 1) * h
        record(n)
        # the row i holds the plant at t_i and the command applied over [t_i, t_i+1]; the last
        # row's command repeats the previous one
        for k in CONTROLLER_SIGNALS + CONTROLLER_INTS + CONTROLLER_BOOLS:
            cols[k][n] = cols[k][n - 1]
        return Result(ts, ref, cols, controller, plant)
    finally:
        ctrl.close()
        act.close()


# ------------------------------------------------------------------------------------------------
# Figures of merit


def x3_rest(x1, Kl=4000.0, Ll=500.0, Ml=20000.0, A=0.0123, P0=1.095e5, V0=0.148e-3):
    """Rest equilibrium x3*(x1) [J] (reading I2)."""
    fl = Kl * (1.0 - np.exp(-Ll * x1)) - Ml * x1
    return (A * x1 + V0) / A * (fl + A * P0)


def ideal_bound(x_from, x_to, load=NOMINAL_LOAD, R=288.0, T0=293.0, Umax=0.003):
    """Physical lower bound on a transition with ideal valves: |dx3*| / (R*T0*Umax) [s]."""
    return abs(x3_rest(x_to, **load) - x3_rest(x_from, **load)) / (R * T0 * Umax)


def settling_time(res: Result, t0: float, t1: float, target: float, tol: float = 0.2e-3):
    """First time after t0 from which |x1 - target| <= tol holds until t1 (None if never)."""
    m = (res.t >= t0) & (res.t <= t1)
    t = res.t[m]
    err = np.abs(res["position_true"][m] - target)
    outside = np.nonzero(err > tol)[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last + 1 >= len(t):
        return None
    return t[last + 1] - t0


def steady_error(res: Result, t0: float, t1: float, target: float, window: float = 0.1):
    """Max |x1 - target| over the last `window` seconds of [t0, t1]."""
    m = (res.t >= t1 - window) & (res.t <= t1)
    return float(np.max(np.abs(res["position_true"][m] - target)))


def switches_per_second(res: Result, t0: float, t1: float):
    """Valve transitions per second over [t0, t1] from the controller's switch counter."""
    i0 = np.searchsorted(res.t, t0)
    i1 = min(np.searchsorted(res.t, t1), len(res.t) - 1)
    return float(res["switch_count"][i1] - res["switch_count"][i0]) / (res.t[i1] - res.t[i0])

"""A fixed-step co-simulation master for the ClutchController + ClutchActuator pair (fmpy's FMU2Slave,
or FMU3Slave for the FMI 3.0 archives behind the same calls: CoSimulation(..., fmus=FMI3_PAIR)).

Gauss-Seidel order in each communication step: the controller reads the plant outputs at t and
steps first (its outputs have no direct feedthrough), then the plant receives the valve commands
and integrates across the step. The controller samples at its own Ts inside its steps.

Also the helpers the tests and the demo share: scenarios (clutch_sequence, step_reference,
scaled_load), the ClutchActuator alone through fmpy.simulate_fmu (simulate_actuator,
plant_valve_open_time: the physical bound with the orifice law), the checks that must hold for
any controller (invariant_violations) and the figures of merit (segment_figures, format_figures).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "fmu"
CONTROLLER_FMU = FMU_DIR / "ClutchController.fmu"
ACTUATOR_FMU = FMU_DIR / "ClutchActuator.fmu"
# The FMI 3.0 archives of the same binaries (cargo xtask package writes both).
CONTROLLER_FMU3 = FMU_DIR / "fmi3" / "ClutchController.fmu"
ACTUATOR_FMU3 = FMU_DIR / "fmi3" / "ClutchActuator.fmu"
FMI3_PAIR = (CONTROLLER_FMU3, ACTUATOR_FMU3)

# The paper's appendix clutch load (eq. 17): what the controller assumes by default.
NOMINAL_LOAD = {"Kl": 4000.0, "Ll": 500.0, "Ml": 20000.0}

CONTROLLER_SIGNALS = ["flow_cmd", "V1", "V2", "velocity_est", "x3_est", "eps"]
CONTROLLER_INTS = ["mode", "switch_count", "fault_code"]
CONTROLLER_BOOLS = ["valve_supply", "valve_exhaust", "fault"]
PLANT_SIGNALS = ["position", "velocity", "pressure", "x3", "mass_flow", "position_true", "pressure_true"]
ALL_SIGNALS = PLANT_SIGNALS + CONTROLLER_SIGNALS + CONTROLLER_INTS + CONTROLLER_BOOLS

# Physical defaults of both modelDescriptions (appendix of the paper); the bounds below use them.
STROKE = 0.025  # [m]
P0 = 1.095e5  # ambient [Pa]
PS = 9.5e5  # supply [Pa]
TOL = 0.2e-3  # the paper's accuracy requirement [m]

# Names of the enumerated parameters, as the demo's command line spells them.
LAWS = {"combined": 0, "local": 1, "global": 2}
DEACTIVATIONS = {"none": 0, "lyapunov": 1, "position": 2, "hysteresis": 3}
FLOW_MODELS = {"ideal": 0, "orifice": 1}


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


def clutch_sequences(t: float) -> float:
    """The clutch sequence repeated every 3 s (learning runs: the first sequence learns)."""
    return clutch_sequence(t % 3.0)


# The adaptive controller: one switch (its mechanisms start at their tuned values).
ADAPTIVE = {"adaptive": True}
# The adaptive controller with a 30 ms reference preview (the master feeds x1* 30 ms ahead).
ADAPTIVE_PREVIEW = {**ADAPTIVE, "ref_preview": 0.03}

# The issue-8 sensors: 10 um RMS position noise, 1 kPa RMS pressure noise, sampled every 1 ms.
NOISY_SENSORS = {"position_noise": 10e-6, "pressure_noise": 1e3, "sensor_period": 1e-3}


SEQUENCE_SEGMENTS = [  # (start, end, set point or None for the ramp) for the summary table
    (0.1, 0.8, 0.024),
    (0.8, 1.3, 0.016),
    (1.3, 2.3, None),
    (2.3, 2.5, 0.008),
    (2.5, 3.0, 0.006),
]


class Slave3:
    """An FMU3Slave behind the FMU2Slave calls this module makes: the experiment given in
    setupExperiment is passed on by enterInitializationMode, as FMI 3.0 takes it there."""

    def __init__(self, slave: FMU3Slave):
        self.s = slave
        self._experiment = {}

    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
        self._experiment = dict(tolerance=tolerance, startTime=startTime, stopTime=stopTime)

    def enterInitializationMode(self):
        return self.s.enterInitializationMode(**self._experiment)

    def getFMUstate(self):
        return self.s.getFMUState()

    def setFMUstate(self, state):
        return self.s.setFMUState(state)

    def freeFMUstate(self, state):
        return self.s.freeFMUState(state)

    def serializeFMUstate(self, state):
        return self.s.serializeFMUState(state)

    def deSerializeFMUstate(self, blob):
        return self.s.deserializeFMUState(blob)

    def __getattr__(self, name):
        # same name in both versions: instantiate, exitInitializationMode, doStep, setBoolean,
        # getBoolean, terminate, reset, freeInstance; the typed accessors by their 3.0 names
        renamed = {"setReal": "setFloat64", "getReal": "getFloat64", "setInteger": "setInt32",
                   "getInteger": "getInt32"}
        return getattr(self.s, renamed.get(name, name))


class Fmu:
    """One FMU instance with name-based access (FMI 2.0 or 3.0, by the archive's description)."""

    def __init__(self, path: Path, name: str, unzipdir: str | None = None):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.unzipdir = unzipdir or extract(str(self.path))
        self._own_dir = unzipdir is None
        self.vrs = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        kind = Slave3 if self.md.fmiVersion == "3.0" else (lambda s: s)
        cls = FMU3Slave if self.md.fmiVersion == "3.0" else FMU2Slave
        self.slave = kind(cls(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        ))
        self.slave.instantiate()

    def set(self, **values):
        for name, value in values.items():
            vr = [self.vrs[name]]
            t = self.types[name]
            if t in ("Real", "Float64"):
                self.slave.setReal(vr, [float(value)])
            elif t in ("Integer", "Int32"):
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
    # x1* ref_preview ahead as fed to position_ref_preview (None without a preview)
    ref_ahead: np.ndarray | None = None

    def __getitem__(self, name):
        return self.signals[name]


class CoSimulation:
    """The closed loop as an object, so that tests can step it, reset it and save/restore it.

    Gauss-Seidel per communication step i (t_i = i*h): the controller gets the plant's sensor
    outputs at t_i and steps (taking its samples in [t_i, t_i + h)), then the plant gets the valve
    commands and integrates across the step. Row i of the recorded signals holds the plant at t_i
    and the command applied over [t_i, t_i + h].

    `sensor`, if given, is a function (t, position, pressure) -> (position, pressure) applied in
    step() between reading the plant's sensor outputs and setting the controller's inputs (sensor
    fault injection); the recorded plant signals stay the plant's own.
    """

    def __init__(self, reference=clutch_sequence, t_end: float = 3.0, h: float = 1e-3,
                 controller: dict | None = None, plant: dict | None = None,
                 start_position: float | None = None, sensor=None, fmus=None):
        self.reference = reference
        self.sensor = sensor
        self.h = h
        self.n = int(round(t_end / h))
        self.controller = dict(controller or {})
        self.plant = dict(plant or {})
        x_start = reference(0.0) if start_position is None else start_position
        self.plant.setdefault("position_start", x_start)
        self.t = np.arange(self.n + 1) * h
        self.ref = np.array([reference(t) for t in self.t])
        # With a reference preview (controller parameter ref_preview > 0) the controller also
        # gets x1* that far ahead (input position_ref_preview).
        self.preview = float(self.controller.get("ref_preview", 0.0))
        self.ref_ahead = np.array([reference(t + self.preview) for t in self.t]) if self.preview > 0 else None
        controller_fmu, actuator_fmu = fmus or (CONTROLLER_FMU, ACTUATOR_FMU)
        self.ctrl = Fmu(controller_fmu, "controller")
        self.act = Fmu(actuator_fmu, "actuator")
        self.i = 0  # the next communication step to take
        self.cols = {k: np.empty(self.n + 1) for k in ALL_SIGNALS}

    def initialize(self):
        """setupExperiment, parameters, initialisation mode; afterwards the loop is at t = 0."""
        for f in (self.ctrl, self.act):
            f.slave.setupExperiment(startTime=0.0, stopTime=self.n * self.h)
        self.act.set(**self.plant)
        self.ctrl.set(**self.controller)
        for f in (self.act, self.ctrl):
            f.slave.enterInitializationMode()
        pos, pres = self.act.real("position", "pressure")
        self.ctrl.set(position=pos, pressure=pres, position_ref=self.ref[0])
        if self.ref_ahead is not None:
            self.ctrl.set(position_ref_preview=self.ref_ahead[0])
        for f in (self.act, self.ctrl):
            f.slave.exitInitializationMode()
        self.i = 0
        return self

    def reset(self):
        """fmi2Reset on both FMUs, then the same initialisation again."""
        for f in (self.ctrl, self.act):
            f.slave.reset()
        self.cols = {k: np.empty(self.n + 1) for k in ALL_SIGNALS}
        return self.initialize()

    def _record(self, i):
        for names, get in ((PLANT_SIGNALS, self.act.real), (CONTROLLER_SIGNALS, self.ctrl.real),
                           (CONTROLLER_INTS, self.ctrl.integer), (CONTROLLER_BOOLS, self.ctrl.boolean)):
            for k, v in zip(names, get(*names)):
                self.cols[k][i] = v

    def step(self):
        """One communication step from t_i to t_{i+1}."""
        i, h = self.i, self.h
        t = i * h
        pos, pres = self.act.real("position", "pressure")
        if self.sensor is not None:
            pos, pres = self.sensor(t, pos, pres)
        self.ctrl.set(position=pos, pressure=pres, position_ref=self.ref[i])
        if self.ref_ahead is not None:
            self.ctrl.set(position_ref_preview=self.ref_ahead[i])
        self.ctrl.slave.doStep(t, h)
        # The valve commands valid over [t, t+h] are the ones decided at the samples in it.
        self._record(i)
        supply, exhaust = self.ctrl.boolean("valve_supply", "valve_exhaust")
        self.act.set(valve_supply=supply, valve_exhaust=exhaust)
        self.act.slave.doStep(t, h)
        self.i = i + 1

    def run(self, until: int | None = None):
        """Steps up to step index `until` (default: the end)."""
        until = self.n if until is None else until
        while self.i < until:
            self.step()
        return self

    def result(self) -> Result:
        """The recorded run; call after run() has reached the end."""
        assert self.i == self.n, "the run has not reached t_end"
        self._record(self.n)
        # the last row's command repeats the previous one (no step follows it)
        for k in CONTROLLER_SIGNALS + CONTROLLER_INTS + CONTROLLER_BOOLS:
            self.cols[k][self.n] = self.cols[k][self.n - 1]
        return Result(self.t.copy(), self.ref.copy(), {k: v.copy() for k, v in self.cols.items()},
                      dict(self.controller), dict(self.plant),
                      None if self.ref_ahead is None else self.ref_ahead.copy())

    def save(self):
        """fmi2GetFMUstate of both FMUs (opaque handles)."""
        return self.ctrl.slave.getFMUstate(), self.act.slave.getFMUstate()

    def restore(self, state, i: int):
        """fmi2SetFMUstate of both FMUs; the loop continues at step index i."""
        self.ctrl.slave.setFMUstate(state[0])
        self.act.slave.setFMUstate(state[1])
        self.i = i

    def serialize(self):
        """fmi2SerializeFMUstate of both FMUs (bytes that survive the instances)."""
        out = []
        for f in (self.ctrl, self.act):
            st = f.slave.getFMUstate()
            out.append(bytes(f.slave.serializeFMUstate(st)))
            f.slave.freeFMUstate(st)
        return tuple(out)

    def deserialize(self, blobs, i: int):
        """fmi2DeSerializeFMUstate + fmi2SetFMUstate into these instances; continue at step i."""
        for f, blob in zip((self.ctrl, self.act), blobs):
            st = f.slave.deSerializeFMUstate(blob)
            f.slave.setFMUstate(st)
            f.slave.freeFMUstate(st)
        self.i = i

    def close(self):
        self.ctrl.close()
        self.act.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class JacobiCoSimulation(CoSimulation):
    """The closed loop in Jacobi order, as SSP masters step it (libcosim's fixed-step algorithm,
    fmpy.ssp.simulate_ssp): in step i both FMUs step from t_i with the values the connections carried
    at the end of step i-1, so the plant applies each valve command one communication step later than
    in CoSimulation's Gauss-Seidel order (the sensor path is the same: the controller reads the plant
    at t_i).

    fmpy_ssp=True also reproduces simulate_ssp's other choices: every connection holds 0 (0.0/False)
    before the first step instead of the initial outputs, no input is set in initialisation mode,
    setupExperiment gets no stop time, and time is accumulated (t += h) rather than i*h. The set
    point reaches the controller directly (in ClutchSystem.ssp it is an unconnected input that the
    master sets).
    ns_time=True passes the communication points as libcosim does: t_i = (integer nanoseconds) / 1e9
    and the step size t_{i+1} - t_i in double (both differ from i*h and h in the last bit at some
    steps). sum_time=True accumulates time as fmpy and Ecos do, without fmpy's other choices.
    closed_start=True: the plant's first step sees both valves closed, as in Ecos (it fills the
    connections before the controller's initialisation has decided its first sample).
    Row i of the recorded signals: the plant at t_i and the command the controller decided in step i.
    """

    def __init__(self, *args, fmpy_ssp: bool = False, ns_time: bool = False, sum_time: bool = False,
                 closed_start: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        if self.ref_ahead is not None:
            # Its step() and the SSP's connections feed x1* only; a preview left at its start
            # value would run silently wrong.
            raise ValueError("JacobiCoSimulation does not feed position_ref_preview; use CoSimulation")
        self.fmpy_ssp = fmpy_ssp
        self.ns_time = ns_time
        self.sum_time = sum_time or fmpy_ssp
        self.closed_start = closed_start
        self._time = 0.0

    def initialize(self):
        if not self.fmpy_ssp:
            super().initialize()
            self._valves = (False, False) if self.closed_start else tuple(self.ctrl.boolean("valve_supply", "valve_exhaust"))
        else:
            for f in (self.ctrl, self.act):
                f.slave.setupExperiment(startTime=0.0)
            self.act.set(**self.plant)
            self.ctrl.set(**self.controller)
            for f in (self.ctrl, self.act):
                f.slave.enterInitializationMode()
                f.slave.exitInitializationMode()
            self._valves = (False, False)
            self._ctrl_in = (0.0, 0.0)  # position, pressure
            self.i = 0
        self._time = 0.0
        return self

    def step(self):
        i, h = self.i, self.h
        t = self._time if self.sum_time else (i * round(h * 1e9)) / 1e9 if self.ns_time else i * h
        dt = ((i + 1) * round(h * 1e9)) / 1e9 - t if self.ns_time else h
        if self.fmpy_ssp:
            pos, pres = self._ctrl_in
        else:
            pos, pres = self.act.real("position", "pressure")
        ref = self.ref[i]
        self.ctrl.set(position=pos, pressure=pres, position_ref=ref)
        self.act.set(valve_supply=self._valves[0], valve_exhaust=self._valves[1])
        if self.fmpy_ssp:
            self._record(i)  # the plant at t_i, before it steps
        self.ctrl.slave.doStep(t, dt)
        if not self.fmpy_ssp:
            self._record(i)
        self.act.slave.doStep(t, dt)
        if self.fmpy_ssp:
            for k, v in zip(CONTROLLER_SIGNALS, self.ctrl.real(*CONTROLLER_SIGNALS)):
                self.cols[k][i] = v
            for names, get in ((CONTROLLER_INTS, self.ctrl.integer), (CONTROLLER_BOOLS, self.ctrl.boolean)):
                for k, v in zip(names, get(*names)):
                    self.cols[k][i] = v
            self._ctrl_in = tuple(self.act.real("position", "pressure"))
        self._valves = tuple(self.ctrl.boolean("valve_supply", "valve_exhaust"))
        self._time = t + h
        self.i = i + 1


def cosimulate_jacobi(reference=clutch_sequence, t_end: float = 3.0, h: float = 1e-3,
                      controller: dict | None = None, plant: dict | None = None,
                      start_position: float | None = None, fmpy_ssp: bool = False,
                      ns_time: bool = False, sum_time: bool = False, closed_start: bool = False) -> Result:
    """cosimulate() in Jacobi order (see JacobiCoSimulation)."""
    with JacobiCoSimulation(reference, t_end, h, controller, plant, start_position, fmpy_ssp=fmpy_ssp,
                            ns_time=ns_time, sum_time=sum_time, closed_start=closed_start) as sim:
        sim.initialize()
        sim.run()
        return sim.result()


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
    with CoSimulation(reference, t_end, h, controller, plant, start_position) as sim:
        sim.initialize()
        while sim.i < sim.n:
            if save_state_at is not None and on_save is not None and abs(sim.i * h - save_state_at) < h / 2:
                on_save(sim.ctrl, sim.act, sim.i)
            sim.step()
        return sim.result()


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


def _transition_rows(res: Result, valve: str):
    """Rows i at which the command of `valve` changed (row i differs from row i-1)."""
    return np.nonzero(np.diff(res[valve].astype(bool)))[0] + 1


def holding_switch_rate(res: Result, t0: float, t1: float, target: float, window: float = 0.2,
                        tol: float = 0.2e-3, from_arrival: bool = True):
    """Valve transitions per second *while holding* in the hold [t0, t1] at `target` (issue 8).

    The hold starts when the piston has arrived: from the settling instant (|x1 - target| <= tol
    from then to t1), and no earlier than t1 - window. If it starts at the arrival, the closing of
    a valve still open then is not counted: it ends the move (the plant cannot arrive sooner than
    with the valve held open). Every other transition counts, so a correction pulse after arrival
    (two transitions) in a 0.2 s window is 10/s, one transition exactly 5/s. If the piston never
    settles (or only at the hold's last sample), or with `from_arrival` false, the plain last
    `window` of the hold. Rates are counts over whole samples (no rounding of t1 - t0 decides a
    threshold).
    """
    h = float(np.median(np.diff(res.t)))
    settle = settling_time(res, t0, t1, target, tol)
    arrived = from_arrival and settle is not None and t0 + settle < t1 - 1e-9
    start = max(t0 + settle, t1 - window) if arrived else t1 - window
    from_arrival = arrived and t0 + settle >= t1 - window
    i0 = int(np.searchsorted(res.t, start - 1e-9))
    i1 = int(np.searchsorted(res.t, t1 - 1e-9))
    n = 0
    for k in ("valve_supply", "valve_exhaust"):
        v = res[k].astype(bool)
        i = _transition_rows(res, k)
        inside = i[(i >= i0) & (i < i1)]
        n += len(inside)
        # The valve that made the move closes at the first of its transitions after arrival.
        if from_arrival and i0 > 0 and v[i0 - 1] and len(inside) > 0:
            n -= 1
    return n / ((i1 - i0) * h)


def valve_transitions_per_second(res: Result, t0: float, t1: float):
    """Valve transitions per second over [t0, t1] in the commands the plant actually received.

    Equal to `switches_per_second` when the communication step is at most Ts; with longer steps the
    controller may switch inside a step and back, which the plant never sees.
    """
    # a transition "at t_i" is a change between rows i-1 and i; count those with t0 <= t_i < t1, so a
    # switch at the first instant of the next segment does not count in this one
    n = 0
    for k in ("valve_supply", "valve_exhaust"):
        i = _transition_rows(res, k)
        n += int(np.count_nonzero((res.t[i] >= t0) & (res.t[i] < t1)))
    return n / (t1 - t0)


# ------------------------------------------------------------------------------------------------
# Scenarios


def step_reference(x_from: float, x_to: float, t_step: float = 0.05):
    """A set point held at `x_from`, stepping to `x_to` at `t_step` (the plant starts at rest at x_from)."""

    def reference(t: float) -> float:
        return x_from if t < t_step else x_to

    return reference


def scaled_load(load_error: float) -> dict:
    """The plant's Kl, Ll, Ml scaled by 1 + load_error (the controller keeps NOMINAL_LOAD)."""
    return {k: v * (1.0 + load_error) for k, v in NOMINAL_LOAD.items()}


# ------------------------------------------------------------------------------------------------
# The ClutchActuator alone (fmpy.simulate_fmu with a structured-array input)


def valve_input(rows) -> np.ndarray:
    """Structured input array for simulate_fmu from rows (time, supply, exhaust).

    Boolean inputs are discrete: each row holds from its time until the next row.
    """
    dtype = [("time", np.float64), ("valve_supply", np.bool_), ("valve_exhaust", np.bool_)]
    return np.array([tuple(r) for r in rows], dtype=dtype)


def simulate_actuator(valve_rows, stop_time: float, parameters: dict | None = None, step: float = 1e-3,
                      fmu: Path | None = None):
    """Runs ClutchActuator (by default the FMI 2.0 archive) alone through fmpy.simulate_fmu;
    returns fmpy's structured result."""
    return simulate_fmu(
        str(fmu or ACTUATOR_FMU),
        start_values=dict(parameters or {}),
        input=valve_input(valve_rows),
        output=PLANT_SIGNALS,
        stop_time=stop_time,
        output_interval=step,
    )


def first_entry_time(t: np.ndarray, x: np.ndarray, target: float, tol: float = TOL):
    """First time |x - target| <= tol, linearly interpolated between samples (None if never)."""
    inside = np.abs(x - target) <= tol
    idx = np.nonzero(inside)[0]
    if len(idx) == 0:
        return None
    i = idx[0]
    if i == 0:
        return float(t[0])
    # the band edge crossed between samples i-1 and i
    edge = target - tol if x[i - 1] < target else target + tol
    return float(t[i - 1] + (edge - x[i - 1]) / (x[i] - x[i - 1]) * (t[i] - t[i - 1]))


_valve_open_cache: dict = {}


def plant_valve_open_time(x_from: float, x_to: float, flow_model: int = 1, load: dict | None = None,
                          t_max: float = 3.0, tol: float = TOL):
    """The time the plant itself needs from rest at x_from into the tol band of x_to, with the right
    valve (supply to extend, exhaust to retract) commanded open from t = 0 to the end.

    This is the physical bound for any on/off controller with the same valves. It includes the
    valve dead time, as the closed loop does. With the orifice model venting is flow-limited (the
    exhaust flow falls with the chamber pressure), so retracting takes longer than the ideal bound.
    Returns None if the band is not reached within t_max.
    """
    load = dict(NOMINAL_LOAD if load is None else load)
    key = (round(x_from, 9), round(x_to, 9), int(flow_model), tuple(sorted(load.items())), t_max, tol)
    if key not in _valve_open_cache:
        extend = x_to > x_from
        r = simulate_actuator(
            [(0.0, extend, not extend), (t_max, extend, not extend)],  # fmpy needs two rows
            stop_time=t_max,
            parameters={"position_start": x_from, "flow_model": int(flow_model), **load},
        )
        _valve_open_cache[key] = first_entry_time(r["time"], r["position_true"], x_to, tol)
    return _valve_open_cache[key]


# ------------------------------------------------------------------------------------------------
# Checks that must hold for any controller and any load


def invariant_violations(res: Result, stroke: float = STROKE, p0: float = P0, ps: float = PS) -> list[str]:
    """What is physically or logically wrong in a run (an empty list if nothing).

    Valves never both open; no fault; every signal finite; 0 <= x1 <= stroke; with the orifice law
    P0 <= p <= PS (the ideal law's -Umax can drive p below P0, there only p > 0 is physical).
    """
    out = []
    both = res["valve_supply"].astype(bool) & res["valve_exhaust"].astype(bool)
    if both.any():
        out.append(f"both valves open at {np.count_nonzero(both)} steps, first t = {res.t[both][0]:.4f} s")
    if res["fault_code"].any():
        i = int(np.nonzero(res["fault_code"])[0][0])
        out.append(f"fault code {int(res['fault_code'][i])} at t = {res.t[i]:.4f} s")
    for k in ALL_SIGNALS:
        if not np.all(np.isfinite(res[k])):
            out.append(f"{k} not finite")
    x = res["position_true"]
    if x.min() < 0.0 or x.max() > stroke:
        out.append(f"position_true outside [0, {stroke}] m: [{x.min():.6g}, {x.max():.6g}]")
    p = res["pressure_true"]
    if res.plant_params.get("flow_model", 1) == 1:
        if p.min() < p0 or p.max() > ps:
            out.append(f"pressure_true outside [P0, PS] = [{p0:.6g}, {ps:.6g}] Pa: [{p.min():.6g}, {p.max():.6g}]")
    elif p.min() <= 0.0:
        out.append(f"pressure_true not positive: min {p.min():.6g} Pa")
    return out


# ------------------------------------------------------------------------------------------------
# Segment figures (the demo's table; the tests assert on the same numbers)


def segment_figures(res: Result, segments=SEQUENCE_SEGMENTS, window: float = 0.1) -> list[dict]:
    """Per segment (t0, t1, set point): settling time against the physical bounds, steady-state
    error and valve transitions per second over the last `window` of the segment.

    The bounds start from the true position at t0 (the piston is at rest there after a hold) and
    use the plant's true load. For a ramp segment (set point None) the row gives the largest
    tracking error after the first `window` instead.
    """
    flow_model = int(res.plant_params.get("flow_model", 1))
    load = {k: float(res.plant_params.get(k, v)) for k, v in NOMINAL_LOAD.items()}
    rows = []
    for t0, t1, sp in segments:
        i0 = int(np.searchsorted(res.t, t0 - 1e-12))
        x_from = float(res["position_true"][i0])
        row = {"t0": t0, "t1": t1, "from": x_from, "to": sp,
               "switch_rate": valve_transitions_per_second(res, t1 - window, t1)}
        if sp is None:
            m = (res.t >= t0 + window) & (res.t <= t1)
            row["tracking_error"] = float(np.max(np.abs(res["position_true"][m] - res.ref[m])))
        else:
            row["settle"] = settling_time(res, t0, t1, sp)
            row["ideal_bound"] = ideal_bound(x_from, sp, load=load)
            row["valve_open_time"] = plant_valve_open_time(x_from, sp, flow_model, load) \
                if abs(sp - x_from) > TOL else 0.0
            row["steady_error"] = steady_error(res, t0, t1, sp, window)
        rows.append(row)
    return rows


def format_figures(rows: list[dict]) -> str:
    """A fixed-width table of segment_figures rows (times in ms, positions in mm)."""

    def ms(v):
        return "   -  " if v is None else f"{v * 1e3:6.0f}"

    head = (f"{'segment [s]':>13} {'from->to [mm]':>14} {'settle':>6} {'ideal':>6} {'valve':>6} "
            f"{'ratio':>5} {'ss err [mm]':>11} {'sw/s hold':>9}")
    lines = [head, f"{'':>13} {'':>14} {'[ms]':>6} {'[ms]':>6} {'[ms]':>6} {'':>5}", "-" * len(head)]
    for r in rows:
        seg = f"{r['t0']:.2f}-{r['t1']:.2f}"
        if r["to"] is None:
            lines.append(f"{seg:>13} {'ramp':>14} {'':>6} {'':>6} {'':>6} {'':>5} "
                         f"{r['tracking_error'] * 1e3:11.3f} {r['switch_rate']:9.0f}  (max tracking error)")
            continue
        bound = max(r["ideal_bound"], r["valve_open_time"] or 0.0)
        # no ratio when the piston never settled, was already in the band, or the bound is < 1 ms
        ratio = "  -  " if not r["settle"] or bound < 1e-3 else f"{r['settle'] / bound:5.2f}"
        lines.append(f"{seg:>13} {r['from'] * 1e3:6.2f}->{r['to'] * 1e3:6.2f} {ms(r['settle'])} "
                     f"{ms(r['ideal_bound'])} {ms(r['valve_open_time'])} {ratio} "
                     f"{r['steady_error'] * 1e3:11.3f} {r['switch_rate']:9.0f}")
    lines.append("settle: last entry into the 0.2 mm band; ideal: |dx3*|/(R*T0*Umax); valve: the plant "
                 "alone with the valve held open;\nratio: settle / max(ideal, valve); ss err and sw/s: over "
                 "the last 0.1 s of the segment")
    return "\n".join(lines)


def write_csv(res: Result, path) -> None:
    """Every signal of a run, one row per communication point (SI units, as the FMUs report)."""
    names = ["time", "position_ref"] + ALL_SIGNALS
    data = np.column_stack([res.t, res.ref] + [res[k].astype(float) for k in ALL_SIGNALS])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")


def compact_figures(rows: list[dict]) -> str:
    """One line per run from segment_figures rows: settle [ms] (ratio to the bound), steady-state
    error [mm] and switches/s in the hold, per segment; `ramp` gives the tracking error."""
    parts = []
    for r in rows:
        if r["to"] is None:
            parts.append(f"ramp err {r['tracking_error'] * 1e3:.2f} mm {r['switch_rate']:.0f} sw/s")
            continue
        bound = max(r["ideal_bound"], r["valve_open_time"] or 0.0)
        if r["settle"] is None:
            st = "never"
        elif bound < 1e-3 or r["settle"] == 0.0:
            st = f"{r['settle'] * 1e3:.0f} ms"
        else:
            st = f"{r['settle'] * 1e3:.0f} ms ({r['settle'] / bound:.2f}x)"
        parts.append(f"{r['to'] * 1e3:.0f} mm: {st}, err {r['steady_error'] * 1e3:.3f} mm, {r['switch_rate']:.0f} sw/s")
    return " | ".join(parts)

"""A fixed-step co-simulation master for the ClutchController + ClutchActuator pair (fmpy's FMU2Slave,
or FMU3Slave for the FMI 3.0 archives behind the same calls: CoSimulation(..., fmus=FMI3_PAIR)).

Gauss-Seidel order in each communication step: the controller reads the plant outputs at t and
steps first (its outputs have no direct feedthrough), then the plant receives the valve commands
and integrates across the step. The controller samples at its own Ts inside its steps.
JacobiCoSimulation steps both at once, as SSP masters do.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from .scenarios import FMU_DIR, clutch_sequence

CONTROLLER_FMU = FMU_DIR / "ClutchController.fmu"
ACTUATOR_FMU = FMU_DIR / "ClutchActuator.fmu"
# The FMI 3.0 archives of the same binaries (cargo xtask package writes both).
CONTROLLER_FMU3 = FMU_DIR / "fmi3" / "ClutchController.fmu"
ACTUATOR_FMU3 = FMU_DIR / "fmi3" / "ClutchActuator.fmu"
FMI3_PAIR = (CONTROLLER_FMU3, ACTUATOR_FMU3)

CONTROLLER_SIGNALS = ["flow_cmd", "V1", "V2", "velocity_est", "x3_est", "eps"]
CONTROLLER_INTS = ["mode", "switch_count", "fault_code"]
CONTROLLER_BOOLS = ["valve_supply", "valve_exhaust", "fault"]
PLANT_SIGNALS = ["position", "velocity", "pressure", "x3", "mass_flow", "position_true", "pressure_true"]
ALL_SIGNALS = PLANT_SIGNALS + CONTROLLER_SIGNALS + CONTROLLER_INTS + CONTROLLER_BOOLS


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


def write_csv(res: Result, path) -> None:
    """Every signal of a run, one row per communication point (SI units, as the FMUs report)."""
    names = ["time", "position_ref"] + ALL_SIGNALS
    data = np.column_stack([res.t, res.ref] + [res[k].astype(float) for k in ALL_SIGNALS])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")



def main(argv=None) -> int:
    """`python -m clutchsim.master [--t-end T] [--step H] [--model-exchange T]`: the clutch sequence in
    closed loop with the FMUs' defaults, and optionally the plant alone as Model Exchange under fmpy's
    CVode for T s (supply open, then exhaust); prints what ran (cargo xtask memcheck runs this under
    valgrind)."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__.split(":")[0])
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--model-exchange", type=float, default=0.0, metavar="T")
    a = ap.parse_args(argv)
    res = cosimulate(t_end=a.t_end, h=a.step)
    print(f"cosimulate ok: {len(res.t)} samples to t = {res.t[-1]:g} s, "
          f"{int(res['switch_count'][-1])} valve switches")
    if a.model_exchange > 0:
        from .actuator import valve_input

        me = simulate_fmu(str(ACTUATOR_FMU), fmi_type="ModelExchange", solver="CVode", stop_time=a.model_exchange,
                          output_interval=a.step, record_events=False,
                          input=valve_input([(0.0, True, False), (a.model_exchange / 2, False, True)]))
        moved = me["position_true"].max() - me["position_true"][0]
        if not moved > 0:
            print("model exchange FAILED: the piston did not move with the supply valve open")
            return 1
        print(f"model exchange ok: {len(me)} samples, moved {moved * 1e3:.3f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

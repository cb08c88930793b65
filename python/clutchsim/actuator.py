"""The ClutchActuator alone through fmpy.simulate_fmu with a structured-array valve input, and the
physical bound it gives: the time the plant needs with the right valve held open."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from . import master
from .metrics import TOL
from .scenarios import NOMINAL_LOAD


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
        str(fmu or master.ACTUATOR_FMU),
        start_values=dict(parameters or {}),
        input=valve_input(valve_rows),
        output=master.PLANT_SIGNALS,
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

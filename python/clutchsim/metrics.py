"""What must hold for any controller and any load (invariant_violations), and the figures of merit of
a run: settling time against the physical bounds, steady-state error, valve switches per second
while holding; the demo's table of them per segment."""

from __future__ import annotations

import numpy as np

from .master import ALL_SIGNALS, Result
from .scenarios import NOMINAL_LOAD, PLANT_DEFAULTS, sequence_segments

# The plant's defaults (the paper's appendix); the bounds below use them.
STROKE = PLANT_DEFAULTS["stroke"]  # [m]
P0 = PLANT_DEFAULTS["P0"]  # ambient [Pa]
PS = PLANT_DEFAULTS["PS"]  # supply [Pa]
TOL = 0.2e-3  # the paper's accuracy requirement [m]


def x3_rest(x1, Kl=NOMINAL_LOAD["Kl"], Ll=NOMINAL_LOAD["Ll"], Ml=NOMINAL_LOAD["Ml"], A=PLANT_DEFAULTS["A"], P0=P0,
            V0=PLANT_DEFAULTS["V0"]):
    """Rest equilibrium x3*(x1) [J] (reading I2)."""
    fl = Kl * (1.0 - np.exp(-Ll * x1)) - Ml * x1
    return (A * x1 + V0) / A * (fl + A * P0)


def rest_pressure(x1):
    """The chamber pressure at rest at x1 with the nominal load [Pa]: x3*(x1) / V(x1)."""
    return x3_rest(x1) / (PLANT_DEFAULTS["A"] * x1 + PLANT_DEFAULTS["V0"])


def ideal_bound(x_from, x_to, load=NOMINAL_LOAD, R=PLANT_DEFAULTS["R"], T0=PLANT_DEFAULTS["T0"], Umax=PLANT_DEFAULTS["Umax"]):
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
    """Valve transitions per second *while holding* in the hold [t0, t1] at `target` .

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


def segment_figures(res: Result, segments=None, window: float = 0.1) -> list[dict]:
    """Per segment (t0, t1, set point): settling time against the physical bounds, steady-state
    error and valve transitions per second over the last `window` of the segment.

    The bounds start from the true position at t0 (the piston is at rest there after a hold) and
    use the plant's true load. For a ramp segment (set point None) the row gives the largest
    tracking error after the first `window` instead.
    """
    from .actuator import plant_valve_open_time  # it needs TOL from here

    segments = sequence_segments() if segments is None else segments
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

"""Parameter campaigns over the closed loop on Dask: `cargo xtask sweep [options]`, or
`python -m clutchsim.sweep [options]` after `cargo xtask package`.

Each run is one co-simulation of the packaged FMUs over the clutch sequence (master.cosimulate) in a
Dask worker, with the plant's Kl, Ll, Ml, supply pressure PS and valve_delay and the controller's law,
deactivation and adaptive setting drawn from a seeded random generator (--mode mc) or taken from a
full-factorial grid (--mode grid). The parameter table is made in full before anything is submitted,
so a campaign is reproducible from --seed whatever the scheduling.

Results: one row per run (parameters; per hold: steady-state error, settling time, valve transitions
per second; the ramp's tracking error; faults), written as Parquet (.parquet) or CSV (.csv), a
summary on stdout, and a PNG of the worst steady-state error over the parameter space. While it
runs, a progress bar on stderr counts the runs done and failed and estimates the time left; the
Dask dashboard's address is printed first. A run that
raises is recorded with status "failed" and the exception; a run whose worker process dies is
recorded with status "crashed" (Dask's KilledWorker); neither is lost.

Cluster: a dask.distributed LocalCluster with --workers processes (one thread each) by default, or a
running scheduler with --scheduler tcp://host:port. The FMU files and the exported scenarios and
presets are sent to the workers (they are written to a worker-local directory), and with --scheduler
the clutchsim package is uploaded, so remote workers need only the Python packages of
tests/python/requirements.txt.

--speedup runs the same campaign with 1 and then 2 local workers, checks that both tables are equal,
and prints the wall times and their ratio.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import os
import sys
import tempfile
import time
import traceback
import zipfile
from pathlib import Path

import numpy as np

from . import figures, master, metrics, scenarios
from .plots import sweep_figure as figure

PARAMS = ["Kl", "Ll", "Ml", "PS", "valve_delay", "law", "deactivation", "adaptive"]
PLANT_PARAMS = ["Kl", "Ll", "Ml", "PS", "valve_delay"]
CONTROLLER_PARAMS = ["law", "deactivation", "adaptive"]
HOLDS = [(t0, t1, sp) for t0, t1, sp in scenarios.sequence_segments() if sp is not None]


def hold_name(sp: float) -> str:
    return f"{sp * 1e3:g}mm"


RESULT_COLUMNS = (
    [f"{k}_{hold_name(sp)}" for _, _, sp in HOLDS for k in ("steady_error", "settle", "switch_rate")]
    + ["ramp_tracking_error", "max_steady_error", "max_settle", "switch_rate_mean", "fault_code", "faults"]
)
COLUMNS = ["run"] + PARAMS + ["status", "error"] + RESULT_COLUMNS + ["wall_s", "worker"]


# ------------------------------------------------------------------------------------------------
# The campaign's parameter table


def monte_carlo(runs: int, seed: int) -> list[dict]:
    """Loads within +-25 % of the nominal one, PS 7.5..11 bar, valve dead time 0.5..2 ms, every law
    (0..3), deactivation (0..3) and adaptive setting, drawn independently."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(runs):
        rows.append({
            "run": i,
            "Kl": float(scenarios.NOMINAL_LOAD["Kl"] * rng.uniform(0.75, 1.25)),
            "Ll": float(scenarios.NOMINAL_LOAD["Ll"] * rng.uniform(0.75, 1.25)),
            "Ml": float(scenarios.NOMINAL_LOAD["Ml"] * rng.uniform(0.75, 1.25)),
            "PS": float(rng.uniform(7.5e5, 11e5)),
            "valve_delay": float(rng.uniform(0.5e-3, 2e-3)),
            "law": int(rng.integers(0, 4)),
            "deactivation": int(rng.integers(0, 4)),
            "adaptive": bool(rng.integers(0, 2)),
        })
    return rows


def grid() -> list[dict]:
    """Full factorial: load scale 0.8/1/1.2 (all three terms), PS 8/9.5 bar, valve dead time 1/2 ms,
    laws 0-2, deactivation position/hysteresis, adaptive off/on: 144 runs."""
    rows = []
    for s in (0.8, 1.0, 1.2):
        for ps in (8e5, 9.5e5):
            for vd in (1e-3, 2e-3):
                for law in (0, 1, 2):
                    for deact in (2, 3):
                        for adaptive in (False, True):
                            rows.append({"run": len(rows), **{k: v * s for k, v in scenarios.NOMINAL_LOAD.items()},
                                         "PS": ps, "valve_delay": vd, "law": law, "deactivation": deact,
                                         "adaptive": adaptive})
    return rows


# ------------------------------------------------------------------------------------------------
# One run (in a worker)

_FMU_CACHE: dict = {}


def _install_fmus(fmus: dict) -> None:
    """Writes the FMU and export bytes to a worker-local directory once and points clutchsim at them."""
    key = hashlib.sha256(b"".join(fmus[k] for k in sorted(fmus))).hexdigest()[:16]
    if key not in _FMU_CACHE:
        d = Path(tempfile.gettempdir()) / f"clutch-sweep-{os.getpid()}-{key}"
        d.mkdir(parents=True, exist_ok=True)
        for name, data in fmus.items():
            (d / name).write_bytes(data)
        _FMU_CACHE[key] = d
    d = _FMU_CACHE[key]
    master.CONTROLLER_FMU = d / "ClutchController.fmu"
    master.ACTUATOR_FMU = d / "ClutchActuator.fmu"
    scenarios.use_exports(d)


def figures_of(res) -> dict:
    """The result columns of a run from its recorded signals."""
    out = {}
    errs, settles, rates = [], [], []
    t_last = float(res.t[-1]) + 1e-9
    for t0, t1, sp in HOLDS:
        n = hold_name(sp)
        if t1 > t_last:  # a run shorter than the sequence: the holds after its end are left empty
            out[f"steady_error_{n}"] = out[f"settle_{n}"] = out[f"switch_rate_{n}"] = np.nan
            continue
        e = metrics.steady_error(res, t0, t1, sp)
        st = metrics.settling_time(res, t0, t1, sp)
        sw = metrics.valve_transitions_per_second(res, t1 - 0.1, t1)
        out[f"steady_error_{n}"], out[f"settle_{n}"], out[f"switch_rate_{n}"] = e, (np.nan if st is None else st), sw
        errs.append(e)
        settles.append(np.inf if st is None else st)
        rates.append(sw)
    t0, t1 = next((a, b) for a, b, sp in scenarios.sequence_segments() if sp is None)
    m = (res.t >= t0 + 0.1) & (res.t <= t1)
    out["ramp_tracking_error"] = float(np.max(np.abs(res["position_true"][m] - res.ref[m]))) if m.any() else np.nan
    out["max_steady_error"] = float(max(errs)) if errs else np.nan
    out["max_settle"] = float(max(settles)) if settles and np.isfinite(max(settles)) else np.nan
    out["switch_rate_mean"] = float(np.mean(rates)) if rates else np.nan
    out["fault_code"] = int(np.max(res["fault_code"]))
    out["faults"] = "; ".join(metrics.invariant_violations(res))
    return out


def run_one(params: dict, fmus: dict, t_end: float = 3.0, h: float = 1e-3) -> dict:
    """One co-simulation; never raises for a model error (status "failed" + the message instead)."""
    import socket

    t = time.perf_counter()
    row = dict(params)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    log = io.StringIO()
    try:
        if params.get("crash_worker"):  # test hook: the worker process dies mid-run
            os._exit(70)
        _install_fmus(fmus)
        plant = {k: params[k] for k in PLANT_PARAMS if k in params}
        plant.update(params.get("extra_plant", {}))
        controller = {k: params[k] for k in CONTROLLER_PARAMS if k in params}
        controller.update(params.get("extra_controller", {}))
        with contextlib.redirect_stdout(log):  # fmpy prints the FMUs' log messages
            res = master.cosimulate(scenarios.clutch_sequence, t_end=t_end, h=h, controller=controller, plant=plant)
        row.update(figures_of(res))
        row["status"], row["error"] = "ok", ""
    except Exception as e:  # noqa: BLE001  recorded, not lost
        row["status"] = "failed"
        fmu_errors = [ln for ln in log.getvalue().splitlines() if "ERROR" in ln or "FATAL" in ln]
        row["error"] = "\n".join([f"{type(e).__name__}: {e}"] + fmu_errors + [traceback.format_exc(limit=3)])
    row["wall_s"] = time.perf_counter() - t
    return row


# ------------------------------------------------------------------------------------------------
# The campaign (client side)


def fmu_payload() -> dict:
    """The files a worker needs by name: both FMUs, presets.json and scenarios.json."""
    return {**{p.name: p.read_bytes() for p in (master.CONTROLLER_FMU, master.ACTUATOR_FMU)},
            **scenarios.export_files()}


def package_zip() -> Path:
    """The clutchsim package as a zip for Client.upload_file (remote workers import it from there)."""
    here = Path(__file__).resolve().parent
    path = Path(tempfile.mkdtemp(prefix="clutchsim-upload-")) / "clutchsim.zip"
    with zipfile.ZipFile(path, "w") as z:
        for f in sorted(here.rglob("*.py")):
            z.write(f, f.relative_to(here.parent).as_posix())
    return path


def run_campaign(rows: list[dict], client, t_end: float = 3.0, h: float = 1e-3, upload: bool = False,
                 progress: bool = False):
    """Submits every row, gathers one result row per run (crashed workers included); a DataFrame
    sorted by run. `progress`: a bar on stderr with the runs done and failed and the time left."""
    import pandas as pd
    from distributed import as_completed
    from tqdm import tqdm

    payload = fmu_payload()
    if upload:  # a remote cluster: the workers get the package this way (local ones have it installed)
        client.upload_file(str(package_zip()))
    (fmus,) = client.scatter([payload], broadcast=True, hash=False)  # one object, a fresh key
    futures = {}
    for r in rows:
        fut = client.submit(run_one, r, fmus, t_end, h, key=f"clutch-run-{r['run']}-{time.time_ns()}", pure=False)
        futures[fut] = r
    out, killed = [], []

    def record(fut, r):
        # run_one never raises for a model error (it returns status "failed"), so an exception
        # here is the cluster's: a killed worker, or a run that lost its inputs with it.
        if fut.status == "finished":
            try:
                out.append(fut.result())
                return True
            except Exception:  # noqa: BLE001  the result was lost with its worker
                return False
        return False

    bar = tqdm(total=len(rows), desc="runs", unit="run", disable=not progress, file=sys.stderr, smoothing=0.1,
               postfix={"failed": 0})
    failed = 0

    def advance(row):
        nonlocal failed
        failed += row.get("status") != "ok"
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)

    for fut in as_completed(futures):
        if record(fut, futures[fut]):
            advance(out[-1])
        else:
            killed.append(futures[fut])
        fut.release()
    # A dying worker takes the runs queued on it along (and the FMU bytes scattered to it); those
    # are run again one at a time with the bytes sent along, so only the run that kills its worker
    # again is recorded as crashed.
    for r in sorted(killed, key=lambda r: r["run"]):
        fut = client.submit(run_one, r, payload, t_end, h, key=f"clutch-rerun-{r['run']}-{time.time_ns()}", pure=False)
        try:
            fut.result()
        except Exception:  # noqa: BLE001  recorded below
            pass
        if not record(fut, r):
            exc = fut.exception()
            out.append({**r, "status": "crashed", "error": f"{type(exc).__name__}: {exc}", "worker": ""})
        advance(out[-1])
        fut.release()
    bar.close()
    df = pd.DataFrame(out)
    for c in COLUMNS:
        if c not in df:
            df[c] = np.nan if c in RESULT_COLUMNS or c == "wall_s" else ""
    extra = [c for c in df.columns if c not in COLUMNS]
    df = df[COLUMNS + extra].sort_values("run").reset_index(drop=True)
    for c in ("faults", "error", "worker", "status"):
        df[c] = df[c].astype(object).where(df[c].notna(), "").astype(str)
    return df


def local_client(workers: int, dashboard: bool = False):
    """A LocalCluster of `workers` single-threaded processes, with the dashboard on a free port if
    `dashboard`. Dask does not retry a task whose worker died (allowed-failures 0); run_campaign
    reruns those runs itself, one at a time."""
    import dask
    from distributed import Client, LocalCluster

    dask.config.set({"distributed.scheduler.allowed-failures": 0})
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0" if dashboard else None, silence_logs=40)
    return Client(cluster)


def connect(workers: int, scheduler: str | None, dashboard: bool = False):
    from distributed import Client

    if scheduler:
        return Client(scheduler)
    return local_client(workers, dashboard)


# ------------------------------------------------------------------------------------------------
# Output


def write_table(df, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".csv":
        df.to_csv(path, index=False)
    else:
        df.drop(columns=[c for c in ("extra_plant", "extra_controller") if c in df]).to_parquet(path, index=False)


def summary(df) -> str:
    ok = df[df.status == "ok"]
    lines = [f"{len(df)} runs: {len(ok)} ok, {int((df.status == 'failed').sum())} failed, "
             f"{int((df.status == 'crashed').sum())} crashed"]
    if len(ok):
        lines.append(f"worst steady-state error over the holds [mm]: median {ok.max_steady_error.median() * 1e3:.3f}, "
                     f"max {ok.max_steady_error.max() * 1e3:.3f}; within the 0.2 mm requirement: "
                     f"{int((ok.max_steady_error <= metrics.TOL).sum())}/{len(ok)}")
        lines.append(f"runs with faults or invariant violations: {int((ok.faults != '').sum())}")
        lines.append(f"{'law':>4} {'deact':>5} {'adapt':>5} {'runs':>4} {'max ss err [mm]':>15} {'max settle [ms]':>15} {'sw/s':>6}")
        for (law, de, ad), g in ok.groupby(["law", "deactivation", "adaptive"]):
            lines.append(f"{law:>4} {de:>5} {str(bool(ad)):>5} {len(g):>4} {g.max_steady_error.max() * 1e3:15.3f} "
                         f"{g.max_settle.max() * 1e3:15.0f} {g.switch_rate_mean.mean():6.0f}")
    for _, r in df[df.status != "ok"].iterrows():
        lines.append(f"run {r.run}: {r.status}: {r.error.splitlines()[0] if r.error else ''}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------


def timed_campaign(rows, workers, scheduler, t_end, h, progress: bool = True):
    t0 = time.perf_counter()
    client = connect(workers, scheduler, dashboard=progress)
    t1 = time.perf_counter()
    try:
        if progress:
            print(f"Dask dashboard: {client.dashboard_link}", flush=True)
        client.wait_for_workers(1 if scheduler else workers)
        t1 = time.perf_counter()
        df = run_campaign(rows, client, t_end, h, upload=bool(scheduler), progress=progress)
        t2 = time.perf_counter()
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None and not scheduler:
            cluster.close()
    return df, t1 - t0, t2 - t1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mode", choices=["mc", "grid"], default="mc")
    ap.add_argument("--runs", type=int, default=16, help="Monte Carlo runs (mode mc)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:port)")
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--out", type=Path, default=scenarios.ROOT / "results" / "sweep" / "sweep.parquet",
                    help="result table (.parquet or .csv); the figure goes beside it (.png)")
    ap.add_argument("--speedup", action="store_true", help="run with 1 and 2 local workers, print the ratio")
    a = ap.parse_args(argv)
    rows = monte_carlo(a.runs, a.seed) if a.mode == "mc" else grid()
    if a.speedup:
        df1, start1, wall1 = timed_campaign(rows, 1, None, a.t_end, a.step)
        df2, start2, wall2 = timed_campaign(rows, 2, None, a.t_end, a.step)
        same = df1[COLUMNS[:-2]].equals(df2[COLUMNS[:-2]])
        print(f"{len(rows)} runs: 1 worker {wall1:.2f} s, 2 workers {wall2:.2f} s (cluster start "
              f"{start1:.1f} s / {start2:.1f} s not included): speed-up {wall1 / wall2:.2f}x on "
              f"{os.cpu_count()} cores; tables equal: {same}")
        figures.record("sweep_speedup", runs=len(rows), one_worker=wall1, two_workers=wall2,
                       cores=os.cpu_count(), tables_equal=bool(same))
        df = df2
    else:
        df, start, wall = timed_campaign(rows, a.workers, a.scheduler, a.t_end, a.step)
        print(f"{len(rows)} runs on {a.scheduler or f'{a.workers} local workers'}: {wall:.2f} s "
              f"(+{start:.1f} s cluster start)")
    write_table(df, a.out)
    png = a.out.with_suffix(".png")
    figure(df, png)
    print(summary(df))
    print(f"wrote {a.out} and {png}")
    return 0  # failed runs are results (status column), not a failure of the campaign


if __name__ == "__main__":
    sys.exit(main())

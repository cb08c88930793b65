"""The Dask campaign of clutchsim.sweep: one row per run, reproducible from the seed, failed and crashed
runs recorded. One LocalCluster of 2 workers for the module; short runs (the clutch sequence to
1.4 s) keep it fast."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from clutchsim import sweep

T_END = 1.4  # the 24 mm and 16 mm holds and part of the ramp


@pytest.fixture(scope="module")
def client():
    c = sweep.local_client(2)
    c.wait_for_workers(2)
    yield c
    cluster = c.cluster
    c.close()
    cluster.close()


def test_campaign_table_and_reproducibility(client, tmp_path, figures):
    rows = sweep.monte_carlo(5, seed=11)
    assert rows == sweep.monte_carlo(5, seed=11)
    assert rows != sweep.monte_carlo(5, seed=12)
    a = sweep.run_campaign(rows, client, t_end=T_END)
    b = sweep.run_campaign(sweep.monte_carlo(5, seed=11), client, t_end=T_END)
    assert list(a.run) == [0, 1, 2, 3, 4]
    assert list(a.columns[: len(sweep.COLUMNS)]) == sweep.COLUMNS
    assert (a.status == "ok").all(), a.error.tolist()
    assert a[sweep.PARAMS].equals(pd.DataFrame(rows)[sweep.PARAMS])
    # identical parameters and identical results (wall time and worker aside)
    cols = ["run"] + sweep.PARAMS + ["status", "error"] + sweep.RESULT_COLUMNS
    assert a[cols].equals(b[cols])
    assert np.isfinite(a.max_steady_error).all()
    # the table survives Parquet and CSV
    for name in ("t.parquet", "t.csv"):
        sweep.write_table(a, tmp_path / name)
    back = pd.read_parquet(tmp_path / "t.parquet")
    assert back[cols].equals(a[cols])
    assert len(pd.read_csv(tmp_path / "t.csv")) == 5
    sweep.figure(a, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 10_000
    figures(sweep.summary(a))


def test_failed_and_crashed_runs_are_recorded(client):
    rows = sweep.monte_carlo(3, seed=3)
    rows[1]["valve_delay"] = -1.0  # outside the plant's range: fmi2SetReal errors
    rows[2]["crash_worker"] = True  # the worker process dies in the run
    df = sweep.run_campaign(rows, client, t_end=0.9)
    assert list(df.run) == [0, 1, 2]
    assert list(df.status) == ["ok", "failed", "crashed"]
    assert "valve_delay = -1 is outside its range" in df.error[1]
    assert "FMICallException" in df.error[1]
    assert "KilledWorker" in df.error[2]
    assert np.isnan(df.max_steady_error[1]) and np.isnan(df.max_steady_error[2])
    # the cluster recovers: the nanny restarts the worker and the next campaign runs
    again = sweep.run_campaign(sweep.monte_carlo(2, seed=3), client, t_end=0.9)
    assert (again.status == "ok").all()
    assert again.max_steady_error[0] == df.max_steady_error[0]  # run 0 has the same parameters


def test_progress_bar_counts_done_and_failed(client, capsys):
    rows = sweep.monte_carlo(2, seed=5)
    rows[1]["valve_delay"] = -1.0  # fails
    df = sweep.run_campaign(rows, client, t_end=0.3, progress=True)
    assert list(df.status) == ["ok", "failed"]
    bar = capsys.readouterr().err
    assert "runs: 100%" in bar and "2/2" in bar and "failed=1" in bar, bar


def test_dashboard_address_is_served():
    """The address the sweep prints answers (the dashboard needs bokeh, which is pinned)."""
    from urllib.request import urlopen

    c = sweep.local_client(1, dashboard=True)
    try:
        link = c.dashboard_link
        assert link.startswith("http://"), link
        with urlopen(link, timeout=30) as r:
            assert r.status == 200
    finally:
        cluster = c.cluster
        c.close()
        cluster.close()

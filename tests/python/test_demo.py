"""The demo (cargo xtask demo) writes a complete CSV and the figure, and reports no problem."""

import numpy as np

from clutchsim import master, metrics, scenarios
from clutchsim import demo


def test_demo_writes_csv_and_figure(tmp_path, capsys, figures):
    assert demo.main(["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    data = np.genfromtxt(tmp_path / "clutch_sequence.csv", delimiter=",", names=True)
    assert set(["time", "position_ref"] + master.ALL_SIGNALS) <= set(data.dtype.names)
    assert len(data) == 3001 and data["time"][-1] == 3.0
    png = (tmp_path / "clutch_sequence.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert "settle" in out and "physical checks: ok" in out
    figures("default demo table:\n" + out.split("\n", 1)[1].rsplit("wrote", 1)[0].rstrip())


def test_demo_options(tmp_path):
    args = demo.parse_args(["--law", "global", "--deactivation", "position", "--flow-model", "ideal",
                            "--load-error", "0.25", "--step", "0.005", "--out", str(tmp_path)])
    assert (args.law, args.deactivation, args.flow_model) == ("global", "position", "ideal")
    assert demo.main(["--law", "global", "--flow-model", "ideal", "--load-error", "0.25", "--step", "0.005",
                      "--out", str(tmp_path)]) == 0
    assert (tmp_path / "clutch_sequence.csv").exists()


def _hold_errors(out_dir, load_error):
    data = np.genfromtxt(out_dir / "clutch_sequence.csv", delimiter=",", names=True)
    res = master.Result(t=data["time"], ref=data["position_ref"], signals={n: data[n] for n in master.ALL_SIGNALS},
                       plant_params=scenarios.scaled_load(load_error))
    return [r["steady_error"] for r in metrics.segment_figures(res) if r["to"] is not None]


def test_demo_adaptive_learns_a_load_error(tmp_path, capsys, figures):
    """`--adaptive` is the one switch. Under a 30 % load error the paper's law stops millimetres off;
    the adaptive controller learns the load during the first hold (the estimate starts at the
    nominal curve) and holds every later one within 0.2 mm."""
    assert demo.main(["--load-error", "0.3", "--out", str(tmp_path / "paper")]) == 0
    assert demo.main(["--adaptive", "--load-error", "0.3", "--out", str(tmp_path / "adaptive")]) == 0
    out = capsys.readouterr().out
    assert "Clutch sequence: adaptive, combined law" in out
    paper, adaptive = _hold_errors(tmp_path / "paper", 0.3), _hold_errors(tmp_path / "adaptive", 0.3)
    figures("demo --load-error 0.3, hold errors [mm]: paper " + " ".join(f"{e * 1e3:.3f}" for e in paper)
            + "; --adaptive " + " ".join(f"{e * 1e3:.3f}" for e in adaptive))
    assert len(adaptive) == len(paper) == 4
    assert max(paper) > 1e-3
    assert max(adaptive) < 0.5e-3 and max(adaptive[1:]) < metrics.TOL

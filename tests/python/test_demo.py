"""The demo (cargo xtask demo) writes a complete CSV and the figure, and reports no problem."""

import numpy as np

import cosim
import demo


def test_demo_writes_csv_and_figure(tmp_path, capsys, figures):
    assert demo.main(["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    data = np.genfromtxt(tmp_path / "clutch_sequence.csv", delimiter=",", names=True)
    assert set(["time", "position_ref"] + cosim.ALL_SIGNALS) <= set(data.dtype.names)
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

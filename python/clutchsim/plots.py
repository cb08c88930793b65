"""The figures: one run over the clutch sequence like the paper's figures 6-8 (the demo), and the
worst steady-state error over a campaign's parameter space (the sweep)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

from .master import Result  # noqa: E402
from .metrics import STROKE, TOL  # noqa: E402
from .scenarios import NOMINAL_LOAD, sequence_segments  # noqa: E402

MODE_NAMES = ["off", "local w1", "global w2", "fault"]


def run_figure(res: Result, title: str, path: Path):
    t = res.t
    mm = 1e3
    fig, ax = plt.subplots(4, 1, figsize=(10, 9.5), sharex=True,
                           gridspec_kw={"height_ratios": [3, 2, 1.3, 1.3]})
    ax[0].plot(t, res.ref * mm, "k--", lw=1.2, label="reference $x_1^*$")
    ax[0].plot(t, res["position_true"] * mm, "C0", lw=1.4, label="position $x_1$ (true)")
    ax[0].set_ylabel("position [mm]")
    ax[0].set_ylim(0, STROKE * mm)
    ax[0].legend(loc="upper right")

    err = (res["position_true"] - res.ref) * mm
    ax[1].axhspan(-TOL * mm, TOL * mm, color="C2", alpha=0.2, label="±0.2 mm band")
    ax[1].plot(t, err, "C3", lw=1.0, label="error $x_1 - x_1^*$")
    # the errors during the moves (up to 18 mm) would hide the band: show ±1 mm only
    ax[1].set_ylabel("error [mm]\n(clipped at ±1)")
    ax[1].set_ylim(-1.0, 1.0)
    ax[1].legend(loc="lower right", ncol=2)

    valve = res["valve_supply"].astype(float) - res["valve_exhaust"].astype(float)
    ax[2].step(t, valve, where="post", color="C1", lw=0.8)
    ax[2].set_yticks([-1, 0, 1], ["exhaust", "closed", "supply"])
    ax[2].set_ylim(-1.4, 1.4)
    ax[2].set_ylabel("valves")

    ax[3].step(t, res["mode"], where="post", color="C4", lw=1.0)
    ax[3].set_yticks(range(4), MODE_NAMES)
    ax[3].set_ylim(-0.4, 3.4)
    ax[3].set_ylabel("mode")
    ax[3].set_xlabel("time [s]")
    ax[3].set_xlim(t[0], t[-1])

    # segment boundaries of the sequence on every panel
    for a in ax:
        a.grid(True, alpha=0.3)
        for t0, _, _ in sequence_segments():
            a.axvline(t0, color="0.6", lw=0.6, ls=":")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def sweep_figure(df, path: Path) -> None:
    ok = df[df.status == "ok"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharey=True)
    load = ok.Kl / NOMINAL_LOAD["Kl"]
    for ax, x, label in ((axes[0], load, "plant Kl / nominal"), (axes[1], ok.PS / 1e5, "supply PS [bar]"),
                         (axes[2], ok.valve_delay * 1e3, "valve dead time [ms]")):
        for law, g in ok.groupby("law"):
            ax.scatter(x[g.index], g.max_steady_error * 1e3, s=18, label=f"law {law}")
        ax.axhline(TOL * 1e3, color="k", lw=0.8, ls="--")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("worst steady-state error over the holds [mm]")
    axes[0].set_yscale("log")
    axes[-1].legend(fontsize=8)
    fig.suptitle(f"{len(ok)} runs; dashed: the 0.2 mm requirement")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)

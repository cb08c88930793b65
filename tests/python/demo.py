"""Co-simulate the clutch sequence through fmpy and write results/ (run by `cargo xtask demo`).

Writes <out>/clutch_sequence.csv (every signal, SI units) and <out>/clutch_sequence.png (like the
paper's figures 6-8: reference and position, position error with the 0.2 mm band, valve commands,
active mode), and prints per segment the settling time against the physical bounds, the
steady-state error and the valve switches per second while holding.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import cosim  # noqa: E402

MODE_NAMES = ["off", "local w1", "global w2", "fault"]


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--law", choices=cosim.LAWS, default="combined")
    p.add_argument("--deactivation", choices=cosim.DEACTIVATIONS, default="hysteresis")
    p.add_argument("--adaptive", action="store_true",
                   help="the adaptive controller (FMU parameter adaptive = true): learns the load, for --load-error")
    p.add_argument("--flow-model", choices=cosim.FLOW_MODELS, default="orifice")
    p.add_argument("--load-error", type=float, default=0.0, metavar="FRACTION",
                   help="plant's Kl, Ll, Ml scaled by 1+FRACTION (the controller keeps the nominal load)")
    p.add_argument("--step", type=float, default=0.001, metavar="SECONDS", help="communication step")
    p.add_argument("--out", type=Path, default=Path("results"), metavar="DIR")
    return p.parse_args(argv)


def plot(res: cosim.Result, title: str, path: Path):
    t = res.t
    mm = 1e3
    fig, ax = plt.subplots(4, 1, figsize=(10, 9.5), sharex=True,
                           gridspec_kw={"height_ratios": [3, 2, 1.3, 1.3]})
    ax[0].plot(t, res.ref * mm, "k--", lw=1.2, label="reference $x_1^*$")
    ax[0].plot(t, res["position_true"] * mm, "C0", lw=1.4, label="position $x_1$ (true)")
    ax[0].set_ylabel("position [mm]")
    ax[0].set_ylim(0, cosim.STROKE * mm)
    ax[0].legend(loc="upper right")

    err = (res["position_true"] - res.ref) * mm
    ax[1].axhspan(-cosim.TOL * mm, cosim.TOL * mm, color="C2", alpha=0.2, label="±0.2 mm band")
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
        for t0, _, _ in cosim.SEQUENCE_SEGMENTS:
            a.axvline(t0, color="0.6", lw=0.6, ls=":")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    args = parse_args(argv)
    controller = {"law": cosim.LAWS[args.law], "deactivation": cosim.DEACTIVATIONS[args.deactivation]}
    if args.adaptive:
        controller.update(cosim.ADAPTIVE)
    plant = {"flow_model": cosim.FLOW_MODELS[args.flow_model], **cosim.scaled_load(args.load_error)}
    res = cosim.cosimulate(h=args.step, controller=controller, plant=plant)

    args.out.mkdir(parents=True, exist_ok=True)
    csv = args.out / "clutch_sequence.csv"
    png = args.out / "clutch_sequence.png"
    cosim.write_csv(res, csv)
    title = (f"Clutch sequence: {'adaptive, ' if args.adaptive else ''}{args.law} law, {args.deactivation} deactivation, {args.flow_model} flow, "
             f"load error {args.load_error:+.0%}, step {args.step * 1e3:g} ms")
    plot(res, title, png)

    print(title)
    print(cosim.format_figures(cosim.segment_figures(res)))
    problems = cosim.invariant_violations(res)
    n_switch = int(res["switch_count"][-1])
    print(f"valve switches in total: {n_switch} ({n_switch / res.t[-1]:.0f}/s); "
          f"time in modes: " + ", ".join(f"{MODE_NAMES[m]} {np.mean(res['mode'] == m):.0%}" for m in range(4)))
    print("physical checks: " + ("ok (valves never both open, no fault, inside the stroke, pressure bounds)"
                                 if not problems else "; ".join(problems)))
    print(f"wrote {csv} and {png}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

"""Co-simulate the clutch sequence through fmpy and write results/ (`cargo xtask demo`, or
`python -m clutchsim.demo` after `cargo xtask package`).

Writes <out>/clutch_sequence.csv (every signal, SI units) and <out>/clutch_sequence.png (like the
paper's figures 6-8: reference and position, position error with the 0.2 mm band, valve commands,
active mode), and prints per segment the settling time against the physical bounds, the
steady-state error and the valve switches per second while holding.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from . import figures, master, metrics, scenarios
from .plots import MODE_NAMES, run_figure


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--law", choices=scenarios.LAWS, default="combined")
    p.add_argument("--deactivation", choices=scenarios.DEACTIVATIONS, default="hysteresis")
    p.add_argument("--adaptive", action="store_true",
                   help="the adaptive controller (FMU parameter adaptive = true): learns the load, for --load-error")
    p.add_argument("--flow-model", choices=scenarios.FLOW_MODELS, default="orifice")
    p.add_argument("--load-error", type=float, default=0.0, metavar="FRACTION",
                   help="plant's Kl, Ll, Ml scaled by 1+FRACTION (the controller keeps the nominal load)")
    p.add_argument("--step", type=float, default=0.001, metavar="SECONDS", help="communication step")
    p.add_argument("--out", type=Path, default=Path("results"), metavar="DIR")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    controller = {"law": scenarios.LAWS[args.law], "deactivation": scenarios.DEACTIVATIONS[args.deactivation]}
    if args.adaptive:
        controller.update(scenarios.preset("adaptive"))
    plant = {"flow_model": scenarios.FLOW_MODELS[args.flow_model], **scenarios.scaled_load(args.load_error)}
    res = master.cosimulate(h=args.step, controller=controller, plant=plant)

    args.out.mkdir(parents=True, exist_ok=True)
    csv = args.out / "clutch_sequence.csv"
    png = args.out / "clutch_sequence.png"
    master.write_csv(res, csv)
    title = (f"Clutch sequence: {'adaptive, ' if args.adaptive else ''}{args.law} law, {args.deactivation} deactivation, {args.flow_model} flow, "
             f"load error {args.load_error:+.0%}, step {args.step * 1e3:g} ms")
    run_figure(res, title, png)

    rows = metrics.segment_figures(res)
    print(title)
    print(metrics.format_figures(rows))
    problems = metrics.invariant_violations(res)
    n_switch = int(res["switch_count"][-1])
    figures.record("clutch_sequence", title=title, step=args.step, segments=rows, switches=n_switch,
                   t_end=float(res.t[-1]), problems=problems)
    print(f"valve switches in total: {n_switch} ({n_switch / res.t[-1]:.0f}/s); "
          f"time in modes: " + ", ".join(f"{MODE_NAMES[m]} {np.mean(res['mode'] == m):.0%}" for m in range(4)))
    print("physical checks: " + ("ok (valves never both open, no fault, inside the stroke, pressure bounds)"
                                 if not problems else "; ".join(problems)))
    print(f"wrote {csv} and {png}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

"""The sections of docs/results.md: what measures each (its commands) and how its data reads as text.

Prose here states what is measured and which test guards it; every number comes from the data of the
run (docs/results/<section>.json), including the bounds the tests assert where they record them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..metrics import TOL

PY = ".venv/bin/python"


@dataclass
class Run:
    command: str
    env: dict = field(default_factory=dict)
    # For a Rust program that prints a table: the part of its output the page shows.
    printed: Callable[[str], str] | None = None
    # Files the run writes that the docs show: {written: kept in the repository}.
    keep: dict = field(default_factory=dict)

    def env_prefix(self) -> str:
        return "".join(f"{k}={v} " for k, v in self.env.items())


@dataclass
class Section:
    title: str
    runs: list[Run]
    render: Callable[[dict], str]


# ------------------------------------------------------------------------------------------------
# Formatting


def ms(v) -> str:
    return "unsettled" if v is None else f"{v * 1e3:.0f} ms"


def mm(v, digits=3) -> str:
    return f"{v * 1e3:.{digits}f} mm"


def span(values, fmt) -> str:
    """lo-hi in fmt, the unit written once ("64-78 ms", "0.98-1.04x")."""
    lo, hi = fmt(min(values)), fmt(max(values))
    if lo == hi:
        return lo
    number = lo.rstrip("x").split(" ")[0]
    return f"{number}-{hi}"


def count(v: float) -> str:
    """An integer count with a space every three digits, as the docs write them (28 564)."""
    return f"{v:,.0f}".replace(",", " ")


def code(text: str) -> str:
    return f"```text\n{text.rstrip()}\n```"


def records(data: dict, name: str, run: int | None = None) -> list[dict]:
    runs = data["runs"] if run is None else [data["runs"][run]]
    return [r for rn in runs for r in rn["records"] if r["name"] == name]


def one(data: dict, name: str, run: int | None = None) -> dict:
    found = records(data, name, run)
    if len(found) != 1:
        raise ValueError(f"{data['section']}: {len(found)} records {name}, expected one")
    return found[0]


def tests(data: dict, prefix: str) -> list[dict]:
    """The fmpy suite's records of the tests whose name starts with prefix."""
    return [r for r in records(data, "pytest") if r["test"].startswith(prefix)]


def adaptive_summaries(fmpy: dict) -> tuple[dict, dict, dict]:
    """The fmpy run's summaries of the adaptive preset, the paper's law and the preview preset."""
    by = {r["controller"]: r for r in tests(fmpy, "test_") if "controller" in r}
    return by["adaptive"], by["paper"], by["adaptive_preview"]


def is_move(r) -> bool:
    return r["to"] is not None and abs(r["to"] - r["from"]) > TOL


def is_hold(r) -> bool:
    return r["to"] is not None


def ratio(settle, bound) -> str:
    return "unsettled" if settle is None else f"{settle / bound:.2f}x"


def minutes(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{int(s // 60)} min {s % 60:.0f} s"


def source(data: dict) -> str:
    """The section's commands, and where and when they ran."""
    cmds = "; ".join(f"`{r['command']}` ({minutes(r['seconds'])})" for r in data["runs"])
    dirty = " with uncommitted changes" if data["uncommitted_changes"] else ""
    return f"*Measured by {cmds}; commit {data['commit']}{dirty}, {data['date']}, {data['cores']} cores.*"


# ------------------------------------------------------------------------------------------------
# The clutch sequence (the demo)


def segment_table(segs: list[dict]) -> str:
    lines = ["| segment | move | settle (0.2 mm band) | ideal bound | plant, valve held open | steady error | "
             "switches/s in the hold |", "|---|---|---|---|---|---|---|"]
    for i, r in enumerate(segs):
        seg = f"{r['t0']:.1f}-{r['t1']:.1f} s"
        if r["to"] is None:
            end = next((s["to"] for s in segs[i + 1:] if s["to"] is not None), r["from"])
            lines.append(f"| {seg} | ramp {r['from'] * 1e3:.0f} → {end * 1e3:.0f} mm | max tracking error "
                         f"{mm(r['tracking_error'])} | | | | |")
        elif is_move(r):
            lines.append(f"| {seg} | {r['from'] * 1e3:.0f} → {r['to'] * 1e3:.0f} mm | {ms(r['settle'])} | "
                         f"{ms(r['ideal_bound'])} | {ms(r['valve_open_time'])} | {mm(r['steady_error'])} | "
                         f"{r['switch_rate']:.0f} |")
        else:
            lines.append(f"| {seg} | hold {r['to'] * 1e3:.0f} mm | (in the band) | | | {mm(r['steady_error'])} | "
                         f"{r['switch_rate']:.0f} |")
    return "\n".join(lines)


def render_sequence(data: dict) -> str:
    demo, coarse = one(data, "clutch_sequence", 0), one(data, "clutch_sequence", 1)
    segs = demo["segments"]
    moves = [r for r in segs if is_move(r)]
    worst = max(r["settle"] / r["valve_open_time"] for r in moves)
    coarse_holds = [r for r in coarse["segments"] if is_hold(r)]
    # the set-point changes: the hold after the ramp starts a fraction of a mm off, which is no move
    coarse_moves = [r for r in coarse["segments"] if r["to"] is not None and abs(r["to"] - r["from"]) > 1e-3]
    held = ", ".join(f"{r['to'] * 1e3:.0f} mm: {mm(r['steady_error'], 2)} and {r['switch_rate']:.0f} switches/s"
                     for r in coarse_holds)
    ratios = ", ".join(f"{r['to'] * 1e3:.0f} mm {ratio(r['settle'], r['valve_open_time'])}" for r in coarse_moves)
    return f"""`cargo xtask demo`: {demo['title']}. It writes `results/clutch_sequence.csv` and
`results/clutch_sequence.png`.

{segment_table(segs)}

{demo['switches']} valve transitions in {demo['t_end']:.0f} s. Every move settles within {(worst - 1) * 100:.0f} % of the
time the plant itself needs with the right valve held open. Physical checks: {'; '.join(demo['problems']) or 'none violated'}.
Guarded: `test_clutch_sequence` (every law that moves across the stroke, every deactivation rule, both valve
models; its bounds are in the fmpy suite's section below). The milliseconds and the transition count are
measured only.

### 10 ms communication steps

The second command: the controller then holds its inputs for 10 samples and sees measurements up to 10 ms
old. The holds end at {held}; the moves take {ratios} of the plant's own time. Measured only.
"""


# ------------------------------------------------------------------------------------------------
# The fmpy suite


def render_fmpy(data: dict) -> str:
    step = tests(data, "test_3mm_step_ideal[")
    fast = [r for r in step if r["guarded"] and r["limit"] <= 0.1 + 1e-12]
    slow = [r for r in step if r["guarded"] and r["limit"] > 0.1 + 1e-12]
    margin = step[0]["margin"]
    stroke = tests(data, "test_full_stroke[")
    by_flow = {f: [r for r in stroke if r["guarded"] and r["flow_model"] == f] for f in (0, 1)}

    def ratios(rs):
        return span([r["settle"] / r["bound"] for r in rs], lambda v: f"{v:.2f}x")

    load = tests(data, "test_load_model_error[")
    holds = [s for r in load for s in r["segments"] if is_hold(s)]
    off = [s for s in holds if s["steady_error"] >= TOL]
    chatter = [s for s in off if s["switch_rate"] > 5]
    loads = sorted({abs(r["load_error"]) for r in load})
    return f"""The two test files of the suite that measure the controllers in closed loop (all of it runs in `cargo xtask test`); pytest prints every figure at the end.

- **3 mm steps**, ideal valves, the laws that move across the stroke: they settle in
  {span([r['settle'] for r in fast], ms)} (the paper's 0.1 s requirement). Where the plant itself needs more
  than 0.1 s / {margin} with a valve held open ({span([r['plant_time'] for r in slow], ms)}), they settle in
  {span([r['settle'] for r in slow], ms)}. Guarded at 0.1 s, or {margin}x the physical bound where that exceeds it
  (`test_3mm_step_ideal`); the ranges are measured only.
- **Full strokes** 1 ↔ 24 mm and 0.5 ↔ 24.5 mm: {ratios(by_flow[0])} the ideal bound
  |x3*(end) − x3*(start)|/(R·T0·Umax) with the ideal valves; {ratios(by_flow[1])} the plant's own valve-open
  time with the orifice valves. Guarded: `test_full_stroke`, within {by_flow[0][0]['margin']}x (ideal) and
  {by_flow[1][0]['margin']}x (orifice), for the combined and the global law with both position rules; the same
  margins bound every move of `test_clutch_sequence`.
- **Wrong load model** (the plant's Kl, Ll, Ml all {' or '.join(f'±{v:.0%}' for v in loads)} off the
  controller's, the clutch sequence, every law and position rule): the paper's laws stop
  {span([s['steady_error'] for s in off], lambda v: f'{v * 1e3:.0f} mm')} off in {len(off)} of {len(holds)} holds,
  and in {len(chatter)} of those chatter at {span([s['switch_rate'] for s in chatter], lambda v: f'{v:.0f}')}
  switches/s. Measured only (`test_load_model_error` asserts only the physical invariants).
- **Communication steps**: 0.5 ms steps reproduce the 1 ms run bit for bit (valve commands, positions,
  pressures in every sample), also in the sliding regimes of the global and local laws with the plain
  position band; at 5 ms the controller holds its inputs for 5 samples. Guarded: `test_communication_steps`,
  `test_half_step_bit_identical`. `{PY} -m pytest tests/python --half-step-check` runs every plain 1 ms
  co-simulation of the suite again at 0.5 ms and requires the same bits (about doubles the suite's time; not
  part of `cargo xtask test`).
{render_adaptive_fmpy(data)}"""


def render_adaptive_fmpy(data: dict) -> str:
    a, p, pv = adaptive_summaries(data)
    # the moves (the hold after the ramp starts inside the band: no settling there)
    nominal = [r for r in tests(data, "test_nominal_load_no_loss") if r["combined"] > 0]
    settle = lambda key: " / ".join(f"{r[key] * 1e3:.0f}" for r in nominal)  # noqa: E731
    return f"""
### The adaptive controller in the fmpy suite

`tests/python/test_adaptive.py`: orifice valves, 1 ms valve delay, 10 µm / 1 kPa RMS sensor noise; two clutch
sequences, the first learns from the nominal curve, the holds of the second are measured; over the
3 × 3 × 3 grid of Kl, Ll, Ml ∈ {{−30 %, 0, +30 %}} and 10 seeded draws from the box ({a['holds']} holds). A hold is
on target when it ends within 0.2 mm and switches less than 5 times a second while holding.

| controller | holds on target | steady error, mean / worst | guarded by |
|---|---|---|---|
| adaptive with the 30 ms preview (`adaptive_preview`) | {pv['on_target']} / {pv['holds']} | worst {mm(pv['worst'])} | `test_full_target_with_reference_preview` (every hold) |
| adaptive (`adaptive = true`) | {a['on_target']} / {a['holds']} | {mm(a['mean'])} / {mm(a['worst'])} | `test_adaptive_beats_the_paper_under_load_error` (at least {a['guard']}, every hold within 0.2 mm) |
| the paper's combined law | {p['on_target']} / {p['holds']} | {mm(p['mean'])} / {mm(p['worst'])} | measured only |

`test_full_target` is a strict expected failure: it fails the suite once every hold of the adaptive preset
meets the target, so that the guard is raised. "While holding" (`clutchsim.metrics.holding_switch_rate`):
from the instant the piston has arrived within 0.2 mm for good, without the closing of the valve that made
the move; why a count from each hold's first sample misses: [experiments/ramp-end-holds.md](experiments/ramp-end-holds.md).

With the nominal load the adaptive controller settles as the combined law does: {settle('adaptive')} ms
against {settle('combined')} ms for the {' / '.join(f"{r['to'] * 1e3:.0f}" for r in nominal)} mm moves.
Guarded within 5 % + 2 ms: `test_nominal_load_no_loss`.
"""


def readme_table(data: dict[str, dict]) -> str:
    """The README's results table: the presets under a load error, from the fmpy section's run."""
    fmpy = data["fmpy"]
    a, p, pv = adaptive_summaries(fmpy)
    missed = [f"{r['hold'] * 1e3:.0f} mm" for r in tests(fmpy, "test_adaptive_beats") if "hold" in r and r["hits"] < r["cases"]]
    misses = f" (misses in the {', '.join(missed)} hold{'s' if len(missed) > 1 else ''})" if missed else ""

    def row(name, r, note="", bold=False):
        count = f"{r['on_target']} / {r['holds']}"
        return f"| {name} | {f'**{count}**' if bold else count}{note} | {mm(r['mean'])} / {mm(r['worst'])} |"

    return "\n".join([
        "| preset | holds on target | mean / worst steady error |", "|---|---|---|",
        row("tuned, with the 30 ms preview (`adaptive_preview`)", pv, bold=pv["on_target"] == pv["holds"]),
        row("tuned (`adaptive = true`)", a, note=misses),
        row("the paper (FMU defaults)", p),
        "",
        f"Guarded by tests: every hold with the preview, and at least {a['guard']} without it "
        f"(`{fmpy['runs'][0]['command']}`, {fmpy['commit']}, {fmpy['date']}).",
    ])


def render_fmpy_spread(data: dict) -> str:
    rows = [one(data, "fmpy_spread", i) for i in range(len(data["runs"]))]
    lines = ["| preset | noise seeds | holds on target | counted from each hold's second sample |", "|---|---|---|---|"]
    for r in rows:
        name = "adaptive_preview" if r["preview"] else "adaptive"
        lines.append(f"| {name} | {', '.join(map(str, r['seeds']))} | {r['on_target']} / {r['holds']} | "
                     f"{r['from_second_sample']} / {r['holds']} |")
    table = "\n".join(lines)
    return f"""The fmpy suite's adaptive grid over several sensor-noise seeds. Measured only;
how each mechanism was measured: [experiments/adaptive-mechanisms.md](experiments/adaptive-mechanisms.md).

{table}
"""


# ------------------------------------------------------------------------------------------------
# The Rust simulations (control/tests/plant_sim): the comparison table and the spread


def table_lines(out: str) -> str:
    return "\n".join(line for line in out.splitlines() if line.startswith("|"))


def render_adaptive_table(data: dict) -> str:
    return f"""The plant crate directly (the same plant, sensors and sequences as the FMUs), every controller
against the nominal load and six load errors (Kl, Ll, Ml scaled). Each cell: worst steady-state error over the
24, 16, 8 and 6 mm holds, worst settling time of the three moves against the plant's own bound (valve held
open the whole way), worst switch rate while holding, holds meeting both < 0.2 mm and < 5 switches/s while
holding. Measured only: the Rust tests (control/tests/adaptive.rs) guard the adaptive
controller over other spreads, below.

{data['runs'][0]['printed']}
"""


def render_rust_spread(data: dict) -> str:
    rows = [one(data, "rust_spread", i) for i in range(len(data["runs"]))]
    lines = ["| settings | plant seeds | holds on target, switches counted while holding | counted over the last "
             "0.2 s instead | worst steady error |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {'adaptive preset' + (', ' + r['set'] if r['set'] else '')} | {r['seeds'][0]}-{r['seeds'][-1]} | "
                     f"{r['while_holding']} / {r['holds']} | {r['on_target']} / {r['holds']} | {mm(r['worst'])} |")
    table = "\n".join(lines)
    return f"""The adaptive_cases example (the 8 corners and 3 draws of the Rust test, 5 holds each) over several plant seeds.
Guarded over the same seeds: `target_over_twelve_plant_seeds` and
`target_with_reference_preview` (control/tests/adaptive.rs; their bounds are there).

{table}
"""


# ------------------------------------------------------------------------------------------------
# Speed, plant accuracy, firmware, win64, sweeps, CI


def render_bench(data: dict) -> str:
    return f"""Release builds, both float types side by side in one run. Measured only (the
machine is shared: the ratios are the figures to read).

{code(data['runs'][0]['printed'])}
"""


def program_lines(out: str) -> str:
    """What the programs print, without the test harness's own lines (`test name ... ok`, and the
    unit tests cargo bench lists as ignored)."""
    lines = []
    for line in out.splitlines():
        if line.startswith("test ") and " ... " in line:
            line = line.split(" ... ", 1)[1]
        if line.strip() and line.strip() not in ("ok", "ignored") and not line.startswith(("running ", "test result:")):
            lines.append(line)
    return "\n".join(lines)


def render_plant(data: dict) -> str:
    return f"""plant/tests/plant.rs, three tests with what they print. Guarded, each by its
test: `convergence_against_tight_references` (the position against the same integrator at tolerance 1e-12
and the fixed-step RK4 at 10 µs), `bit_identical_for_any_communication_step` (bit for bit) and
`mass_balance_against_separately_integrated_flow` (the bounds are in the tests).

{code(data['runs'][0]['printed'])}
"""


def render_pil(data: dict) -> str:
    traces = records(data, "pil_trace")
    builds = {r["build"]: r for r in records(data, "pil_build")}
    budget = one(data, "pil_budgets")
    names = sorted({(r["trace"], r["case"], r["preset"]) for r in traces})
    cell = {(r["build"], r["trace"]): r for r in traces}
    lines = ["| trace (preset) | f32 (product), mean / max instructions | f64 (feature `f64`) |", "|---|---|---|"]
    for k, case, preset in names:
        lines.append(f"| {case} (`{preset}`) | " + " | ".join(
            f"{count(cell[(b, k)]['mean'])} / {count(cell[(b, k)]['max'])}" for b in ("f32", "f64")) + " |")
    f32, f64 = builds["f32"], builds["f64"]
    lines.append(f"| boot (controller from the build-time eps table) | {count(f32['boot'])} | {count(f64['boot'])} |")
    lines.append(f"| release image flash / static RAM | {count(f32['flash'])} B / {count(f32['ram'])} B | "
                 f"{count(f64['flash'])} B / {count(f64['ram'])} B |")
    samples = sum(r["samples"] for r in traces if r["build"] == "f32")
    same = all(r["identical"] for r in traces)
    worst = max(traces, key=lambda r: r["max"] if r["build"] == "f32" else 0)
    table = "\n".join(lines)
    identical = "are identical to the controller FMU's" if same else "DIFFER from the controller FMU's"
    presets = "; ".join(f"{p['what']} {count(p['budget'])}" for p in budget["presets"])
    return f"""Details and commands: [ecu/README.md](../ecu/README.md). The firmware computes in f32, the
Cortex-M4F's hardware float (the FMU's `precision` = 1); the `f64` cargo feature builds the f64 controller
(the FMU's default `precision` = 0). Each build runs under QEMU (mps2-an386, Cortex-M4) on sensor traces of
FMU co-simulations at the matching precision and preset. Valve decisions, mode, fault flags and the bits of
the velocity estimate and of x3 {identical} in every sample of every
trace ({count(samples)} per build). Guarded: `cargo xtask pil` fails on any difference. Instructions counted by
QEMU's `-icount`, the whole 1 kHz task:

{table}

At one instruction per cycle on a 100 MHz Cortex-M4F the f32 step takes at most {worst['max'] / 1e3:.1f} % of the
1 ms period ({worst['case']}); f64 costs {f64['mean'] / f32['mean']:.1f}x on average and {f64['max'] / f32['max']:.0f}x in the
worst sample, so it suits only a double-precision FPU (Cortex-M7). Guarded: `cargo xtask pil` fails if the
f32 build's worst step reaches {count(budget['step'])} instructions, or its image {budget['flash'] // 1024} KiB flash /
{budget['ram'] // 1024} KiB RAM (flash = text + data, RAM = data + bss of `llvm-size`), and per preset: {presets}.
"""


def render_win64(data: dict) -> str:
    r = one(data, "win64")
    dlls = sorted({d for names in r["imports"].values() for d in names})
    return f"""Both DLLs import only Windows system DLLs ({', '.join(dlls)}). The closed loop over the
clutch sequence through `tools/cosim-host` under {r['wine']} gives the same valve decisions and every plant output
equal to the last bit as the linux64 run ({len(r['load_errors'])} runs, load errors {', '.join(r['load_errors'])};
{r['trace_lines']} trace lines). Guarded: `cargo xtask test` fails on any difference.
"""


def render_sweep(data: dict) -> str:
    r = one(data, "sweep_speedup")
    return f"""{r['runs']} Monte Carlo co-simulations took {r['one_worker']:.2f} s on one Dask worker and
{r['two_workers']:.2f} s on two ({r['one_worker'] / r['two_workers']:.2f}x on {r['cores']} cores), with
{'identical' if r['tables_equal'] else 'DIFFERENT'} result tables. Measured only.
"""


def render_ci(data: dict) -> str:
    run = data["runs"][0]
    phases = records(data, "test_phase")
    lines = ["| phase of `cargo xtask test` | wall | CPU (user + sys) |", "|---|---|---|"]
    lines += [f"| {p['phase']} | {p['wall']:.0f} s | {p['cpu']:.0f} s |" for p in phases]
    table = "\n".join(lines)
    return f"""`.ci/run` is the README's test command on a clean clone of the commit, what CI runs: the setup, a
cold build and every test. It took {minutes(run['seconds'])} in all. Measured only.

{table}
"""


SECTIONS: dict[str, Section] = {
    "sequence": Section("The clutch sequence", [
        Run("cargo xtask demo", keep={"results/clutch_sequence.png": "docs/clutch_sequence.png"}),
        Run(f"{PY} -m clutchsim.demo --step 0.01 --out results/step-10ms"),
    ], render_sequence),
    "fmpy": Section("The fmpy suite", [Run(f"{PY} -m pytest -q tests/python/test_closed_loop.py tests/python/test_adaptive.py")], render_fmpy),
    "fmpy_spread": Section("The adaptive controller over sensor-noise seeds", [
        Run(f"{PY} -m clutchsim.experiments.spread_fmpy --preview 11 12 13 14 15 16"),
        Run(f"{PY} -m clutchsim.experiments.spread_fmpy 11 12 13 14 15 16"),
    ], render_fmpy_spread),
    "adaptive_table": Section("Comparison table", [
        Run("cargo run -q -p clutch-control --release --example adaptive_table", printed=table_lines),
    ], render_adaptive_table),
    "rust_spread": Section("The adaptive controller over plant seeds", [
        Run(f"{PY} -m clutchsim.experiments.spread " + " ".join(map(str, range(11, 23)))),
        Run(f"{PY} -m clutchsim.experiments.spread " + " ".join(map(str, range(11, 23))), env={"SET": "ref_preview=0.03"}),
    ], render_rust_spread),
    "bench": Section("Speed", [Run("cargo xtask bench", printed=program_lines)], render_bench),
    "plant": Section("Plant accuracy", [
        Run("cargo test -p clutch-plant --release --test plant -- --nocapture --test-threads 1 "
            "convergence_against_tight_references bit_identical_for_any_communication_step "
            "mass_balance_against_separately_integrated_flow", printed=program_lines),
    ], render_plant),
    "pil": Section("ECU firmware", [Run("cargo xtask pil")], render_pil),
    "win64": Section("win64", [Run("cargo xtask win64")], render_win64),
    "sweep": Section("Sweeps", [Run("cargo xtask sweep -- --speedup --runs 16")], render_sweep),
    "ci": Section("CI", [Run("bash scripts/clean-clone-ci.sh")], render_ci),
}


HEADER = """# Measured results

This page is generated: `cargo xtask report` runs every command named below and writes it from what they
recorded (`cargo xtask report SECTION` measures one section again; the data is in
[results/](results/)). Do not edit it by hand: a test fails when the page is not what its data renders to.
The machine is a shared 2-core one, so timings are indicative. Each figure is either **guarded** by a test
that fails when it moves past that test's bound (the test is named), or **measured only**. The headline
comparison of the presets under a load error is in the [README](../README.md#results).
"""


def render_page(data: dict[str, dict]) -> str:
    parts = [HEADER]
    for name, section in SECTIONS.items():
        if name in data:
            parts.append(f"## {section.title}\n\n{source(data[name])}\n\n{section.render(data[name]).strip()}\n")
        else:
            parts.append(f"## {section.title}\n\nNot measured yet: `cargo xtask report {name}`.\n")
    return "\n".join(parts)

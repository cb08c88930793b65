"""docs/results.md from the runs that measure it: `cargo xtask report [SECTION ...]`.

Each section of the page names the commands that measure it (`SECTIONS` in `sections.py`). The report
runs them with `CLUTCH_FIGURES` set (`clutchsim.figures`), keeps what they recorded, and for the Rust
programs that print a table, what they printed, in docs/results/<section>.json with the commit and
date of the run, and renders the page from those files. So every figure on the page comes from the
run that wrote it, and the page shows that run's command.

- `python -m clutchsim.report SECTION ...`: measure these sections again (all without a name), then
  render;
- `python -m clutchsim.report --render`: render from the data as it is;
- `python -m clutchsim.report --check`: fail if docs/results.md or the README's results table is not what
  the data renders to (tests/python/test_docs.py checks the same: neither can be edited by hand).
"""

from __future__ import annotations

import datetime
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

from .. import figures
from ..scenarios import ROOT
from .sections import SECTIONS, readme_table, render_page

DATA_DIR = ROOT / "docs" / "results"
PAGE = ROOT / "docs" / "results.md"
README = ROOT / "README.md"
# The README's results table sits between these lines.
TABLE_START = "<!-- results table: written by `cargo xtask report` from docs/results/fmpy.json -->"
TABLE_END = "<!-- end of the results table -->"


def _git(*args) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def _command_argv(run) -> list[str]:
    """The run's command as shown on the page, made runnable: `.venv/bin/python` is this interpreter."""
    argv = shlex.split(run.command)
    return [sys.executable if a == ".venv/bin/python" else a for a in argv]


def measure(name: str) -> dict:
    """Run the section's commands; their records (and printed tables) with the commit they ran on."""
    section = SECTIONS[name]
    runs = []
    for run in section.runs:
        print(f"== report {name}: {run.env_prefix()}{run.command}", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "figures.jsonl")
            env = {**os.environ, **run.env, figures.ENV: path}
            t0 = time.monotonic()
            proc = subprocess.Popen(_command_argv(run), cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
            out = []
            for line in proc.stdout:  # shown as it comes: long runs say what they do
                print("  | " + line, end="", flush=True)
                out.append(line)
            if proc.wait() != 0:
                raise SystemExit(f"report {name}: `{run.env_prefix()}{run.command}` failed with {proc.returncode}")
            seconds = time.monotonic() - t0
            for written, kept in run.keep.items():
                shutil.copyfile(ROOT / written, ROOT / kept)
            records = figures.read(path) if os.path.exists(path) else []
        if not records and not run.printed:
            raise SystemExit(f"report {name}: `{run.command}` recorded no figure")
        runs.append({"command": run.env_prefix() + run.command, "seconds": round(seconds, 1), "records": records,
                     **({"printed": run.printed("".join(out))} if run.printed else {})})
    return {"section": name, "commit": _git("rev-parse", "--short=10", "HEAD"),
            # in what the run measures: the docs (this page, its data, the README) do not count
            "uncommitted_changes": bool(_git("status", "--porcelain", "--untracked-files=no", "--", ".",
                                             ":!docs", ":!*.md")),
            "date": datetime.date.today().isoformat(), "cores": os.cpu_count(), "runs": runs}


def load() -> dict[str, dict]:
    """The data of every section measured so far (the page says which are not)."""
    return {n: json.loads((DATA_DIR / f"{n}.json").read_text()) for n in SECTIONS if (DATA_DIR / f"{n}.json").exists()}


def with_readme_table(readme: str, data: dict[str, dict]) -> str:
    head, rest = readme.split(TABLE_START + "\n", 1)
    _, tail = rest.split(TABLE_END, 1)
    return f"{head}{TABLE_START}\n{readme_table(data)}\n{TABLE_END}{tail}"


def stale(data: dict[str, dict]) -> list[str]:
    """The generated texts that are not what the data renders to."""
    out = []
    if PAGE.read_text() != render_page(data):
        out.append(str(PAGE.relative_to(ROOT)))
    if README.read_text() != with_readme_table(README.read_text(), data):
        out.append("the results table in README.md")
    return out


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if "--check" in args:
        bad = stale(load())
        if bad:
            print(f"{' and '.join(bad)}: not what docs/results/*.json render to: run `cargo xtask report --render` "
                  "(or measure again), never edit by hand", file=sys.stderr)
            return 1
        return 0
    if "--render" not in args:
        unknown = [a for a in args if a not in SECTIONS]
        if unknown:
            raise SystemExit(f"unknown section {unknown}; the sections: {', '.join(SECTIONS)}")
        DATA_DIR.mkdir(parents=True, exist_ok=True)
        for name in args or list(SECTIONS):
            data = measure(name)
            (DATA_DIR / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")
    data = load()
    PAGE.write_text(render_page(data))
    README.write_text(with_readme_table(README.read_text(), data))
    print(f"wrote {PAGE} and the results table in {README}")
    return 0

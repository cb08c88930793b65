"""The documentation tells the truth about the FMUs' interfaces.

- docs/interfaces.md is what scripts/interface-tables.py writes from modelDescription/*.xml now;
- docs/results.md and the README's results table are what `cargo xtask report` renders from the recorded
  runs in docs/results/;
- every variable or parameter name quoted in README.md, docs/**/*.md and the XML descriptions exists: as a
  variable of one of the two FMUs, or (in the Markdown only) as a function, test or keyword argument of the
  code, or it is one of the few known non-variables below.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("interface_tables", ROOT / "scripts" / "interface-tables.py")
interface_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(interface_tables)

# Quoted, look like variable names, and are none: each with the reason.
KNOWN = {
    "no_std": "the Rust attribute of the control crate",
    "landing_pulse": "a mechanism removed from the adaptive controller, named in its experiment log",
    "reverse_via_closed": "a mechanism removed from the adaptive controller, named in its experiment log",
}
# fmpy's functions the docs name: checked to exist in fmpy itself.
FMPY = {"simulate_ssp": "fmpy.ssp.simulation", "validate_fmu": "fmpy.validation", "simulate_fmu": "fmpy"}

SNAKE = re.compile(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)+")
ASSIGNMENT = re.compile(r"([A-Za-z_]\w*) = [^=]+")
DOTTED = re.compile(r"\b(ClutchController|ClutchActuator)\.([A-Za-z_]\w*)")
NOT_VARIABLES_AFTER_A_DOT = {"fmu", "xml", "so", "dll", "ssp"}
SOURCE_DIRS_SKIPPED = {"target", ".venv", ".git", "results", "node_modules", "__pycache__"}


def fmu_variables() -> dict[str, set[str]]:
    return {fmu: {v[0] for v in interface_tables.variables(fmu)} for fmu in interface_tables.FMUS}


def code_names() -> set[str]:
    """Functions and tests (Rust and Python) and Python parameters defined in the repository's code."""
    names: set[str] = set()
    for top, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SOURCE_DIRS_SKIPPED and not d.startswith(".")]
        for f in files:
            path = Path(top) / f
            if f.endswith(".rs"):
                names.update(re.findall(r"\bfn\s+([A-Za-z_]\w*)", path.read_text(errors="replace")))
            elif f.endswith(".py"):
                for node in ast.walk(ast.parse(path.read_text())):
                    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        names.add(node.name)
                        a = node.args
                        names.update(x.arg for x in a.posonlyargs + a.args + a.kwonlyargs)
    return names


def markdown_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def inline_code(text: str) -> list[str]:
    """The `inline code` spans of a Markdown text, fenced blocks left out."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.findall(r"`([^`\n]+)`", text)


def test_interfaces_md_is_current():
    out = interface_tables.OUT
    assert out.exists() and out.read_text() == interface_tables.render(), (
        f"{out.relative_to(ROOT)} is stale: run python3 scripts/interface-tables.py")


def test_results_md_is_what_its_data_renders_to():
    """docs/results.md and the README's results table are written by `cargo xtask report` from
    docs/results/*.json, never by hand."""
    from clutchsim import report

    assert not report.stale(report.load()), (
        "not what docs/results/*.json render to: `cargo xtask report --render` (or measure again)")


def test_known_non_variables_are_not_variables_and_fmpy_names_exist():
    variables = set().union(*fmu_variables().values())
    assert not (set(KNOWN) | set(FMPY)) & variables
    for name, module in FMPY.items():
        assert hasattr(importlib.import_module(module), name), f"{module}.{name}"


def test_names_quoted_in_the_markdown_exist():
    per_fmu = fmu_variables()
    variables = set().union(*per_fmu.values())
    accepted = variables | code_names() | set(KNOWN) | set(FMPY)
    unknown = []
    for path in markdown_files():
        where = path.relative_to(ROOT)
        text = path.read_text()
        for span in inline_code(text):
            if SNAKE.fullmatch(span) and span not in accepted:
                unknown.append(f"{where}: `{span}`")
            elif (m := ASSIGNMENT.fullmatch(span)) and m.group(1) not in variables:
                unknown.append(f"{where}: `{span}` sets no variable")
        for fmu, name in DOTTED.findall(text):
            if name not in NOT_VARIABLES_AFTER_A_DOT and name not in per_fmu[fmu]:
                unknown.append(f"{where}: {fmu}.{name}")
    assert not unknown, "quoted names that exist nowhere:\n" + "\n".join(sorted(set(unknown)))


@pytest.mark.parametrize("fmu", interface_tables.FMUS)
def test_names_in_the_descriptions_exist(fmu):
    variables = set().union(*fmu_variables().values())
    root = ET.parse(ROOT / "modelDescription" / f"{fmu}.xml").getroot()
    texts = [(v.get("name"), v.get("description", "")) for v in root.find("ModelVariables")]
    texts.append(("(model)", root.get("description", "")))
    unknown = [f"{owner}: {word}" for owner, text in texts for word in SNAKE.findall(text)
               if word not in variables and word not in KNOWN]
    assert not unknown, f"{fmu}.xml descriptions name what is no variable:\n" + "\n".join(unknown)


def _anchors(md: Path) -> set[str]:
    """GitHub's heading anchors of a Markdown file."""
    text = re.sub(r"^```.*?^```", "", md.read_text(), flags=re.S | re.M)
    heads = re.findall(r"^#+\s+(.*?)\s*$", text, flags=re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in heads}


def test_relative_links_resolve():
    broken = []
    for path in markdown_files() + [ROOT / "ecu" / "README.md"]:
        for target in re.findall(r"\]\(([^)\s]+)\)", path.read_text()):
            if re.match(r"[a-z]+:", target):
                continue
            file, _, anchor = target.partition("#")
            dest = (path.parent / file).resolve() if file else path
            if not dest.exists():
                broken.append(f"{path.relative_to(ROOT)}: {target}")
            elif anchor and (dest.suffix != ".md" or anchor not in _anchors(dest)):
                broken.append(f"{path.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, "broken links:\n" + "\n".join(broken)

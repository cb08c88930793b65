#!/usr/bin/env python3
"""Rewrites the README's interface tables from modelDescription/*.xml (the source of truth).

Run after changing an XML; `cargo test -p xtask` fails while the README misses a variable.
"""
import re
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def table(identifier):
    root = ET.parse(ROOT / "modelDescription" / f"{identifier}.xml").getroot()
    lines = [f"#### {identifier}", "", "| name | causality | type | unit | start | meaning |", "|---|---|---|---|---|---|"]
    for v in root.find("ModelVariables"):
        t = list(v)[0]
        d = v.get("description").replace("|", "\\|")
        lines.append(f"| `{v.get('name')}` | {v.get('causality')} | {t.tag} | {t.get('unit', '')} | {t.get('start', '')} | {d} |")
    return "\n".join(lines)


readme = (ROOT / "README.md").read_text()
tables = table("ClutchController") + "\n\n" + table("ClutchActuator")
start, end = "<!-- interface tables: scripts/interface-tables.py -->", "<!-- end of interface tables -->"
if start not in readme:
    readme = re.sub(r"#### ClutchController.*?(?=\n### Using them)", start + "\n" + end + "\n", readme, flags=re.S)
pattern = re.escape(start) + ".*?" + re.escape(end)
readme = re.sub(pattern, lambda _: f"{start}\n{tables}\n{end}", readme, flags=re.S)
(ROOT / "README.md").write_text(readme)

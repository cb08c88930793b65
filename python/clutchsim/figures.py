"""Measured figures as data, for docs/results.md (`cargo xtask report`).

A tool that measures something calls `record(name, **values)`. When the environment names a file in
`CLUTCH_FIGURES`, the record is appended to it as one JSON line; otherwise nothing happens. The report
(`clutchsim.report`) runs each measuring command with that variable set and renders the page from
the records, so each figure on the page is the one the run produced. The Rust side (xtask) writes
the same line format.
"""

from __future__ import annotations

import json
import math
import os

ENV = "CLUTCH_FIGURES"


def _plain(v):
    """numpy scalars and arrays, tuples and non-finite floats as JSON values."""
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def record(name: str, **values) -> None:
    path = os.environ.get(ENV)
    if not path:
        return
    line = json.dumps({"name": name, **_plain(values)})
    with open(path, "a", encoding="utf-8") as f:  # one write per line: safe for parallel writers
        f.write(line + "\n")


def read(path) -> list[dict]:
    with open(path, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]

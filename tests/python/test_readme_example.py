"""The README's fmpy example runs as printed: the code block after `<!-- readme-example -->` is executed from
the repository root, and what it prints must be the text block that follows it."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def readme_example() -> tuple[str, str]:
    readme = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- readme-example -->\n```python\n(.*?)```\n\n```text\n(.*?)```", readme, flags=re.S)
    assert m, "README.md: no python block followed by its output after <!-- readme-example -->"
    return m.group(1), m.group(2)


def test_readme_example_prints_what_the_readme_shows(monkeypatch):
    code, shown = readme_example()
    monkeypatch.chdir(ROOT)
    out, scope = io.StringIO(), {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md (readme-example)", "exec"), scope)
    assert out.getvalue() == shown
    # What the example is meant to show: the supply valve fills and the piston extends, the exhaust
    # vents and it retracts; with both shut it comes to rest within a millimetre.
    r = scope["result"]
    x = lambda t: r["position"][np.searchsorted(r["time"], t - 1e-9)]
    assert x(0.3) > x(0.1) + 5e-3 and x(0.9) < x(0.6) - 5e-3
    assert abs(x(0.6) - x(0.3)) < 1e-3

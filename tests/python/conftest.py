"""Shared fixtures: the packaged FMUs must exist, and measured figures are collected per test and
printed at the end of the session (so they show in `pytest -q` output without -s)."""

from __future__ import annotations

import pytest

import cosim

_FIGURES: list[tuple[str, str]] = []


def pytest_sessionstart(session):
    missing = [p for p in (cosim.CONTROLLER_FMU, cosim.ACTUATOR_FMU, *cosim.FMI3_PAIR) if not p.exists()]
    if missing:
        raise pytest.UsageError(f"missing {', '.join(map(str, missing))}: run `cargo xtask package` first")


@pytest.fixture
def figures(request):
    """figures(text): record a measured figure under the current test's name."""

    def add(text: str):
        _FIGURES.append((request.node.name, text))

    return add


def pytest_terminal_summary(terminalreporter):
    if not _FIGURES:
        return
    terminalreporter.section("measured figures")
    last = None
    for name, text in _FIGURES:
        if name != last:
            terminalreporter.write_line(name)
            last = name
        for line in text.splitlines():
            terminalreporter.write_line("    " + line)

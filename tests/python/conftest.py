"""Shared fixtures: the packaged FMUs must exist, and measured figures are collected per test and
printed at the end of the session (so they show in `pytest -q` output without -s)."""

from __future__ import annotations

import numpy as np
import pytest

from clutchsim import figures as figure_records
from clutchsim import master

_FIGURES: list[tuple[str, str]] = []


def pytest_sessionstart(session):
    exports = [master.FMU_DIR / n for n in ("presets.json", "scenarios.json")]
    missing = [p for p in (master.CONTROLLER_FMU, master.ACTUATOR_FMU, *master.FMI3_PAIR, *exports) if not p.exists()]
    if missing:
        raise pytest.UsageError(f"missing {', '.join(map(str, missing))}: run `cargo xtask package` first")


@pytest.fixture
def figures(request):
    """figures(text, **values): a measured figure under the current test's name, printed at the end;
    the values (and the text) also go to the report's records (clutchsim.figures)."""

    def add(text: str, **values):
        # Carried by the test's report, so the figures of tests run in pytest-xdist's worker
        # processes reach the process that prints the summary; each worker appends its own records.
        request.node.user_properties.append(("figure", text))
        figure_records.record("pytest", test=request.node.name, text=text, **values)

    return add


def pytest_runtest_logreport(report):
    if report.when == "teardown":
        name = report.nodeid.rsplit("::", 1)[-1]
        _FIGURES.extend((name, text) for key, text in report.user_properties if key == "figure")


def pytest_terminal_summary(terminalreporter, config):
    if config.getoption("--half-step-check", default=False):
        terminalreporter.write_line(f"half-step check: {len(_HALF_STEP_RUNS)} co-simulations bit-identical at 0.5 ms and 1 ms")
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


def pytest_addoption(parser):
    parser.addoption(
        "--half-step-check", action="store_true",
        help="run every completed 1 ms Gauss-Seidel co-simulation of the suite again with 0.5 ms steps and "
             "require the same valve commands and plant outputs in every 1 ms sample, to the bit (about "
             "doubles the suite's time; runs without sensor injection or state save/restore only)")


def pytest_configure(config):
    if config.getoption("--half-step-check", default=False):
        _check_half_steps()


HALF_STEP_COMPARED = ["valve_supply", "valve_exhaust", "position", "pressure", "position_true", "x3"]


def _check_half_steps():
    """Wraps CoSimulation so that result() of a plain 1 ms run compares it with a 0.5 ms run."""
    cls = master.CoSimulation
    init, result = cls.__init__, cls.result

    def wrapped_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self._half_step_args = (args, kwargs)
        self._half_step_touched = False

    def touched(method):
        def wrapper(self, *args, **kwargs):
            self._half_step_touched = True
            return method(self, *args, **kwargs)
        return wrapper

    def wrapped_result(self):
        res = result(self)
        if type(self) is cls and self.h == 1e-3 and self.sensor is None and not self._half_step_touched:
            args, kwargs = self._half_step_args
            names = ["reference", "t_end", "h", "controller", "plant", "start_position", "sensor"]
            given = {**dict(zip(names, args)), **kwargs, "h": 0.5e-3}
            with cls(**given) as half:
                half._half_step_touched = True  # no recursion
                half.initialize()
                half.run()
                other = result(half)
            # Every 1 ms row both runs have, but the last of each (its command repeats the one
            # before): a t_end off the 1 ms grid ends the two runs at different rows.
            m = min(len(other.t[::2]), len(res.t)) - 1
            for k in HALF_STEP_COMPARED:
                assert np.array_equal(other[k][::2][:m], res[k][:m]), f"0.5 ms and 1 ms differ in {k}"
            _HALF_STEP_RUNS.append(1)
        return res

    cls.__init__ = wrapped_init
    cls.result = wrapped_result
    for name in ("save", "restore", "serialize", "deserialize", "reset"):
        setattr(cls, name, touched(getattr(cls, name)))


_HALF_STEP_RUNS: list[int] = []

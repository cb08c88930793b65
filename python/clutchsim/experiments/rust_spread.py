"""The Rust spread: control/examples/adaptive_cases (the closed loop of the control crate with the
clutch-plant crate, no FMU) for one plant seed, parsed from the JSON it prints."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from ..scenarios import ROOT

TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
EXAMPLE = TARGET / "release" / "examples" / "adaptive_cases"


def build() -> None:
    """cargo build of the example (release), so a tool never runs a stale binary."""
    print("building control/examples/adaptive_cases (release) ...", file=sys.stderr, flush=True)
    subprocess.run(["cargo", "build", "--quiet", "-p", "clutch-control", "--release", "--example", "adaptive_cases"],
                   cwd=ROOT, check=True)


def run(seed: int, settings: str = "") -> dict:
    """The example's JSON for plant seed `seed`; `settings` ("name=value,...") are flat parameters
    set on top of Config::adaptive(), after any SET of the caller's environment."""
    base = os.environ.get("SET", "")
    env = dict(os.environ, SET=",".join(x for x in (base, settings) if x))
    out = subprocess.run([str(EXAMPLE), str(seed)], capture_output=True, text=True, env=env, check=True).stdout
    return json.loads(out)


def holds(result: dict) -> list[dict]:
    """Every hold of every case, each with its case's scale."""
    return [{**h, "scale": c["scale"]} for c in result["cases"] for h in c["holds"]]

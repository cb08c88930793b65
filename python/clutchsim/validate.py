"""`python -m clutchsim.validate FMU...`: fmpy's validate_fmu on each archive (cargo xtask package runs
it); prints every problem and exits non-zero if there is one."""

from __future__ import annotations

import sys

from fmpy.validation import validate_fmu


def main(argv=None) -> int:
    bad = 0
    for path in argv if argv is not None else sys.argv[1:]:
        problems = validate_fmu(path)
        for p in problems:
            print(f"  problem in {path}: {p}")
        bad += bool(problems)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

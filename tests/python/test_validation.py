"""fmpy's validator finds no problem in either packaged FMU."""

import pytest
from fmpy.validation import validate_fmu

import cosim


@pytest.mark.parametrize("fmu", [cosim.CONTROLLER_FMU, cosim.ACTUATOR_FMU], ids=lambda p: p.stem)
def test_validate_fmu(fmu):
    assert validate_fmu(str(fmu)) == []

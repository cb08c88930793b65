"""fmpy's validator finds no problem in any packaged archive (FMI 2.0 and FMI 3.0)."""

import pytest
from fmpy.validation import validate_fmu

from clutchsim import master


@pytest.mark.parametrize("fmu", [master.CONTROLLER_FMU, master.ACTUATOR_FMU, *master.FMI3_PAIR],
                         ids=lambda p: f"{p.parent.name}-{p.stem}")
def test_validate_fmu(fmu):
    assert validate_fmu(str(fmu)) == []

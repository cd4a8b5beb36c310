"""Every law completes the 4-corner test on the nominal plant (whole runs of the twin)."""
import math

import pytest

from csad_bringup import twin
from csad_bringup.twin import LOG_COLUMNS

pytestmark = pytest.mark.system

LAWS = ["npnv", "nplv", "l1", "ii"]


@pytest.mark.parametrize("law", LAWS)
def test_every_law_completes_the_4corner_on_the_nominal_plant(law):
    """No noise, no uncertainty: each law drives the pose error to the 3 mm / 0.2 deg tolerance
    at every corner, so the whole test completes."""
    r = twin.run("nominal", law=law, handling="none", max_time_s=900)
    assert r.completed
    assert len(r.leg_switch_steps) == 4
    # the final pose is at the start corner, within the switching tolerance
    final = dict(zip(LOG_COLUMNS, r.log[-1]))
    assert abs(final["x"]) < 0.003 and abs(final["y"]) < 0.003
    assert abs(final["psi"]) < math.radians(0.2)

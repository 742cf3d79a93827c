"""The checks of ``test_cueing_nmpc_lap.py`` on the full lap with the thesis' Table 2 weights
(``weights="table2"``), in a file of its own so that the two laps (about 3 minutes each) run on
two test workers. The test functions are the other file's, run here with this file's ``lap``."""

import pytest

from nmpc_helpers import lap_run
from test_cueing_nmpc_lap import (  # noqa: F401  (collected here, with the fixture below)
    test_constraints_hold_on_the_lap, test_measured_attitude_rate_on_the_lap_stays_within_table_1)

pytestmark = [pytest.mark.acados, pytest.mark.slow]


@pytest.fixture(scope="module")
def lap():
    return lap_run("table2")

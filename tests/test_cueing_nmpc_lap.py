"""The NMPC on the full circuit lap as a user gets it (``make("nmpc")``). One closed loop
serves every check on it (the lap is the longest drive of the suite): Table 1's limit on the
measured roll and pitch motion beyond the vehicle's own rotation, the legs' range, no
emulator limit event, the hard tilt-rate bound, no solver failure. The same test functions
run with the thesis' Table 2 weights in ``test_cueing_nmpc_lap_table2.py`` (a file of its
own, so that the two laps run on two test workers)."""

import pytest

from nmpc_helpers import SERVO_OVERSHOOT, check_constraints, excess_ratio, lap_run as run

pytestmark = [pytest.mark.acados, pytest.mark.slow]


@pytest.fixture(scope="module")
def lap():
    return run("default")


def test_measured_attitude_rate_on_the_lap_stays_within_table_1(lap):
    assert excess_ratio(lap) <= 1.0 + SERVO_OVERSHOOT, excess_ratio(lap)
    assert not lap.event_counts()


def test_constraints_hold_on_the_lap(lap):
    check_constraints(lap)

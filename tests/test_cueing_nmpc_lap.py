"""The NMPC on the full circuit lap: the default a user gets (``make("nmpc")``) and the
thesis' Table 2 weights. One closed loop per weight set serves every check on it (the lap is
the longest drive of the suite): Table 1's limit on the measured roll and pitch motion beyond
the vehicle's own rotation, the legs' range, no emulator limit event, the hard tilt-rate bound,
no solver failure."""

import pytest

from motioncue import scenarios, simulate
from motioncue.platform import StewartPlatform

from nmpc_helpers import SERVO_OVERSHOOT, check_constraints, excess_ratio, nmpc_for

pytestmark = [pytest.mark.acados, pytest.mark.slow]


@pytest.fixture(scope="module", params=["default", "table2"])
def lap_run(request):
    platform = StewartPlatform.preset("davsi")
    return request.param, simulate(scenarios.get("lap"), nmpc_for(platform, request.param), platform)


def test_measured_attitude_rate_on_the_lap_stays_within_table_1(lap_run):
    _, res = lap_run
    assert excess_ratio(res) <= 1.0 + SERVO_OVERSHOOT, excess_ratio(res)
    assert not res.event_counts()


def test_constraints_hold_on_the_lap(lap_run):
    check_constraints(lap_run[1])

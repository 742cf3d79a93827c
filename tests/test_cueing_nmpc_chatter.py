"""The advanced step's feedback on a drive where it used to chatter (``make("nmpc")`` as a
user gets it): a random drive of the generator (seed 94) on which carrying the last
measured-minus-predicted state in full held a limit cycle at half the sample rate through the
servo, a 50 Hz zig-zag of the commanded leg acceleration up to 9.7 m/s^2 and two
acceleration-limit events of the emulator at 26.6 s and 27.9 s."""

import numpy as np
import pytest

from motioncue import metrics, scenarios, simulate
from motioncue.cueing import make
from motioncue.platform import StewartPlatform

pytestmark = [pytest.mark.acados, pytest.mark.slow]


@pytest.fixture(scope="module")
def run():
    platform = StewartPlatform.preset("davsi")
    drive = scenarios.get("random", seed=94, duration=60)
    return simulate(drive, make("nmpc", platform=platform, dt=0.01), platform, duration=29.0)


def test_no_emulator_limit_event_where_the_advanced_step_chattered(run):
    assert not run.event_counts(), run.events


def test_the_commanded_leg_acceleration_does_not_zig_zag(run):
    platform = StewartPlatform.preset("davsi")
    _, _, cmd = platform.leg_motion(run.cmd_pose, run.cmd_rate, run.cmd_accel)
    # the commands' own alternation and the legs' measured one (the servo follows it)
    assert float(np.max(metrics.nyquist_amplitude(cmd))) < 1.0
    assert run.indicators()["workspace"]["leg_chatter"] < 1.0
    # the servo's limit, with room: the plan keeps every leg far from it here
    assert np.abs(cmd).max() < 0.5 * platform.limits.leg_acceleration_max

"""The NMPC's optional bound on the total roll and pitch (``Constraints.attitude_limit``, off by
default, measured best at 10 deg of roll and 6 deg of pitch): its rows in the model, its checks,
the converged optimum (IPOPT) at the bound, and what it does for a driver on the built-in braking
drive.

With the constant prediction the plan believes that today's force lasts. On the braking (a
-5.7 m/s^2 stop, -2.9 m/s^2 after the scaling) the default, which has no bound, pitches 10.7
deg nose down; when the stop ends, taking that back at Table 1's rate takes about 3.5 s, which
the driver feels as a deceleration the car no longer has.
"""

import math

import numpy as np
import pytest

from motioncue import scenarios, simulate
from motioncue.cueing import make
from motioncue.cueing.nmpc import Constraints, CostWeights, NMPCConfig
from motioncue.cueing.nmpc.model import NMPCModel
from motioncue.errors import ConfigError
from motioncue.platform import StewartPlatform

ROLL, PITCH = math.radians(10.0), math.radians(6.0)
BOUND = {"constraints.attitude_limit": (ROLL, PITCH)}


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


def test_the_bound_is_two_rows_on_the_total_roll_and_pitch(platform):
    """Two soft rows of ``h``, ``beta_rot + beta_tilt`` (roll, pitch) over the limits
    (10, 6) deg, within +-1 (scaled like the rate rows); None (the default) has none."""
    m = NMPCModel(NMPCConfig(constraints=Constraints(attitude_limit=(ROLL, PITCH))), platform)
    plain = NMPCModel(NMPCConfig(), platform)
    assert plain.config.constraints.attitude_limit is None
    assert m.nh == plain.nh + 2 and plain.attitude_rows.stop == plain.attitude_rows.start
    rows = np.arange(m.nh)[m.attitude_rows]
    np.testing.assert_array_equal(m.lh[rows], [-1.0, -1.0])
    np.testing.assert_array_equal(m.uh[rows], [1.0, 1.0])
    assert set(rows.tolist()) <= set(m.soft_h.tolist())
    # the rows are the total attitude, however it is split into tilt and rotation
    rng = np.random.default_rng(7)
    p = m.stage_weights()
    for _ in range(10):
        rot, tilt = rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.15, 0.15, 2)
        x = m.state_from_pose(np.r_[0.0, 0.0, 0.0, rot + np.r_[tilt, 0.0]], np.zeros(6),
                              tilt=tilt)
        h = np.asarray(m.f_h(x, p)).ravel()
        np.testing.assert_allclose(h[rows], (rot + np.r_[tilt, 0.0])[:2] / [ROLL, PITCH],
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("value", [0.0, -0.1, (0.1, 0.0), (0.1, 2.0), float("nan"), "x",
                                   (0.1, 0.1, 0.1)])
def test_a_bad_attitude_limit_names_the_field(value):
    with pytest.raises(ConfigError, match="constraints.attitude_limit: got") as err:
        Constraints(attitude_limit=value)
    assert err.value.field == "constraints.attitude_limit"


def test_one_number_bounds_both_axes():
    assert Constraints(attitude_limit=0.1).attitude_limit == (0.1, 0.1)


def test_the_converged_optimum_stops_at_the_pitch_bound(platform):
    """IPOPT on the same description: a sustained-tilt weight asks for asin(2 / g) = 11.8 deg
    of pitch (a 2 m/s^2 surge force held from the start, 8 s); the optimum stops at the 6 deg bound
    (an exact L1 penalty: the weight's pull at the bound is below the penalty), and without
    the bound it goes far beyond."""
    from motioncue.cueing.oracle import OracleConfig, solve_oracle

    dt, n = 0.01, 801
    f = np.tile([2.0, 0.0, -9.81], (n, 1))
    late = {}
    for limit in (PITCH, None):
        cons = Constraints(attitude_limit=None if limit is None else (ROLL, limit))
        model = NMPCModel(NMPCConfig(weights=CostWeights(sustained_tilt=(0.0, 10.0)),
                                     constraints=cons), platform)
        sol = solve_oracle(np.zeros((n, 6)), dt, model, OracleConfig(grid_step=0.05), f=f)
        assert sol.success, sol.status
        # from when the rate limit has got there to before the horizon's end
        late[limit] = model.pose_of(sol.X)[0][(sol.t >= 5.0) & (sol.t <= 7.5), 4]
    np.testing.assert_allclose(late[PITCH], PITCH, rtol=0, atol=math.radians(0.02))
    # without it the pitch goes most of the way (the Table 2 costs on the attitude and the
    # perceived force hold it a little short of 11.8 deg)
    assert late[None].min() > 1.5 * PITCH, np.rad2deg(late[None].min())


@pytest.fixture(scope="module")
def braking(platform):
    sc = scenarios.get("braking")
    variants = (("bounded", BOUND), ("default", {}))
    return {name: simulate(sc, make("nmpc", platform=platform, dt=0.01, **opts), platform)
            for name, opts in variants}


def _rmse(res, channel):
    e = res.perceived[:, channel] - res.series["ref_perceived_scaled"][:, channel]
    return float(np.sqrt(np.mean(e * e)))


@pytest.mark.acados
def test_braking_pitches_no_further_than_can_be_taken_back(braking):
    """The emulator-measured pitch stays within the bound (the servo's lag adds 2 %), the
    default's plan goes past it, and the bound buys a better surge cue and less wrong pitch:
    measured 1.389 / 0.67 against 1.424 / 0.36 (surge RMSE / CC)."""
    from motioncue.tune.objective import wrong_cue_seconds
    from motioncue.vestibular import THRESHOLDS

    bounded, unbounded = braking["bounded"], braking["default"]
    assert np.abs(bounded.pose[:, 4]).max() <= 1.02 * PITCH, np.rad2deg(bounded.pose[:, 4])
    assert np.abs(unbounded.pose[:, 4]).max() > 1.5 * PITCH
    assert _rmse(bounded, 0) < _rmse(unbounded, 0), (_rmse(bounded, 0), _rmse(unbounded, 0))
    thr = THRESHOLDS.as_array()[3:5]

    def wrong(res):
        return float(wrong_cue_seconds(res.series["ref_perceived_scaled"][:, 3:5],
                                       res.perceived[:, 3:5], thr, res.dt).sum())

    assert wrong(bounded) < wrong(unbounded), (wrong(bounded), wrong(unbounded))
    assert not bounded.event_counts()

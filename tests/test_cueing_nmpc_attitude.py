"""The NMPC's bound on the total roll and pitch (``Constraints.attitude_limit``, default 10 deg of
roll and 6 deg of pitch), kept by braking the total rate in the rate rows: the band in the model,
the checks of the option, the converged optimum (IPOPT) at the bound, and what it does for a
driver on the built-in braking drive.

With the constant prediction the plan believes that today's force lasts. On the braking (a
-5.7 m/s^2 stop, -2.9 m/s^2 after the scaling) the NMPC without the bound pitched 10.7 deg nose
down; when the stop ended, taking that back at Table 1's rate took about 3.5 s, which the driver
felt as a deceleration the car no longer had.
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


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


def test_the_band_brakes_the_rate_towards_the_limit(platform):
    """At rest at 0 the band is the rate band (+-0.85 x Table 1); towards a limit the rate is
    at most 2/s times the distance left; past a limit the attitude is taken back, at no more
    than the band's own rate. Hand-derived at the default limits (10, 6) deg, no vehicle
    rotation: ceiling 0.85 x (3.0, 3.6) = (2.55, 3.06) deg/s, floor half of it."""
    from motioncue.cueing.nmpc.model import ATTITUDE_BRAKE

    m = NMPCModel(NMPCConfig(), platform)
    assert m.config.constraints.attitude_limit == pytest.approx((ROLL, PITCH), rel=1e-12)
    assert ATTITUDE_BRAKE == 2.0
    lo, hi = m.rate_bounds(np.zeros(3))
    ceil = np.deg2rad([2.55, 3.06])
    np.testing.assert_allclose(hi[:2], ceil, rtol=1e-12)

    def band(roll, pitch):
        a, b = m.attitude_brake(lo, hi, np.deg2rad([roll, pitch]))
        np.testing.assert_array_equal([a[2], b[2]], [lo[2], hi[2]])    # yaw untouched
        return np.rad2deg(a[:2]), np.rad2deg(b[:2])

    a, b = band(0.0, 0.0)
    np.testing.assert_allclose(a, -np.rad2deg(ceil), rtol=1e-12)
    np.testing.assert_allclose(b, np.rad2deg(ceil), rtol=1e-12)
    # 1 deg before the pitch limit: at most 2/s x 1 deg = 2 deg/s towards it, all of it back
    a, b = band(0.0, 5.0)
    np.testing.assert_allclose([a[1], b[1]], [-3.06, 2.0], rtol=1e-12)
    a, b = band(-9.5, 0.0)
    np.testing.assert_allclose([a[0], b[0]], [-1.0, 2.55], rtol=1e-12)
    # past the limit by 0.5 deg: back at 1 deg/s at least; by 3 deg: back within the floor
    a, b = band(0.0, 6.5)
    np.testing.assert_allclose([a[1], b[1]], [-3.06, -1.0], rtol=1e-12)
    a, b = band(0.0, 9.0)
    np.testing.assert_allclose([a[1], b[1]], [-3.06, -1.53], rtol=1e-12)
    # the CasADi rows are the same band: (2 rate - (hi + lo)) / (hi - lo)
    rng = np.random.default_rng(7)
    p = m.stage_weights()
    rows = np.arange(m.nh)[m.rotation_rows][:2]
    for _ in range(10):
        tilt, rot = rng.uniform(-0.15, 0.15, 2), rng.uniform(-0.1, 0.1, 3)
        rate = rng.uniform(-0.06, 0.06, 3)
        beta = rot + np.r_[tilt, 0.0]
        x = m.state_from_pose(np.r_[0.0, 0.0, 0.0, beta], np.r_[0.0, 0.0, 0.0, rate], tilt=tilt)
        a, b = m.attitude_brake(lo, hi, beta[:2])
        total = m.pose_of(x)[1][3:5]
        h = np.asarray(m.f_h(x, p)).ravel()
        np.testing.assert_allclose(h[rows], (2 * total - (b[:2] + a[:2])) / (b[:2] - a[:2]),
                                   rtol=1e-9, atol=1e-9)
    plain = NMPCModel(NMPCConfig(constraints=Constraints(attitude_limit=None)), platform)
    assert plain.nh == m.nh                                  # no rows of its own


@pytest.mark.parametrize("value", [0.0, -0.1, (0.1, 0.0), (0.1, 2.0), float("nan"), "x",
                                   (0.1, 0.1, 0.1)])
def test_a_bad_attitude_limit_names_the_field(value):
    with pytest.raises(ConfigError, match="constraints.attitude_limit: got") as err:
        Constraints(attitude_limit=value)
    assert err.value.field == "constraints.attitude_limit"


def test_the_bound_needs_the_rate_rows_it_brakes():
    with pytest.raises(ConfigError, match="constraints.attitude_limit: got"):
        Constraints(rotation_excess=False, rotation_ceiling=None)
    Constraints(rotation_excess=False, rotation_ceiling=None, attitude_limit=None)


def test_one_number_bounds_both_axes():
    assert Constraints(attitude_limit=0.1).attitude_limit == (0.1, 0.1)


def test_the_converged_optimum_stops_at_the_pitch_bound(platform):
    """IPOPT on the same description: a sustained-tilt weight asks for asin(2 / g) = 11.8 deg
    of pitch (a 2 m/s^2 surge force held from the start, 8 s); the optimum stops at the 6 deg bound
    (the oracle keeps it as linear rows, NMPCModel.attitude), and without the bound it goes
    far beyond."""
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
    variants = (("bounded", {}), ("unbounded", {"constraints.attitude_limit": None}))
    return {name: simulate(sc, make("nmpc", platform=platform, dt=0.01, **opts), platform)
            for name, opts in variants}


def _rmse(res, channel):
    e = res.perceived[:, channel] - res.series["ref_perceived_scaled"][:, channel]
    return float(np.sqrt(np.mean(e * e)))


@pytest.mark.acados
def test_braking_pitches_no_further_than_can_be_taken_back(braking):
    """The emulator-measured pitch stays within the bound (the servo's lag adds 2 %), the
    plan without it goes past it, and the bound buys a better surge cue and less wrong pitch:
    measured 1.389 / 0.67 against 1.424 / 0.36 (surge RMSE / CC)."""
    from motioncue.tune.objective import wrong_cue_seconds
    from motioncue.vestibular import THRESHOLDS

    bounded, unbounded = braking["bounded"], braking["unbounded"]
    assert np.abs(bounded.pose[:, 4]).max() <= 1.02 * PITCH, np.rad2deg(bounded.pose[:, 4])
    assert np.abs(unbounded.pose[:, 4]).max() > 1.5 * PITCH
    assert _rmse(bounded, 0) < _rmse(unbounded, 0), (_rmse(bounded, 0), _rmse(unbounded, 0))
    thr = THRESHOLDS.as_array()[3:5]

    def wrong(res):
        return float(wrong_cue_seconds(res.series["ref_perceived_scaled"][:, 3:5],
                                       res.perceived[:, 3:5], thr, res.dt).sum())

    assert wrong(bounded) < wrong(unbounded), (wrong(bounded), wrong(unbounded))
    assert not bounded.event_counts()


@pytest.mark.acados
@pytest.mark.parametrize("axis", [0, 1])
def test_the_advanced_steps_projection_brakes_towards_the_limit(platform, axis):
    """The tangential predictor's input is projected on the braked band too, not only the QP's
    rows: at rest 0.5 deg before the limit, a rotational acceleration pushed to its bound ends
    the first interval at 2/s x 0.5 deg = 1 deg/s towards the limit (the unbraked band would
    let it reach 0.85 x Table 1, 2.55 / 3.06 deg/s). Away from the limit it is not braked."""
    from motioncue.cueing.nmpc import NonlinearMPC
    from motioncue.cueing.nmpc.config import uniform_steps

    mca = NonlinearMPC(NMPCConfig(dt=0.02, time_steps=uniform_steps(25, 0.02)), platform)
    m, h = mca.model, mca.config.time_steps[0]
    limit = math.degrees((ROLL, PITCH)[axis])
    ceiling = (2.55, 3.06)[axis]

    def projected(attitude, push):
        pose = np.zeros(6)
        pose[3 + axis] = math.radians(attitude)
        x0 = m.state_from_pose(pose, np.zeros(6))
        u = np.zeros(m.nu)
        u[m.iu.rot.start + axis] = push * m.ubu[m.iu.rot.start + axis]
        v = mca._project(x0, u)
        return math.degrees(h * (v[m.iu.rot.start + axis] + v[m.iu.tilt.start + axis]))

    assert math.degrees(m.ubu[m.iu.rot.start + axis]) * h > ceiling   # the bound alone passes it
    np.testing.assert_allclose(projected(limit - 0.5, +1), 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(projected(0.5 - limit, -1), -1.0, rtol=0, atol=1e-9)
    # back from the limit, the band's own rate
    np.testing.assert_allclose(projected(limit - 0.5, -1), -ceiling, rtol=0, atol=1e-9)
    np.testing.assert_allclose(projected(0.0, +1), ceiling, rtol=0, atol=1e-9)


def _square_waves(duration=10.0, dt=0.01):
    """A broken telemetry source: +-8 m/s^2 square waves in surge (0.7 Hz) and sway (0.45 Hz),
    no rotation. The QP fails at some reversals (HPIPM status 3), and the fallback plan runs."""
    from motioncue.scenarios.scenario import Scenario

    t = np.arange(int(round(duration / dt)) + 1) * dt
    f = np.column_stack([8.0 * np.sign(np.sin(2 * np.pi * 0.7 * t)),
                         8.0 * np.sign(np.cos(2 * np.pi * 0.45 * t)), np.full_like(t, -9.81)])
    return Scenario("square_waves", t, f, np.zeros_like(f))


def test_the_fallback_plan_keeps_the_rate_band(platform):
    """When the solver fails, the shifted previous plan's input goes through the same
    projection as the advanced step's: bounds, Table 1's tilt rate and the braked rate band.
    Before, the plan was replayed as it was and the measured pitch rate reached 12.5 deg/s
    (3.5x Table 1) within four samples of a failure, with no vehicle rotation at all."""
    from nmpc_helpers import SERVO_OVERSHOOT, excess_ratio

    res = simulate(_square_waves(), make("nmpc", platform=platform, dt=0.01), platform)
    d = res.diagnostics
    ratio = excess_ratio(res)
    assert ratio <= 1.0 + SERVO_OVERSHOOT, (
        f"roll/pitch rate {ratio:.2f} x Table 1 (fallback steps {int(d['fallback'].sum())})")
    lo, hi = res.leg_range
    assert res.legs.min() >= lo and res.legs.max() <= hi

"""The offline optimum ("oracle"): constraints, exact replay, and the bar it sets for the NMPC."""

from __future__ import annotations

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.cueing import make
from motioncue.cueing.builders import nmpc_model
from motioncue.cueing.oracle import OracleConfig, build_oracle, solve_oracle
from motioncue.errors import ConfigError
from motioncue.platform import StewartPlatform
from motioncue.simulation import simulate

DT = 0.01


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def hard(platform):
    """The oracle on slalom2x (8 cones to keep the test short), where the platform reaches its
    limits (thesis E.1.4)."""
    scenario = scenarios.get("slalom2x", cones=8)
    mca = make("oracle", platform=platform, dt=DT, scenario=scenario)
    return scenario, mca, simulate(scenario, mca, platform)


def test_the_oracle_converges_and_respects_every_constraint(hard, platform):
    scenario, mca, result = hard
    sol, m = mca.solution, mca.model
    assert sol.success, sol.status
    # soft leg constraints: slack at IPOPT's tolerance, i.e. the constraints hold
    assert sol.max_slack < 1e-6
    # the planned motion at every controller sample (exact between nodes, see test below)
    t = np.arange(result.t.size) * DT
    plan = [mca.plan_at(tk) for tk in t]
    poses = np.array([p[0] for p in plan])
    rates = np.array([p[1] for p in plan])
    legs = platform.leg_lengths(poses)
    margin = m.config.constraints.leg_margin
    # at the nodes within the planned margin (1e-6 m: IPOPT's tolerance); between nodes the
    # legs are not constrained, so allow part of the margin
    nodes = platform.leg_lengths(m.pose_of(sol.X)[0])
    assert nodes.min() >= m.leg_min + margin - 1e-6 and nodes.max() <= m.leg_max - margin + 1e-6
    assert legs.min() >= m.leg_min + 0.5 * margin and legs.max() <= m.leg_max - 0.5 * margin
    leg_rates = np.array([platform.jacobian(q, wrt="pose") @ dq for q, dq in zip(poses[::5], rates[::5])])
    vmax = m.leg_velocity_max - m.config.constraints.leg_velocity_margin
    assert np.abs(leg_rates).max() <= vmax + 1e-6
    # tilt rates: hard bounds at the nodes; linear in between, so bounded everywhere
    tilt = sol.X[:, m.idx.beta_tilt_dot]
    assert np.all(np.abs(tilt) <= m.tilt_rate_limits + 1e-9)
    # inputs within their boxes and the total Euler acceleration within Table 3
    assert np.all(sol.U >= m.lbu - 1e-9) and np.all(sol.U <= m.ubu + 1e-9)
    total = sol.U @ m.D_g.T
    assert np.all(np.abs(total) <= m.ug + 1e-9)
    # replayed through the emulator: no limit reached, no command clamped
    assert result.events == []
    assert mca.diagnostics()["command_clamped"] == 0.0
    # the roll/pitch rate beyond the vehicle's stays within Table 1 at the nodes, and that bound
    # is what limits the plan here (active: the constraints shape the answer). The legs then
    # stay clear of their range (1.43-1.75 m measured), which bound the old formulation.
    from motioncue.reference import ReferenceConfig, build_reference

    ref = build_reference(scenario, ReferenceConfig(), dt=DT)
    idx = np.minimum(np.round(sol.t / DT).astype(int), ref.omega_scaled.shape[0] - 1)
    ratio = np.abs(m.rotation_excess(sol.X, ref.omega_scaled[idx])) / m.tilt_rate_limits[:2]
    assert ratio.max() <= 1.0 + 1e-6
    assert ratio.max() > 0.98


def test_the_replay_is_the_model_integrated_exactly(hard):
    """Between nodes the kinematic states are double integrators of the held input, so the
    pose the replay sends at the end of an interval equals the next node's pose."""
    _, mca, _ = hard
    sol, m = mca.solution, mca.model
    h = sol.t[1] - sol.t[0]
    pose, rate = m.pose_of(sol.X)
    accel = m.pose_accel_of(sol.U)
    predicted = pose[:-1] + rate[:-1] * h + 0.5 * accel * h * h
    np.testing.assert_allclose(predicted, pose[1:], atol=1e-9)
    np.testing.assert_allclose(rate[:-1] + accel * h, rate[1:], atol=1e-9)
    k = 7
    p, r, a = mca.plan_at(sol.t[k] + 0.02)
    np.testing.assert_allclose(p, pose[k] + rate[k] * 0.02 + 0.5 * accel[k] * 0.02**2, atol=1e-12)


def test_the_oracle_tracks_the_slalom_at_least_as_well_as_the_nmpc(platform):
    """Sanity: it is the optimum of the NMPC's own problem with the whole future known, so its
    perceived RMSE is no larger than the closed-loop NMPC's on the slalom (six cones, to keep
    the test short)."""
    scenario = scenarios.get("slalom", cones=6)
    oracle = simulate(scenario, make("oracle", platform=platform, dt=DT, scenario=scenario),
                      platform).indicators()["tracking"]
    nmpc = simulate(scenario, make("nmpc", platform=platform, dt=DT), platform).indicators()["tracking"]
    for channel in ("surge", "sway", "heave"):
        assert oracle[channel]["rmse"] <= nmpc[channel]["rmse"], channel
    # the channel that moves: strictly better by a clear margin
    assert oracle["sway"]["rmse"] < 0.8 * nmpc["sway"]["rmse"]


def test_the_oracle_solves_the_problem_make_nmpc_builds(platform):
    """nmpc_model() takes its description from the NMPC's builder: same weights, same bounds."""
    model = nmpc_model(platform, DT)
    mpc = make("nmpc", platform=platform, dt=DT, solver="ipopt", horizon=2)
    np.testing.assert_array_equal(model.W, mpc.model.W)
    np.testing.assert_array_equal(model.lbu, mpc.model.lbu)
    np.testing.assert_array_equal(model.tilt_rate_limits, mpc.model.tilt_rate_limits)
    table2 = nmpc_model(platform, DT, weights="table2")
    assert table2.W[3] == pytest.approx(0.1, rel=1e-12)     # Table 2's W_omega_hat


def test_at_rest_the_oracle_stays_neutral(platform):
    perceived = np.zeros((201, 6))
    model = nmpc_model(platform, DT)
    sol = solve_oracle(perceived, DT, model, OracleConfig(grid_step=0.05))
    assert sol.success
    assert sol.U.shape == (41, model.nu) and sol.t[-1] == pytest.approx(2.05, abs=1e-12)
    # zero is the optimum; the interior point leaves IPOPT's tolerance on it
    np.testing.assert_allclose(sol.X, 0.0, atol=1e-4)
    np.testing.assert_allclose(sol.U, 0.0, atol=1e-4)


def test_bad_oracle_settings_are_config_errors(platform):
    scenario = scenarios.get("lane_change")
    with pytest.raises(ConfigError, match="oracle.grid_step"):
        build_oracle(platform, DT, nmpc_model(platform, DT), scenario, grid_step=0.033)
    with pytest.raises(ConfigError, match="oracle.grid_step"):
        build_oracle(platform, DT, nmpc_model(platform, DT), scenario, grid_step=-1.0)
    with pytest.raises(ConfigError, match="scenario"):
        make("oracle", platform=platform, dt=DT)


def test_the_oracle_tilts_to_the_sustained_tilt_of_the_drive(platform):
    """With a dominant sustained-tilt weight on pitch and a surge force of 1 m/s^2 held from
    the start (its low-pass is the force itself), the optimum pitches to asin(1 / g) = 5.85
    deg at Table 1's rate and stays; without the weight it stays level (the perceived
    reference is zero and NMPCConfig() does not weigh the force itself)."""
    from motioncue.cueing.nmpc import CostWeights, NMPCConfig
    from motioncue.cueing.nmpc.model import NMPCModel

    n = 401
    perceived = np.zeros((n, 6))
    f = np.tile([1.0, 0.0, -9.81], (n, 1))
    pitch = {}
    for w in (0.0, 1e3):
        model = NMPCModel(NMPCConfig(weights=CostWeights(sustained_tilt=(0.0, w))), platform)
        sol = solve_oracle(perceived, DT, model, OracleConfig(grid_step=0.05), f=f)
        assert sol.success, sol.status
        pitch[w] = model.pose_of(sol.X)[0][:, 4]
        late = sol.t >= 3.0
        pitch[w] = pitch[w][late]
    np.testing.assert_allclose(pitch[1e3], np.arcsin(1.0 / 9.81), rtol=0.03)
    np.testing.assert_allclose(pitch[0.0], 0.0, atol=1e-3)


def test_the_oracle_converges_where_the_attitude_bound_binds(platform):
    """Constraints.attitude_limit is a bound on the total roll and pitch; the real-time NMPC
    keeps it by braking its rate rows (rows nonlinear in the attitude, on which the
    whole-drive Gauss-Newton IPOPT cycled: 3000 iterations on the braking, 14 without the
    bound). The oracle keeps the bound itself, as linear rows: it converges, and its pitch
    reaches the bound and stays within it."""
    scenario = scenarios.get("braking")
    mca = make("oracle", platform=platform, dt=DT, scenario=scenario, max_iter=200)
    assert mca.solution.success, (mca.solution.status, mca.solution.iterations)
    limit = mca.model.config.constraints.attitude_limit[1]
    pitch = np.abs(mca.model.pose_of(mca.solution.X)[0][:, 4])
    assert pitch.max() <= limit + 1e-6
    assert pitch.max() > 0.98 * limit


def test_dotted_nmpc_options_reach_the_oracles_problem(platform):
    """``make("oracle", **{"constraints.attitude_limit": None})`` (and ``--mca-opt`` with a
    dotted key) sets the field of the NMPC problem the oracle solves; it used to solve the
    default problem first and then fail ("preset mca: got 'oracle'")."""
    from motioncue.cueing.nmpc import Constraints

    scenario = scenarios.get("step").slice(0.0, 2.0)
    mca = make("oracle", platform=platform, dt=DT, scenario=scenario,
               **{"constraints.attitude_limit": None, "weights.tracking_decay": 0.7})
    assert mca.model.config.constraints.attitude_limit is None
    assert mca.model.config.weights.tracking_decay == 0.7
    assert mca.model.attitude.shape[0] == 0 and mca.solution.success
    plain = make("oracle", platform=platform, dt=DT, scenario=scenario,
                 constraints=Constraints(attitude_limit=None))
    assert mca.model.config.constraints == plain.model.config.constraints
    with pytest.raises(ConfigError, match="constraints.no_such_field"):
        make("oracle", platform=platform, dt=DT, scenario=scenario,
             **{"constraints.no_such_field": 1.0})

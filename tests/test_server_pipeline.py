"""The server pipeline without sockets: equality with simulate(), ramps, watchdog, e-stop.

Time is simulated (``now`` advances by dt per tick), so these tests are exact and fast; the
same pipeline is driven over real sockets in test_server_loop.py.
"""

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.platform import StewartPlatform
from motioncue.protocol import PlatformCommand
from motioncue.server.config import ServerConfig
from motioncue.server.packets import Control, Status, encode_native
from motioncue.server.pipeline import CueingPipeline, Phase
from motioncue.simulation import simulate

from server_helpers import Slice, server_config

DT = 0.01


def make_mca(name, platform, dt=DT):
    from motioncue import cueing

    return cueing.make(name, platform=platform, dt=dt)


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def slalom():
    return scenarios.get("slalom")




def config(**safety):
    # short ramps keep the file fast; the default fractions are tested in test_server_loop.py
    return server_config(mode="lockstep", safety={
        "washout_time": 1.0, "crossfade_time": 0.5, "watchdog_timeout": 0.05,
        "estop_park_velocity_fraction": 1.0, **safety})


class Driver:
    """Ticks a pipeline on simulated time; records every output."""

    def __init__(self, pipe):
        self.pipe, self.now, self.out, self.seq = pipe, 0.0, [], 0

    def tick(self, n=1, sample=None):
        for _ in range(n):
            if sample is not None:
                f, w = sample
                self.pipe.feed(encode_native(self.seq, self.now, f, w), self.now)
                self.seq += 1
            self.out.append(self.pipe.tick(self.now))
            self.now += DT

    def until(self, phase, limit=2000, sample=None):
        for _ in range(limit):
            if self.pipe.phase is phase:
                return
            self.tick(sample=sample)
        raise AssertionError(f"never reached {phase}, stuck in {self.pipe.phase}")

    def legs(self, start=0):
        return np.array([o.legs for o in self.out[start:]])


def assert_within_limits(pipe, legs, v_max=None, a_max=None):
    v = np.diff(legs, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    assert legs.min() >= pipe.leg_lo and legs.max() <= pipe.leg_hi
    assert np.max(np.abs(v), initial=0) <= (v_max or pipe.v_max) * (1 + 1e-9)
    assert np.max(np.abs(a), initial=0) <= (a_max or pipe.a_max) * (1 + 1e-6)


def _cue_slice(pipe, sc, n):
    """Tick ``pipe`` to WAITING, then feed it the ``n`` samples of ``sc`` one per tick; the
    outputs of those ticks."""
    d = Driver(pipe)
    d.until(Phase.WAITING)
    k0 = len(d.out)
    for k in range(n):
        pipe.feed(encode_native(k, sc.t[k], sc.f[k], sc.omega[k]), d.now)
        d.tick()
    return d.out[k0:]


# ------------------------------------------------------------------ equality with simulate()
# slalom's weave starts at 2.5 s (sample 250); "direct" drifts into the limiter after ~1.5 s
@pytest.mark.parametrize("name, n", [("null", 150), ("direct", 150), ("classical", 300),
                                     ("optimal", 250), ("adaptive", 250), ("lmpc", 100), ("nmpc", 100)])
def test_cueing_ticks_equal_simulate(platform, slalom, name, n):
    """The MPCs also check the online preview (constant prediction) and, for the NMPC, that
    deferring its preparation phase until after the send changes nothing."""
    sc = Slice(250, n, slalom)
    if name in ("lmpc", "nmpc"):
        from motioncue.server.pipeline import build_mca

        try:
            mca = build_mca(ServerConfig.from_dict({**config().to_dict(), "mca": name}), platform)
        except ImportError as exc:  # SolverUnavailableError is an ImportError
            pytest.skip(f"{name}: {exc}")
    else:
        mca = make_mca(name, platform)
    # fade_in = false: the MCA's commands from the first sample, as simulate() computes them
    out = _cue_slice(CueingPipeline(config(fade_in=False), platform=platform, mca=mca), sc, n)
    res = simulate(sc, make_mca(name, platform), platform)
    assert all(o.phase is Phase.RUNNING and not o.limited for o in out)
    assert [o.input_seq for o in out] == list(range(n))
    legs = np.array([o.legs for o in out])
    np.testing.assert_allclose(legs, platform.leg_lengths(res.series["cmd_pose"]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([o.pose for o in out]), res.series["cmd_pose"], rtol=0, atol=1e-9)


def test_the_trend_prediction_runs_live_as_in_simulate(platform, slalom):
    """With ``[reference] prediction = "trend"`` the live LMPC gets the offline strategy's
    preview: its commands equal simulate()'s with the same reference config."""
    from motioncue.reference import ReferenceConfig
    from motioncue.server.pipeline import build_mca

    n = 150
    sc = Slice(250, n, slalom)
    cfg = ServerConfig.from_dict({**config(fade_in=False).to_dict(), "mca": "lmpc",
                                  "reference": {"prediction": "trend"}})
    try:
        pipe = CueingPipeline(cfg, platform=platform, mca=build_mca(cfg, platform))
    except ImportError as exc:  # SolverUnavailableError is an ImportError
        pytest.skip(f"lmpc: {exc}")
    out = _cue_slice(pipe, sc, n)
    trend = simulate(sc, make_mca("lmpc", platform), platform,
                     reference=ReferenceConfig(prediction="trend"))
    const = simulate(sc, make_mca("lmpc", platform), platform)
    legs = np.array([o.legs for o in out])
    np.testing.assert_allclose(legs, platform.leg_lengths(trend.series["cmd_pose"]), rtol=0, atol=1e-9)
    # and the strategy matters: the constant prediction's commands differ
    assert np.abs(legs - platform.leg_lengths(const.series["cmd_pose"])).max() > 1e-4


def test_command_feedback_gives_the_same_commands_for_state_free_mcas(platform, slalom):
    # the classical washout never reads the measured state, so both feedbacks must agree exactly
    runs = []
    for feedback in ("emulator", "command"):
        cfg = ServerConfig.from_dict({**config().to_dict(), "feedback": feedback})
        pipe = CueingPipeline(cfg, platform=platform, mca=make_mca("classical", platform))
        d = Driver(pipe)
        d.until(Phase.WAITING)
        for k in range(200):
            d.tick(sample=(slalom.f[250 + k], slalom.omega[250 + k]))
        runs.append(d.legs())
    np.testing.assert_array_equal(runs[0], runs[1])


# ------------------------------------------------------------------ ramps
def test_start_ramp_from_park_to_neutral_within_limits(platform):
    pipe = CueingPipeline(config(), platform=platform)
    d = Driver(pipe)
    d.until(Phase.WAITING)
    legs = d.legs()
    np.testing.assert_allclose(legs[0], pipe.park_legs, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(legs[-1], pipe.neutral_legs)
    s = pipe.config.safety
    assert_within_limits(pipe, legs, pipe.v_max * s.ramp_velocity_fraction, pipe.a_max * s.ramp_acceleration_fraction)
    assert not any(o.limited for o in d.out)
    assert all(o.status & Status.RAMPING for o in d.out[1:-1])


def test_stop_ramps_to_neutral_then_park(platform, slalom):
    pipe = CueingPipeline(config(), platform=platform, mca=make_mca("direct", platform))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    for k in range(100):
        d.tick(sample=(slalom.f[250 + k], slalom.omega[250 + k]))
    moving = np.abs(d.out[-1].legs - pipe.neutral_legs).max()
    assert moving > 1e-3
    k0 = len(d.out)
    pipe.request(Control.STOP)
    d.until(Phase.PARKED, sample=(slalom.f[350], slalom.omega[350]))
    d.tick(5)
    legs = d.legs(k0 - 2)
    assert_within_limits(pipe, legs)
    np.testing.assert_array_equal(legs[-1], pipe.park_legs)
    phases = [o.phase for o in d.out[k0:]]
    assert phases.index(Phase.STOPPING) < phases.index(Phase.PARKING) < phases.index(Phase.PARKED)
    assert not any(o.limited for o in d.out[k0:])


def test_estop_brakes_parks_and_latches(platform, slalom):
    pipe = CueingPipeline(config(), platform=platform, mca=make_mca("direct", platform))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    for k in range(120):
        d.tick(sample=(slalom.f[250 + k], slalom.omega[250 + k]))
    speed = np.abs(d.out[-1].legs - d.out[-2].legs).max() / DT
    assert speed > 0.05  # moving when the button is pressed
    k0 = len(d.out)
    pipe.request(Control.ESTOP)
    d.until(Phase.PARKED, sample=(slalom.f[370], slalom.omega[370]))
    legs = d.legs(k0 - 2)
    assert_within_limits(pipe, legs)
    np.testing.assert_array_equal(legs[-1], pipe.park_legs)
    # braking to rest takes at most v / a_max (+1 sample)
    braking = [o for o in d.out[k0:] if o.phase is Phase.ESTOP_BRAKING]
    assert len(braking) <= int(np.ceil(speed / pipe.a_max / DT)) + 2
    assert all(o.status & Status.ESTOP for o in d.out[k0:])
    # latched: start is ignored until reset
    pipe.request(Control.START)
    d.tick(3)
    assert pipe.phase is Phase.PARKED and d.out[-1].status & Status.ESTOP
    pipe.request(Control.RESET)
    pipe.request(Control.START)
    d.tick()
    assert pipe.phase is Phase.STARTING and not d.out[-1].status & Status.ESTOP


# ------------------------------------------------------------------ watchdog, resume
def test_stale_telemetry_washes_out_within_the_configured_time(platform, slalom):
    pipe = CueingPipeline(config(), platform=platform, mca=make_mca("direct", platform))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    for k in range(120):
        d.tick(sample=(slalom.f[250 + k], slalom.omega[250 + k]))
    k_last = len(d.out) - 1
    s = pipe.config.safety
    d.tick(int((s.watchdog_timeout + s.washout_time) / DT) + 3)
    out = d.out[k_last:]
    assert out[-1].phase is Phase.WAITING and out[-1].status & Status.STALE
    np.testing.assert_array_equal(out[-1].legs, pipe.neutral_legs)
    assert_within_limits(pipe, d.legs(k_last - 2))
    assert any(o.phase is Phase.WASHOUT for o in out)


def test_resume_cross_fades_smoothly(platform, slalom):
    pipe = CueingPipeline(config(), platform=platform, mca=make_mca("classical", platform))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    for k in range(150):
        d.tick(sample=(slalom.f[250 + k], slalom.omega[250 + k]))
    k0 = len(d.out)
    d.tick(int(0.3 / DT))                       # stale: washout starts, not finished
    assert pipe.phase is Phase.WASHOUT
    for k in range(150, 250):                   # telemetry back
        d.tick(sample=(slalom.f[250 + k], slalom.omega[250 + k]))
    phases = [o.phase for o in d.out[k0:]]
    assert Phase.RESUMING in phases and phases[-1] is Phase.RUNNING
    legs = d.legs(k0 - 2)
    assert_within_limits(pipe, legs)
    assert not any(o.limited for o in d.out[k0:])
    assert pipe.counters["resumes"] == 1


# ------------------------------------------------------------------ failures
class FailingMCA:
    name, dt, horizon = "failing", DT, np.empty(0)

    def __init__(self, fail_at, mode):
        self.k, self.fail_at, self.mode, self.failures = 0, fail_at, mode, 0

    def reset(self, state):
        pass

    def step(self, inp, state):
        self.k += 1
        if self.k >= self.fail_at and self.mode == "raise":
            raise RuntimeError("solver exploded")
        if self.k >= self.fail_at and self.mode == "nan":
            return PlatformCommand.hold([np.nan] * 6)
        if self.k >= self.fail_at and self.mode == "solver":
            self.failures += 1
        return PlatformCommand.hold([0.01 * np.sin(0.05 * self.k), 0, 0, 0, 0, 0])

    def diagnostics(self):
        return {"solver_failures": float(self.failures), "status": 0.0}


@pytest.mark.parametrize("mode", ["raise", "nan"])
def test_mca_errors_wash_out(platform, mode):
    pipe = CueingPipeline(config(), platform=platform, mca=FailingMCA(50, mode))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    for _ in range(60):
        d.tick(sample=((0, 0, -9.81), (0, 0, 0)))
    assert pipe.phase is Phase.WASHOUT
    assert pipe.counters["mca_errors"] == 1


def test_solver_failures_are_counted_from_diagnostics(platform):
    pipe = CueingPipeline(config(), platform=platform, mca=FailingMCA(20, "solver"))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    k0 = len(d.out)
    for _ in range(30):
        d.tick(sample=((0, 0, -9.81), (0, 0, 0)))
    flagged = [bool(o.status & Status.SOLVER_FAILURE) for o in d.out[k0:]]
    assert pipe.counters["solver_failures"] == 11 == sum(flagged)
    assert pipe.phase in (Phase.RUNNING, Phase.RESUMING)   # still cueing (fading in)


# ------------------------------------------------------------------ the e-stop latch survives a restart
def test_the_estop_latch_survives_a_restart_until_reset(platform, tmp_path):
    cfg = ServerConfig.from_dict({"mca": "null", "mode": "lockstep",
                                  "safety": {"min_ramp_time": 0.5, "state_dir": str(tmp_path)}})
    assert cfg.safety.auto_start  # the default: a restart would start at once
    pipe = CueingPipeline(cfg, platform=platform)
    d = Driver(pipe)
    d.until(Phase.WAITING)
    pipe.request(Control.ESTOP)
    d.until(Phase.PARKED)
    assert pipe.estop_latched
    # the server is restarted (same configuration, auto_start): it must not move
    again = CueingPipeline(cfg, platform=platform)
    d2 = Driver(again)
    d2.tick(300)
    assert again.estop_latched and all(o.phase is Phase.PARKED for o in d2.out)
    assert all(o.status & Status.ESTOP for o in d2.out)
    np.testing.assert_array_equal(d2.legs(), np.tile(again.park_legs, (300, 1)))
    again.request(Control.START)
    d2.tick(5)
    assert again.phase is Phase.PARKED
    # an explicit reset clears it, for this run and the next
    again.request(Control.RESET)
    again.request(Control.START)
    d2.tick()
    assert again.phase is Phase.STARTING
    third = CueingPipeline(cfg, platform=platform)
    Driver(third).tick()
    assert not third.estop_latched and third.phase is Phase.STARTING


def test_serve_keeps_the_latch_in_the_user_state_directory_by_default(tmp_path, monkeypatch):
    from motioncue.server.startup import default_state_dir

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "xdg"))
    assert default_state_dir() == tmp_path / "xdg" / "motioncue"
    monkeypatch.delenv("XDG_STATE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_state_dir() == tmp_path / "home" / ".local" / "state" / "motioncue"


# ------------------------------------------------------------------ resume from WAITING is cross-faded
def _leg_jerk(legs):
    return np.abs(np.diff(legs, n=3, axis=0)) / DT**3


CORNER = 5.0  # lateral specific force of the corner [m/s^2] (0.5 g)


def _corner_sample(fy):
    return (0.0, fy, -9.81), (0.0, 0.0, fy / 20.0)   # ~20 m/s through the corner: yaw rate a/v


def test_resume_from_waiting_mid_corner_is_as_smooth_as_steady_cueing(platform, slalom):
    cfg = ServerConfig.from_dict({"mca": "classical", "mode": "lockstep"})   # the user's defaults
    # the steady-cueing bound: the largest leg jerk while the classical washout cues the built-in
    # slalom drive (20 s), past its first 2 s; measured 75 m/s^3
    pipe = CueingPipeline(cfg, platform=platform, mca=make_mca("classical", platform))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    k0 = len(d.out)
    for k in range(slalom.f.shape[0]):
        d.tick(sample=(slalom.f[k], slalom.omega[k]))
    steady = _leg_jerk(d.legs(k0 - 3))[200:].max()
    assert 10.0 < steady < 500.0  # sanity of the measurement [m/s^3]
    # a game drives into a corner, pauses (washout to neutral, WAITING) and resumes mid-corner
    pipe = CueingPipeline(cfg, platform=platform, mca=make_mca("classical", platform))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    for k in range(200):
        d.tick(sample=_corner_sample(min(k * DT, 1.0) * CORNER))
    d.until(Phase.WAITING)
    k1 = len(d.out)
    for _ in range(300):
        d.tick(sample=_corner_sample(CORNER))
    resumed = _leg_jerk(d.legs(k1 - 3)).max()
    print(f"leg jerk: resumed {resumed:.3g}, steady bound {steady:.3g} m/s^3")
    assert resumed <= steady * (1 + 1e-9), (resumed, steady)
    phases = [o.phase for o in d.out[k1:]]
    assert Phase.RESUMING in phases and phases[-1] is Phase.RUNNING
    assert not any(o.limited for o in d.out[k1:])


# ------------------------------------------------------------------ the e-stop park stays in range
class GoTo:
    """A stand-in MCA that moves the platform to one pose in ``T`` seconds and holds it."""

    name, dt, horizon = "goto", DT, np.empty(0)

    def __init__(self, target, T=3.0):
        self.target, self.T, self.k = np.asarray(target, float), T, 0

    def reset(self, state):
        self.k = 0

    def step(self, inp, state):
        from motioncue.server.safety import quintic

        z = np.zeros(6)
        p, v, a = quintic(z, z, z, self.target, self.T, self.k * DT)
        self.k += 1
        return PlatformCommand(pose=p, pose_rate=v, pose_accel=a)

    def diagnostics(self):
        return {}


# poses (roll/pitch/yaw with heave) from which a pose-space quintic to park dips through the
# leg floor (found by sampling the workspace)
TILTED = [[0.11, 0.16, 0.11, -0.1, 0.16, -0.15], [-0.15, -0.03, 0.02, 0.13, -0.16, 0.2]]


@pytest.mark.parametrize("target", TILTED)
@pytest.mark.parametrize("press_at", [2.0, 3.5])   # moving / at rest when the button is pressed
def test_estop_park_keeps_every_leg_in_range_without_the_limiter(platform, target, press_at):
    cfg = ServerConfig.from_dict({"mca": "null", "mode": "lockstep"})        # default fractions
    pipe = CueingPipeline(cfg, platform=platform, mca=GoTo(target))
    d = Driver(pipe)
    d.until(Phase.WAITING)
    d.tick(int(press_at / DT), sample=((0, 0, -9.81), (0, 0, 0)))
    legs_at = d.out[-1].legs
    assert legs_at.min() > pipe.leg_lo + 0.01  # inside the range when pressed
    k0 = len(d.out)
    pipe.request(Control.ESTOP)
    d.until(Phase.PARKED, limit=5000)
    out = d.out[k0:]
    legs = d.legs(k0 - 2)
    assert not any(o.limited for o in out), sum(o.limited for o in out)
    assert legs.min() >= pipe.leg_lo and legs.max() <= pipe.leg_hi
    park = np.array([o.legs for o in out if o.phase is Phase.ESTOP_PARKING])
    v = np.abs(np.diff(park, axis=0)) / DT
    assert v.max() <= pipe.v_max * cfg.safety.estop_park_velocity_fraction * (1 + 1e-9)
    assert_within_limits(pipe, legs)
    np.testing.assert_array_equal(legs[-1], pipe.park_legs)

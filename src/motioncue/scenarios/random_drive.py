"""Random drives: a seeded random road driven with a friction-limited speed profile.

A drive that no MCA was tuned on, reproducible from its seed:

1. the road is a random open sequence of straights, corners (clothoid in, constant-radius arc,
   clothoid out, left or right) and lane changes (two opposite shallow corners that move the
   car sideways by one lane) built with :mod:`motioncue.scenarios.track`'s pieces, so the
   curvature is continuous;
2. every straight and lane change gets a random speed limit (town to motorway speeds); the
   driver plans the fastest speed along the road under these limits and each axle's friction
   circle (:func:`~motioncue.scenarios.vehicle.axle_limits`: a fraction ``grip`` of ``mu Fz``
   with load transfer and the brake split), the motor power, drag and rolling resistance, by a
   forward (acceleration) and a backward (braking) pass, starting and ending at rest, so a
   drive has launches, braking into slow zones and corners, and a final stop;
3. the car follows the road exactly (a kinematic path follower: no sideslip); the travelled
   distance goes through a critically damped second-order lag (the driver's and the
   powertrain's, time constant :data:`DRIVE_LAG`), so the longitudinal acceleration is
   continuous;
4. body roll and pitch follow from the roll and pitch gradients through the body modes
   (:func:`~motioncue.scenarios.vehicle.body_attitude`), and the trajectory goes through the
   virtual sensor (:func:`~motioncue.scenarios.sensor.eye_point_signals`).

The drive stands still for :data:`START_REST` s at the start and at least :data:`END_REST` s at
the end; the stop is placed so that the drive lasts exactly ``duration``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict

import numpy as np

from .._validate import positive_float
from ..errors import ConfigError
from .scenario import Scenario
from .sensor import DEFAULT_EYE_OFFSET, eye_offset_tuple, sample_drive
from .track import Corner, Straight, Track, _assemble, _pieces
from .vehicle import HATCHBACK, axle_limits, body_attitude, check_drive

__all__ = ["random_drive", "random_road", "START_REST", "END_REST", "DRIVE_LAG", "LANE_WIDTH"]

#: Standstill at the start of every random drive [s].
START_REST = 1.0
#: Shortest standstill at the end [s] (long enough for the drive lag to settle).
END_REST = 2.0
#: Time constant of the critically damped lag on the travelled distance [s].
DRIVE_LAG = 0.08
#: Lateral offset of a lane change [m] (a motorway lane).
LANE_WIDTH = 3.5
#: Integration grid of the kinematics [s] and of the speed plan [m].
_SIM_DT = 0.005
_DS = 0.5


def _lane_change(rng, direction: float) -> tuple[Corner, Corner, float]:
    """Two opposite corners whose arcs move the car one lane sideways over 40-120 m."""
    length = float(rng.uniform(40.0, 120.0))
    # Two back-to-back arcs turning +theta then -theta: offset 2 R (1 - cos theta) over a
    # length 2 R sin theta, so tan(theta / 2) = offset / length.
    theta = 2.0 * math.atan(LANE_WIDTH / length)
    radius = length / (2.0 * math.sin(theta))
    deg = math.degrees(theta) * direction
    return Corner(deg, radius, name="lane change"), Corner(-deg, radius, name="lane change"), length


def random_road(rng: np.random.Generator, min_length: float, max_speed: float):
    """A random open road at least ``min_length`` [m] long and a speed limit per piece.

    Returns
    -------
    track : Track
        The road (open: only arc lengths below ``track.total_length`` are used).
    limit : list of (s_start, s_end, speed_limit [m/s])
    segments : list of dict
        What was drawn, in road order (kind, start and end arc length [m], parameters).
    """
    layout: list[Straight | Corner] = [Straight(float(rng.uniform(60.0, 200.0)), "start")]
    caps = [float(rng.uniform(0.5, 1.0)) * max_speed]
    kinds = ["straight"]
    length = layout[0].length
    last = "straight"
    while length < min_length:
        # Corners and lane changes are always separated by a straight.
        if last != "straight":
            kind = "straight"
        else:
            kind = str(rng.choice(["corner", "lane_change", "straight"], p=[0.5, 0.3, 0.2]))
        if kind == "straight":
            straight = float(rng.uniform(40.0, 300.0))
            # Town (20 km/h) to the road's top speed: slow zones make braking and launches.
            layout.append(Straight(straight))
            caps.append(float(rng.uniform(20.0 / 3.6, max_speed)))
            kinds.append(kind)
            length += straight
        elif kind == "corner":
            angle = float(rng.uniform(20.0, 150.0)) * float(rng.choice([-1.0, 1.0]))
            radius = float(math.exp(rng.uniform(math.log(15.0), math.log(300.0))))
            layout.append(Corner(angle, radius, name="corner"))
            caps.append(max_speed)  # the friction limits the corner's speed
            kinds.append(kind)
            length += math.radians(abs(angle)) * radius
        else:
            first, second, span = _lane_change(rng, float(rng.choice([-1.0, 1.0])))
            cap = float(rng.uniform(60.0 / 3.6, max_speed))
            layout += [first, second]
            caps += [cap, cap]
            kinds += [kind, kind]
            length += span
        last = kind
    # A straight to stop on.
    layout.append(Straight(300.0, "end"))
    caps.append(max_speed)
    kinds.append("straight")
    pieces, corners = _pieces(layout, ())
    track = _assemble(pieces, corners)
    # Each layout item is one piece (straight) or three (clothoid, arc, clothoid).
    limit, segments = [], []
    k = 0
    for item, cap, kind in zip(layout, caps, kinds):
        count = 1 if isinstance(item, Straight) else 3
        s0 = float(track.s0[k])
        s1 = float(track.s0[k + count - 1] + track.length[k + count - 1])
        limit.append((s0, s1, cap))
        seg = dict(kind=kind, s_start=s0, s_end=s1, speed_limit_kmh=cap * 3.6)
        if isinstance(item, Corner):
            seg.update(angle_deg=item.angle_deg, radius=item.radius)
        segments.append(seg)
        k += count
    return track, limit, segments


def _plan(track: Track, limit, vehicle, mu: float, grip: float):
    """Speed limit along the road, the forward (from rest) pass, and the tools for the stop."""
    n = int(track.total_length / _DS)
    s = np.arange(n) * _DS
    kappa = track.curvature(s)
    vmax = np.full(n, np.inf)
    for s0, s1, cap in limit:
        sel = (s >= s0) & (s < s1)
        vmax[sel] = np.minimum(vmax[sel], cap)
    ay_max, ay_grid, at_max, at_min = axle_limits(vehicle, mu, grip)
    vmax = np.minimum(vmax, np.sqrt(ay_max / np.maximum(np.abs(kappa), 1e-9)))
    m = vehicle.mass
    kap = np.abs(kappa)

    def up(v, i):
        ay = min(v * v * kap[i], ay_max)
        acc = float(np.interp(ay, ay_grid, at_max))
        return min(acc, vehicle.power / (m * max(v, 1.0))) - vehicle.resistance(v) / m

    def down(v, i):
        ay = min(v * v * kap[i], ay_max)
        return -float(np.interp(ay, ay_grid, at_min)) + vehicle.resistance(v) / m

    fwd = np.zeros(n)
    v = 0.0
    for i in range(n):
        v = min(v, vmax[i])
        fwd[i] = v
        v = math.sqrt(max(v * v + 2.0 * _DS * up(v, i), 0.0))
    return s, kappa, fwd, down


def _stop_at(fwd, down, k: int) -> np.ndarray:
    """The plan that stops at grid index ``k``: the backward (braking) pass from rest there."""
    out = np.zeros(k + 1)
    v = 0.0
    for i in range(k, -1, -1):
        v = min(v, fwd[i])
        out[i] = v
        v = math.sqrt(v * v + 2.0 * _DS * down(v, i))
    out[0] = 0.0
    return out


def _elapsed(speed) -> np.ndarray:
    """Time at each grid point of a plan that starts and ends at rest [s]."""
    mean = 0.5 * (speed[1:] + speed[:-1])
    # Only the first and last step can start or end at zero speed and their mean is positive.
    step = _DS / np.maximum(mean, 1e-6)
    return np.concatenate([[0.0], np.cumsum(step)])


def random_drive(*, seed: int = 0, duration: float = 60.0, dt: float = 0.01, mu: float = 1.0,
                 grip: float = 0.8, max_speed_kmh: float = 130.0,
                 roll_gradient_deg_per_g: float = 4.0, pitch_gradient_deg_per_g: float = 1.5,
                 eye_offset=DEFAULT_EYE_OFFSET) -> Scenario:
    """A random, physically plausible drive on a random road (see the module docs).

    Parameters
    ----------
    seed : int
        Seed of the random road (``numpy.random.default_rng``); the same seed gives the same
        drive, bit for bit.
    duration : float
        Length of the drive [s], in [10, 600]; it starts and ends at rest.
    dt : float
        Output sample time [s], in [0.005, 0.1].
    mu : float
        Tyre-road friction coefficient [-], in [0.3, 1.5].
    grip : float
        Fraction of each axle's friction the driver uses in corners, launches and braking [-],
        in [0.2, 1.0).
    max_speed_kmh : float
        Highest speed limit on the road [km/h], in [30, 250].
    roll_gradient_deg_per_g, pitch_gradient_deg_per_g : float
        Body roll per g of lateral and pitch per g of longitudinal acceleration [deg/g].
    eye_offset : tuple of 3 floats
        Eye point relative to the CoG in the vehicle frame [m].

    Returns
    -------
    Scenario
        Named ``random``; ``parameters`` holds the inputs, the drawn road (``segments``), the
        distance driven and the top speed.

    Examples
    --------
    >>> s = random_drive(seed=3, duration=20.0)
    >>> round(s.duration, 6)
    20.0
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError("random.seed", seed, "an integer >= 0")
    duration = positive_float("random.duration", duration, unit="s")
    dt = positive_float("random.dt", dt, unit="s")
    vmax = positive_float("random.max_speed_kmh", max_speed_kmh, unit="km/h")
    eye = eye_offset_tuple(eye_offset, "random.eye_offset")
    if not 10.0 <= duration <= 600.0:
        raise ConfigError("random.duration", duration, "a duration in [10, 600] s")
    if not 0.005 <= dt <= 0.1:
        raise ConfigError("random.dt", dt, "a sample time in [0.005, 0.1] s")
    mu, grip, k_roll, k_pitch = check_drive("random", mu, grip, roll_gradient_deg_per_g,
                                            pitch_gradient_deg_per_g, grip_min=0.2)
    if not 30.0 <= vmax <= 250.0:
        raise ConfigError("random.max_speed_kmh", max_speed_kmh, "a speed in [30, 250] km/h")
    return _drive_cached(int(seed), duration, dt, mu, grip, vmax, k_roll, k_pitch, eye)


@functools.lru_cache(maxsize=16)
def _drive_cached(seed, duration, dt, mu, grip, vmax_kmh, k_roll, k_pitch, eye) -> Scenario:
    from dataclasses import replace

    vehicle = replace(HATCHBACK, roll_gradient_deg_per_g=k_roll, pitch_gradient_deg_per_g=k_pitch)
    rng = np.random.default_rng(seed)
    vmax = vmax_kmh / 3.6
    driving = duration - START_REST - END_REST
    # Driving at the limits would cover at most vmax * time; the road is twice that long
    # so that there is always road left where the stop must be.
    road, limit, segments = random_road(rng, max(2.0 * vmax * driving, 200.0), vmax)
    s, kappa, fwd, down = _plan(road, limit, vehicle, mu, grip)

    # The latest stop that still fits in the drive: elapsed time grows with the stop's index.
    lo, hi = 1, len(s) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _elapsed(_stop_at(fwd, down, mid))[-1] <= driving:
            lo = mid
        else:
            hi = mid
    plan = _stop_at(fwd, down, lo)
    t_plan = START_REST + _elapsed(plan)
    s_plan = s[: lo + 1]

    t_fine = np.arange(int(math.floor(duration / _SIM_DT + 1e-9)) + 1) * _SIM_DT
    s_raw = _distance(t_fine, t_plan, s_plan, plan)
    dist = _lag2(s_raw, _SIM_DT, DRIVE_LAG)
    speed = np.gradient(dist, _SIM_DT)
    along = np.gradient(speed, _SIM_DT)
    curv = road.curvature(dist)
    accel = np.column_stack([along, speed**2 * curv])
    roll, pitch = body_attitude(t_fine, accel, vehicle)
    attitude = np.column_stack([roll, pitch, road.heading(dist)])
    position = road.position(dist)
    t_out = np.arange(int(math.floor(duration / dt + 1e-9)) + 1) * dt
    f, omega, att_out, pos_out = sample_drive(t_fine, position, attitude, eye, t_out)
    speed_out = np.interp(t_out, t_fine, speed)
    used = [seg for seg in segments if seg["s_start"] < s_plan[-1]]
    counts = {k: sum(1 for seg in used if seg["kind"] == k) for k in ("corner", "lane_change")}
    params = dict(seed=seed, duration=duration, dt=dt, mu=mu, grip=grip, max_speed_kmh=vmax_kmh,
                  roll_gradient_deg_per_g=k_roll, pitch_gradient_deg_per_g=k_pitch,
                  eye_offset=list(eye), distance=float(s_plan[-1]),
                  top_speed_kmh=float(speed_out.max() * 3.6), segments=used,
                  vehicle=asdict(vehicle))
    text = (f"Random drive (seed {seed}): {s_plan[-1]:.0f} m of a random road with "
            f"{counts['corner']} corners and {len(used) - sum(counts.values())} straights "
            f"(speed limits up to {vmax_kmh:g} km/h), {counts['lane_change'] // 2} lane changes, "
            f"friction-limited speed profile (mu = {mu:g}, {grip:.0%} used), from rest to rest "
            f"in {duration:g} s, top speed {speed_out.max() * 3.6:.0f} km/h.")
    return Scenario(name="random", t=t_out, f=f, omega=omega, attitude=att_out, speed=speed_out,
                    position=pos_out, description=text, parameters=params)


def _distance(t, t_plan, s_plan, v_plan) -> np.ndarray:
    """Distance at times ``t`` [m]: constant acceleration between the plan's grid points
    (the speed plan's own assumption), at rest before the first and after the last."""
    i = np.clip(np.searchsorted(t_plan, t, side="right") - 1, 0, len(t_plan) - 2)
    tau = np.clip(t - t_plan[i], 0.0, None)
    span = t_plan[i + 1] - t_plan[i]
    tau = np.minimum(tau, span)
    acc = (v_plan[i + 1] - v_plan[i]) / span
    return s_plan[i] + v_plan[i] * tau + 0.5 * acc * tau**2


def _lag2(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """``x`` through ``1 / (tau s + 1)^2`` (exact for a piecewise-linear input), from rest."""
    from scipy.signal import cont2discrete, lfilter, lfilter_zi

    w = 1.0 / tau
    num, den, _ = cont2discrete(([w * w], [1.0, 2.0 * w, w * w]), dt, method="foh")
    num = np.ravel(num)
    return lfilter(num, den, x, zi=lfilter_zi(num, den) * x[0])[0]

"""A single-track vehicle driven around a :class:`~motioncue.scenarios.track.Track`.

Three parts, each a pure function:

* :func:`speed_profile`: the fastest speed the driver plans along the lap, from each axle's
  friction circle (a fraction ``grip`` of ``mu Fz``, with load transfer, front-wheel drive and
  the brake split: :func:`axle_limits`), the motor power, drag and rolling resistance, by the
  usual forward (acceleration) and backward (braking) passes;
* :func:`simulate_lap`: a dynamic single-track (bicycle) model with Pacejka magic-formula
  lateral tyres, friction-ellipse limits and longitudinal load transfer, written in the track's
  curvilinear (Frenet) coordinates so that no nearest-point search is needed; a driver model
  steers with a nonlinear curvature feedforward (the tyre model inverted along the plan) plus
  a cascaded lateral-offset / yaw-rate feedback and tracks the planned speed through a
  second-order actuator lag; integrated by fixed-step RK4 with the driver's commands held
  over each step;
* :func:`quasi_static_attitude`: body roll and pitch from roll and pitch gradients, and
  :func:`body_attitude`: the same through the body's second-order roll and pitch modes.

Sign conventions: ground frame x north, y east, z down; vehicle frame x forward, y right, z
down; a positive yaw rate, curvature, lateral acceleration and steering angle mean a right turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .._validate import positive_float
from ..errors import ConfigError
from ..frames import GRAVITY
from .track import Track

__all__ = ["VehicleParams", "HATCHBACK", "LapTrace", "speed_profile", "simulate_lap", "check_drive",
           "magic_formula", "quasi_static_attitude", "body_attitude", "axle_limits"]


@dataclass(frozen=True)
class VehicleParams:
    """Single-track model parameters of a road car.

    The defaults (:data:`HATCHBACK`) describe a sporty compact hatchback of the VW Golf VII
    class. Sources and choices:

    * wheelbase 2.637 m (Golf VII) and mass: Golf VII kerb masses run from 1210 kg (1.2 TSI)
      to 1510 kg (e-Golf) in VW's 2013 launch data as reported by km77.com and
      carscoops.com; 1450 kg is a mid value with the driver on board;
    * 60 % of the weight on the front axle, usual for a front-engined, front-driven hatchback;
    * yaw inertia ``I_z = m a b`` (dynamic index 1): the CommonRoad BMW 320i set (Althoff and
      Wuersching, "CommonRoad: Vehicle Models", 2020, vehicle 2) has ``I_z / (m a b) = 0.996``;
    * tyres: magic-formula shape factor 1.35 and load-normalised cornering stiffness 21.9 /rad
      from the ADAMS-handbook tyre of the same CommonRoad report (``p_cy1 = 1.3507``,
      ``p_ky1 = -21.92``); the front axle's effective stiffness is lowered to 13 /rad for
      steering and suspension compliance, which gives an understeer gradient of ~1.8 deg/g;
      the stiffness is degressive in load (magic-formula ``p_ky2 = 1.5``), which keeps the car
      understeering (stable) under 9 m/s^2 braking, where a load-linear tyre would make it
      oversteer and unstable above ~30 m/s;
    * the front axle's friction is 0.9 of the road's (see ``front_grip``), so that at the
      limit the front saturates first (limit understeer), as road cars are tuned;
    * 150 kW (between the e-Golf's 85 kW and the GTI's 162 kW) and ``c_d A = 0.66 m^2``
      (``c_d`` about 0.30 on about 2.2 m^2, usual compact-car values): top speed about
      250 km/h on the flat, 225 km/h at the end of the circuit's longest straight;
    * roll gradient 4 deg/g and pitch gradient 1.5 deg/g, typical of compact cars; body roll
      and pitch modes at 1.5 and 1.8 Hz with damping ratio 0.7 (:func:`body_attitude`).
    """

    #: Vehicle mass with driver [kg].
    mass: float = 1450.0
    #: Wheelbase [m].
    wheelbase: float = 2.637
    #: Fraction of the static weight on the front axle [-].
    front_weight: float = 0.60
    #: Centre-of-gravity height above the road [m].
    cg_height: float = 0.55
    #: Yaw moment of inertia [kg m^2]; None uses ``m a b``.
    yaw_inertia: float | None = None
    #: Magic-formula shape factor C of the lateral tyre force [-].
    tyre_shape: float = 1.35
    #: Front axle cornering stiffness per unit of static axle load [1/rad].
    front_cornering: float = 13.0
    #: Rear axle cornering stiffness per unit of static axle load [1/rad].
    rear_cornering: float = 21.9
    #: Friction of the front axle relative to the road's [-]: below 1 for the lateral load
    #: transfer a stiffer front anti-roll set-up puts on it, which makes the car understeer
    #: at the limit (the usual, stable tuning of a road car).
    front_grip: float = 0.90
    #: Load degression of the cornering stiffness, ``K(Fz) ~ sin(2 atan(Fz / (k Fz_static)))``
    #: as the magic formula's ``p_ky2`` [-].
    cornering_load_factor: float = 1.5
    #: Maximum motor power at the wheels [W].
    power: float = 150e3
    #: Drag coefficient times frontal area [m^2].
    drag_area: float = 0.66
    #: Air density [kg/m^3].
    air_density: float = 1.2
    #: Rolling resistance coefficient [-].
    rolling_resistance: float = 0.012
    #: Largest road-wheel steering angle [rad].
    max_steer: float = 0.6
    #: Roll gradient: body roll per g of lateral acceleration, rolling outwards [deg/g].
    roll_gradient_deg_per_g: float = 4.0
    #: Pitch gradient: nose-down pitch per g of deceleration (squat when accelerating) [deg/g].
    pitch_gradient_deg_per_g: float = 1.5
    #: Natural frequency of the body's roll mode [Hz] (passenger cars: about 1-2 Hz).
    roll_frequency: float = 1.5
    #: Natural frequency of the body's pitch mode [Hz].
    pitch_frequency: float = 1.8
    #: Damping ratio of both body modes [-].
    body_damping: float = 0.7

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            allow_zero = f.name in ("rolling_resistance", "drag_area", "roll_gradient_deg_per_g",
                                    "pitch_gradient_deg_per_g")
            positive_float(f"vehicle.{f.name}", value, allow_zero=allow_zero)
        if not 0.0 < self.front_weight < 1.0:
            raise ConfigError("vehicle.front_weight", self.front_weight, "a fraction in (0, 1)")

    @property
    def a(self) -> float:
        """Distance from the centre of gravity to the front axle [m]."""
        return (1.0 - self.front_weight) * self.wheelbase

    @property
    def b(self) -> float:
        """Distance from the centre of gravity to the rear axle [m]."""
        return self.front_weight * self.wheelbase

    @property
    def inertia(self) -> float:
        """Yaw moment of inertia [kg m^2]."""
        return self.yaw_inertia if self.yaw_inertia is not None else self.mass * self.a * self.b

    def resistance(self, v):
        """Drag plus rolling resistance [N] at speed ``v`` [m/s]."""
        return 0.5 * self.air_density * self.drag_area * v * v + self.rolling_resistance * self.mass * GRAVITY


#: The default vehicle: a sporty compact hatchback (see :class:`VehicleParams`).
HATCHBACK = VehicleParams()


def check_drive(owner: str, mu, grip, roll_gradient_deg_per_g, pitch_gradient_deg_per_g, *,
                grip_min: float) -> tuple[float, float, float, float]:
    """The road and body parameters a simulated drive shares (the lap, the random drive), checked.

    Returns ``(mu, grip, roll gradient, pitch gradient)`` as floats: the friction coefficient
    in [0.3, 1.5], the used fraction of it in ``[grip_min, 1)`` and the body's roll and pitch
    per g of acceleration (>= 0) [deg/g]; a bad value raises :class:`ConfigError` naming
    ``<owner>.<parameter>``.
    """
    mu = positive_float(f"{owner}.mu", mu)
    grip = positive_float(f"{owner}.grip", grip)
    k_roll = positive_float(f"{owner}.roll_gradient_deg_per_g", roll_gradient_deg_per_g,
                            unit="deg/g", allow_zero=True)
    k_pitch = positive_float(f"{owner}.pitch_gradient_deg_per_g", pitch_gradient_deg_per_g,
                             unit="deg/g", allow_zero=True)
    if not 0.3 <= mu <= 1.5:
        raise ConfigError(f"{owner}.mu", mu, "a friction coefficient in [0.3, 1.5]")
    if not grip_min <= grip < 1.0:
        raise ConfigError(f"{owner}.grip", grip, f"a fraction in [{grip_min:g}, 1.0)")
    return mu, grip, k_roll, k_pitch


def magic_formula(alpha, fz, peak, stiffness, shape):
    """Pacejka magic-formula lateral force ``D sin(C atan(B alpha))`` with ``E = 0`` [N].

    Parameters
    ----------
    alpha : float or ndarray
        Slip angle [rad]; > 0 pushes the tyre to the right.
    fz : float or ndarray
        Normal load [N] (scales the cornering stiffness).
    peak : float or ndarray
        Peak force D [N] (``mu fz`` reduced by the longitudinal force on a friction ellipse).
    stiffness : float
        Cornering stiffness per unit load [1/rad]: ``B C D = stiffness * fz``.
    shape : float
        Shape factor C [-].
    """
    peak = np.maximum(peak, 1e-9 * fz + 1e-9)
    stiff_b = stiffness * fz / (shape * peak)
    return peak * np.sin(shape * np.arctan(stiff_b * alpha))


@dataclass(frozen=True)
class SpeedPlan:
    """The driver's plan on a uniform arc-length grid over one lap."""

    #: Arc length of the grid points [m], shape (n,), ``s[0] = 0``, spacing ``ds``.
    s: np.ndarray
    #: Planned speed [m/s], shape (n,).
    speed: np.ndarray
    #: Planned longitudinal acceleration [m/s^2], shape (n,).
    accel: np.ndarray
    #: Curvature [1/m], shape (n,).
    curvature: np.ndarray
    #: Grid spacing [m].
    ds: float


#: Rear brake force relative to the rear axle's share of the dynamic load [-]: brake-force
#: distribution keeps the rear below its share so that the rear never locks (or slides) first.
REAR_BRAKE_SHARE = 0.7


def _axle_forces(at, ay, vehicle: VehicleParams):
    """Axle loads and tyre forces [N] for a tyre longitudinal and a lateral acceleration."""
    m, g, L, h = vehicle.mass, GRAVITY, vehicle.wheelbase, vehicle.cg_height
    fzf = m * (g * vehicle.b - at * h) / L
    fzr = m * (g * vehicle.a + at * h) / L
    fyf = m * ay * vehicle.b / L
    fyr = m * ay * vehicle.a / L
    fxr = np.where(at > 0.0, 0.0, REAR_BRAKE_SHARE * m * at * fzr / (m * g))
    fxf = m * at - fxr
    return fzf, fzr, fxf, fxr, fyf, fyr


def axle_limits(vehicle: VehicleParams, mu: float, grip: float, n: int = 257):
    """Tyre longitudinal acceleration range per lateral acceleration, axle by axle.

    Each axle's force must stay in its friction circle (``grip * mu * Fz``, the front axle
    also scaled by ``vehicle.front_grip``) with longitudinal load transfer, front-wheel drive
    and the brake split of :data:`REAR_BRAKE_SHARE`.

    Returns
    -------
    ay_max : float
        Largest steady lateral acceleration [m/s^2].
    ay, at_max, at_min : ndarray, shape (n,)
        Lateral accelerations from 0 to ``ay_max`` [m/s^2] and the largest driving and
        braking tyre acceleration at each [m/s^2] (``at_min <= 0 <= at_max``); drag and
        rolling resistance come on top.
    """
    g = GRAVITY
    gf, gr = grip * mu * vehicle.front_grip, grip * mu
    ay_max = min(gf, gr) * g
    ay = np.linspace(0.0, ay_max, n)

    def ok(at):
        fzf, fzr, fxf, fxr, fyf, fyr = _axle_forces(at, ay, vehicle)
        return ((fxf**2 + fyf**2 <= (gf * fzf) ** 2) & (fxr**2 + fyr**2 <= (gr * fzr) ** 2)
                & (fzf > 0) & (fzr > 0))

    def bisect(sign):
        lo, hi = np.zeros(n), np.full(n, sign * 2.0 * g)
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            good = ok(mid)
            lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
        return lo

    return ay_max, ay, bisect(1.0), bisect(-1.0)


def speed_profile(track: Track, vehicle: VehicleParams = HATCHBACK, *, mu: float = 1.0,
                  grip: float = 0.96, ds: float = 0.5, top_speed: float = 250.0 / 3.6) -> SpeedPlan:
    """Friction-, traction- and power-limited speed profile over one lap.

    Parameters
    ----------
    track : Track
    vehicle : VehicleParams
    mu : float
        Tyre-road friction coefficient [-].
    grip : float
        Fraction of each axle's friction the driver plans to use [-] (the margin absorbs the
        lags of the driver model).
    ds : float
        Grid spacing [m].
    top_speed : float
        Speed limit of the car [m/s].

    Returns
    -------
    SpeedPlan
        The profile is periodic: two laps are swept in each direction so that the speed at the
        start matches the speed at the end.
    """
    n = int(round(track.total_length / ds))
    ds = track.total_length / n
    s = np.arange(n) * ds
    kappa = track.curvature(s)
    m = vehicle.mass
    ay_max, ay_grid, at_max, at_min = axle_limits(vehicle, mu, grip)
    v_corner = np.minimum(np.sqrt(ay_max / np.maximum(np.abs(kappa), 1e-9)), top_speed)
    step = ay_grid[1]
    up, down = at_max.tolist(), at_min.tolist()
    last = len(up) - 1

    def table(values, ay):
        x = min(ay / step, float(last))
        i = min(int(x), last - 1)
        return values[i] + (x - i) * (values[i + 1] - values[i])

    kap = np.abs(kappa).tolist()
    vmax = v_corner.tolist()
    fwd = [0.0] * n
    v = vmax[0]
    for lap in range(2):
        for i in range(n):
            v = min(v, vmax[i])
            if lap == 1:
                fwd[i] = v
            res = vehicle.resistance(v) / m
            acc = min(table(up, v * v * kap[i]), vehicle.power / (m * max(v, 1.0))) - res
            v = min(math.sqrt(max(v * v + 2.0 * ds * acc, 0.0)), top_speed)
    bwd = [0.0] * n
    v = vmax[-1]
    for lap in range(2):
        for i in range(n - 1, -1, -1):
            v = min(v, fwd[i])
            if lap == 1:
                bwd[i] = v
            dec = -table(down, v * v * kap[i]) + vehicle.resistance(v) / m
            v = math.sqrt(v * v + 2.0 * ds * dec)
    speed = np.array(bwd)
    nxt = np.roll(speed, -1)
    accel = (nxt**2 - speed**2) / (2.0 * ds)
    return SpeedPlan(s=s, speed=speed, accel=accel, curvature=kappa, ds=ds)


@dataclass(frozen=True)
class LapTrace:
    """Samples of one simulated lap at the integration step."""

    #: Time [s], shape (n,).
    t: np.ndarray
    #: Centre-of-gravity position (x north, y east) [m], shape (n, 2).
    position: np.ndarray
    #: Yaw angle [rad] (continuous), shape (n,).
    yaw: np.ndarray
    #: Longitudinal and lateral velocity in the vehicle frame [m/s], shape (n, 2).
    velocity: np.ndarray
    #: Yaw rate [rad/s], shape (n,).
    yaw_rate: np.ndarray
    #: Longitudinal and lateral acceleration of the CoG in the vehicle frame [m/s^2], (n, 2).
    accel: np.ndarray
    #: Arc length along the track [m], shape (n,).
    s: np.ndarray
    #: Lateral offset from the centre line (> 0 right) [m], shape (n,).
    lateral_error: np.ndarray
    #: Road-wheel steering angle [rad], shape (n,).
    steer: np.ndarray


def _steer_feedforward(plan: SpeedPlan, vehicle: VehicleParams, mu: float) -> np.ndarray:
    """Steady-state steering angle for the plan's speed and curvature, through the tyre model."""
    m, g, L = vehicle.mass, GRAVITY, vehicle.wheelbase
    a_y = plan.speed**2 * plan.curvature
    fzf = m * g * vehicle.b / L
    fzr = m * g * vehicle.a / L
    alpha = np.linspace(0.0, 0.5, 2001)

    def inverse(force, fz, stiff, grip_axle):
        curve = magic_formula(alpha, fz, grip_axle * mu * fz, stiff, vehicle.tyre_shape)
        top = int(np.argmax(curve))
        mag = np.interp(np.minimum(np.abs(force), curve[top]), curve[:top + 1], alpha[:top + 1])
        return np.sign(force) * mag

    alpha_f = inverse(m * a_y * vehicle.b / L, fzf, vehicle.front_cornering, vehicle.front_grip)
    alpha_r = inverse(m * a_y * vehicle.a / L, fzr, vehicle.rear_cornering, 1.0)
    return L * plan.curvature + alpha_f - alpha_r


def simulate_lap(track: Track, vehicle: VehicleParams = HATCHBACK, *, mu: float = 1.0,
                 grip: float = 0.96, sim_dt: float = 0.005, top_speed: float = 250.0 / 3.6,
                 steer_lag: float = 0.08, drive_lag: float = 0.06,
                 lateral_bandwidth: float = 1.5) -> LapTrace:
    """Drive one flying lap with the single-track model and the driver model.

    Parameters
    ----------
    track : Track
    vehicle : VehicleParams
    mu : float
        Tyre-road friction coefficient [-].
    grip : float
        Fraction of the friction the driver plans to use [-].
    sim_dt : float
        Fixed RK4 step [s].
    top_speed : float
        Speed limit [m/s].
    steer_lag, drive_lag : float
        Time constants of the steering actuator and of each of the two longitudinal lags [s].
    lateral_bandwidth : float
        Natural frequency of the lateral-error feedback [rad/s] (damping ratio 0.9).

    Returns
    -------
    LapTrace
        Samples every ``sim_dt`` from the start line (s = 0) until the car crosses it again.
    """
    plan = speed_profile(track, vehicle, mu=mu, grip=grip, top_speed=top_speed)
    delta_ff = _steer_feedforward(plan, vehicle, mu)
    n_grid = len(plan.s)
    # Python lists: indexing them is several times faster than numpy scalars in the RK4 loop.
    kap = np.append(plan.curvature, plan.curvature[0]).tolist()
    vref = np.append(plan.speed, plan.speed[0]).tolist()
    aref = np.append(plan.accel, plan.accel[0]).tolist()
    dff = np.append(delta_ff, delta_ff[0]).tolist()
    ds_grid = plan.ds
    lap = track.total_length

    m, L, h = vehicle.mass, vehicle.wheelbase, vehicle.cg_height
    a_cg, b_cg, iz = vehicle.a, vehicle.b, vehicle.inertia
    g = GRAVITY
    cf, cr, shape = vehicle.front_cornering, vehicle.rear_cornering, vehicle.tyre_shape
    power = vehicle.power
    half_rho_cda = 0.5 * vehicle.air_density * vehicle.drag_area
    f_roll = vehicle.rolling_resistance * m * g
    max_steer = vehicle.max_steer
    wn = lateral_bandwidth
    zeta = 0.9
    fzf0, fzr0 = m * g * b_cg / L, m * g * a_cg / L
    k_us = (m / L) * (b_cg / (cf * m * g * b_cg / L) - a_cg / (cr * m * g * a_cg / L))
    ay_lim, ay_grid, lim_up, lim_down = axle_limits(vehicle, mu, min(1.0, grip + 0.05))
    a_max_cmd = ay_lim
    lim_step = ay_grid[1]
    lim_up, lim_down = lim_up.tolist(), lim_down.tolist()
    lim_last = len(lim_up) - 1

    def table(values, ay):
        x = min(ay / lim_step, float(lim_last))
        i = min(int(x), lim_last - 1)
        return values[i] + (x - i) * (values[i + 1] - values[i])
    speed_gain = 1.0
    yaw_gain = 1.5

    def lookup(table, s):
        x = (s % lap) / ds_grid
        i = int(x)
        if i >= n_grid:
            i = n_grid - 1
        w = x - i
        return table[i] + w * (table[i + 1] - table[i])

    kload = vehicle.cornering_load_factor
    front_grip = vehicle.front_grip
    norm = math.sin(2.0 * math.atan(1.0 / kload))

    def driver(y):
        """Steering and acceleration commands, held over one step (a 1/sim_dt Hz driver)."""
        s, ey, ep, vx, vy, r = y[:6]
        vxs = max(vx, 1.0)
        # Longitudinal, with a preview that covers the two actuator lags.
        a_cmd = lookup(aref, s + vxs * 2.0 * drive_lag) + speed_gain * (lookup(vref, s) - vx)
        resist = (half_rho_cda * vx * vx + f_roll) / m
        # The driver (and ABS / traction control) asks for no more than the axles can give at
        # the current lateral acceleration (about r * vx): more would only slide the car.
        a_lat = abs(r * vx)
        a_cmd = max(table(lim_down, a_lat) - resist, min(table(lim_up, a_lat) - resist, a_cmd))
        # Lateral, cascaded. The lateral offset and its rate ask for a lateral acceleration,
        # i.e. a yaw rate on top of the path's; the wanted yaw rate is capped at what the tyres
        # can give, and steering tracks it through the steady-state yaw gain. Tracking the yaw
        # rate (not the offset directly) keeps the car out of the spin that a sliding rear
        # axle would otherwise start.
        ey_dot = vx * math.sin(ep) + vy * math.cos(ep)
        a_fb = -(wn * wn * ey + 2.0 * zeta * wn * ey_dot)
        r_cap = a_max_cmd / vxs
        r_des = max(-r_cap, min(r_cap, lookup(kap, s) * vx + a_fb / vxs))
        d_cmd = (lookup(dff, s + vxs * steer_lag)
                 + yaw_gain * (L + k_us * vxs * vxs) / vxs * (r_des - r))
        return max(-max_steer, min(max_steer, d_cmd)), a_cmd

    def rhs(y, d_cmd, a_cmd):
        s, ey, ep, vx, vy, r, dl, ax1, ax2 = y
        vxs = max(vx, 1.0)
        k = lookup(kap, s)
        resist = half_rho_cda * vx * vx + f_roll
        fx_total = m * ax2 + resist
        fzf = max(m * (g * b_cg - ax2 * h) / L, 1.0)
        fzr = max(m * (g * a_cg + ax2 * h) / L, 1.0)
        if fx_total > 0.0:
            fx_total = min(fx_total, power / vxs)
            fxf, fxr = fx_total, 0.0
        else:
            # Brake force split by the dynamic axle loads, with the rear held 30 % below its
            # share (as brake-force distribution does) so that the rear never locks first.
            fxr = REAR_BRAKE_SHARE * fx_total * fzr / (m * g)
            fxf = fx_total - fxr
        # Tyres: friction ellipse (longitudinal force first, up to 95 % of the grip), then the
        # magic formula with a load-degressive cornering stiffness on what is left.
        cap_f = front_grip * mu * fzf
        cap_r = mu * fzr
        fxf = max(-0.95 * cap_f, min(0.95 * cap_f, fxf))
        fxr = max(-0.95 * cap_r, min(0.95 * cap_r, fxr))
        peak_f = math.sqrt(cap_f * cap_f - fxf * fxf)
        peak_r = math.sqrt(cap_r * cap_r - fxr * fxr)
        kf = cf * fzf0 * math.sin(2.0 * math.atan(fzf / (kload * fzf0))) / norm
        kr = cr * fzr0 * math.sin(2.0 * math.atan(fzr / (kload * fzr0))) / norm
        alpha_f = dl - math.atan2(vy + a_cg * r, vxs)
        alpha_r = -math.atan2(vy - b_cg * r, vxs)
        fyf = peak_f * math.sin(shape * math.atan(kf / (shape * peak_f) * alpha_f))
        fyr = peak_r * math.sin(shape * math.atan(kr / (shape * peak_r) * alpha_r))
        cd, sd = math.cos(dl), math.sin(dl)
        ax_body = (fxf * cd - fyf * sd + fxr - resist) / m
        ay_body = (fxf * sd + fyf * cd + fyr) / m
        dr = (a_cg * (fyf * cd + fxf * sd) - b_cg * fyr) / iz
        ce, se = math.cos(ep), math.sin(ep)
        sdot = (vx * ce - vy * se) / (1.0 - k * ey)
        return ((sdot, vx * se + vy * ce, r - k * sdot, ax_body + r * vy, ay_body - r * vx, dr,
                 (d_cmd - dl) / steer_lag, (a_cmd - ax1) / drive_lag, (ax1 - ax2) / drive_lag),
                ax_body, ay_body)

    v0 = vref[0]
    y = (0.0, 0.0, 0.0, v0, 0.0, 0.0, dff[0], aref[0], aref[0])
    h_dt = sim_dt
    max_steps = int(10.0 * lap / max(min(vref), 1.0) / sim_dt) + 10
    rows = []
    for _ in range(max_steps):
        u = driver(y)
        k1, ax_b, ay_b = rhs(y, *u)
        rows.append(y + (ax_b, ay_b))
        if y[0] >= lap:
            break
        y2 = tuple(a + 0.5 * h_dt * b for a, b in zip(y, k1))
        k2 = rhs(y2, *u)[0]
        y3 = tuple(a + 0.5 * h_dt * b for a, b in zip(y, k2))
        k3 = rhs(y3, *u)[0]
        y4 = tuple(a + h_dt * b for a, b in zip(y, k3))
        k4 = rhs(y4, *u)[0]
        y = tuple(a + h_dt / 6.0 * (p + 2.0 * q + 2.0 * u + w)
                  for a, p, q, u, w in zip(y, k1, k2, k3, k4))
        if not all(math.isfinite(v) for v in y) or abs(y[1]) > 20.0:
            raise RuntimeError(f"lap simulation diverged at s = {y[0]:.1f} m (lateral offset {y[1]:.2f} m)")
    else:
        raise RuntimeError("lap simulation did not reach the finish line")
    arr = np.array(rows)
    s, ey, ep = arr[:, 0], arr[:, 1], arr[:, 2]
    centre = track.position(s)
    psi_path = track.heading(s) + np.where(s >= lap, 2.0 * math.pi, 0.0)
    normal = np.stack([-np.sin(psi_path), np.cos(psi_path)], axis=-1)
    position = centre + ey[:, None] * normal
    t = np.arange(len(arr)) * sim_dt
    return LapTrace(t=t, position=position, yaw=psi_path + ep, velocity=arr[:, 3:5],
                    yaw_rate=arr[:, 5], accel=arr[:, 9:11], s=s, lateral_error=ey, steer=arr[:, 6])


def quasi_static_attitude(accel, vehicle: VehicleParams = HATCHBACK) -> tuple[np.ndarray, np.ndarray]:
    """Body roll and pitch [rad] from the CoG acceleration in the vehicle frame.

    ``roll = -K_roll a_y / g`` (a right turn, ``a_y > 0``, rolls the body outwards to the left,
    ``roll < 0``) and ``pitch = K_pitch a_x / g`` (braking, ``a_x < 0``, dives the nose,
    ``pitch < 0``; accelerating squats it, ``pitch > 0``).

    Parameters
    ----------
    accel : ndarray, shape (n, 2)
        Longitudinal and lateral CoG acceleration in the vehicle frame [m/s^2].
    vehicle : VehicleParams
    """
    accel = np.asarray(accel, dtype=float)
    roll = -math.radians(vehicle.roll_gradient_deg_per_g) * accel[:, 1] / GRAVITY
    pitch = math.radians(vehicle.pitch_gradient_deg_per_g) * accel[:, 0] / GRAVITY
    return roll, pitch


def body_attitude(t, accel, vehicle: VehicleParams = HATCHBACK) -> tuple[np.ndarray, np.ndarray]:
    """Body roll and pitch [rad]: the quasi-static angles through the body's roll and pitch modes.

    Each angle obeys ``theta'' = w^2 (theta_qs - theta) - 2 zeta w theta'`` with the
    quasi-static angle of :func:`quasi_static_attitude` as input, so the steady state is the
    gradient's and the angle stays smooth (continuous second derivative) where the tyre,
    power or driver limits put kinks into the accelerations. Starts at rest on the first
    sample's quasi-static angle; the input is linearly interpolated between samples.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Uniform sample times [s].
    accel : ndarray, shape (n, 2)
        Longitudinal and lateral CoG acceleration in the vehicle frame [m/s^2].
    vehicle : VehicleParams
    """
    from scipy.signal import cont2discrete, lfilter, lfilter_zi

    t = np.asarray(t, dtype=float)
    dt = float((t[-1] - t[0]) / (t.size - 1))
    roll_qs, pitch_qs = quasi_static_attitude(accel, vehicle)
    out = []
    for target, freq in ((roll_qs, vehicle.roll_frequency), (pitch_qs, vehicle.pitch_frequency)):
        w = 2.0 * math.pi * freq
        # Exact for a piecewise-linear input (first-order hold), unit DC gain.
        num, den, _ = cont2discrete(([w * w], [1.0, 2.0 * vehicle.body_damping * w, w * w]), dt,
                                    method="foh")
        num = np.ravel(num)
        zi = lfilter_zi(num, den) * target[0]
        out.append(lfilter(num, den, target, zi=zi)[0])
    return out[0], out[1]

"""The full-lap scenario: a hatchback lapping a GP-class circuit (thesis section 6.1).

The thesis drove "a four-seater hatchback car with an electric motor" for one lap of the
Hockenheimring in IPG CarMaker and recorded the motion at the driver's eye point. Here:

1. the circuit is :func:`~motioncue.scenarios.track.gp_circuit` (about 4.50 km, clockwise,
   closed by construction);
2. the driver plans a friction-, traction- and power-limited speed profile and drives the
   single-track model of :mod:`motioncue.scenarios.vehicle` (RK4 at ``sim_dt``, 200 Hz by
   default) for one flying lap from the start line;
3. body roll and pitch follow from the roll and pitch gradients through the body's roll
   (1.5 Hz) and pitch (1.8 Hz) modes, damping ratio 0.7 (:func:`~.vehicle.body_attitude`);
4. the CoG trajectory and the attitude go through the virtual sensor
   (:func:`~motioncue.scenarios.sensor.eye_point_signals`), output every ``dt``.

Generation takes about 1.3 s of CPU time (one core; the RK4 loop is plain Python); results
are cached per parameter set (``functools.lru_cache``), so asking for the lap again is free.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, replace

import numpy as np

from .._validate import positive_float
from ..errors import ConfigError
from .scenario import Scenario
from .sensor import DEFAULT_EYE_OFFSET, eye_offset_tuple, sample_drive
from .track import gp_circuit
from .vehicle import HATCHBACK, body_attitude, check_drive, simulate_lap

__all__ = ["lap"]


def lap(*, dt: float = 0.01, mu: float = 1.0, grip: float = 0.96, sim_dt: float = 0.005,
        power_kw: float = 150.0, roll_gradient_deg_per_g: float = 4.0,
        pitch_gradient_deg_per_g: float = 1.5, eye_offset=DEFAULT_EYE_OFFSET) -> Scenario:
    """One flying lap of the built-in GP-class circuit in a compact hatchback.

    Parameters
    ----------
    dt : float
        Output sample time [s]; a multiple of ``sim_dt`` keeps outputs on simulated samples.
    mu : float
        Tyre-road friction coefficient [-], in [0.3, 1.5].
    grip : float
        Fraction of each axle's friction the driver plans to use [-], in [0.5, 1.0).
    sim_dt : float
        Fixed RK4 step of the vehicle model [s], in [0.001, 0.01].
    power_kw : float
        Motor power at the wheels [kW].
    roll_gradient_deg_per_g, pitch_gradient_deg_per_g : float
        Body roll per g of lateral and pitch per g of longitudinal acceleration [deg/g].
    eye_offset : tuple of 3 floats
        Eye point relative to the CoG in the vehicle frame [m].

    Returns
    -------
    Scenario
        ``position`` is the CoG on the ground (x north, y east), ``attitude`` the body's
        roll, pitch and continuous yaw; ``parameters`` holds the inputs, the vehicle
        parameters, the track length and the lap time.
    """
    dt = positive_float("lap.dt", dt, unit="s")
    sim_dt = positive_float("lap.sim_dt", sim_dt, unit="s")
    power = positive_float("lap.power_kw", power_kw, unit="kW")
    mu, grip, k_roll, k_pitch = check_drive("lap", mu, grip, roll_gradient_deg_per_g,
                                            pitch_gradient_deg_per_g, grip_min=0.5)
    eye = eye_offset_tuple(eye_offset, "lap.eye_offset")
    if not 1e-3 <= sim_dt <= 1e-2:
        raise ConfigError("lap.sim_dt", sim_dt, "a step in [0.001, 0.01] s")
    if not sim_dt <= dt <= 0.1:
        raise ConfigError("lap.dt", dt, f"a sample time in [sim_dt = {sim_dt:g}, 0.1] s")
    if not 20.0 <= power <= 1000.0:
        raise ConfigError("lap.power_kw", power_kw, "a power in [20, 1000] kW")
    return _lap_cached(dt, mu, grip, sim_dt, power, k_roll, k_pitch, eye)


@functools.lru_cache(maxsize=8)
def _lap_cached(dt, mu, grip, sim_dt, power_kw, k_roll, k_pitch, eye) -> Scenario:
    track = gp_circuit()
    vehicle = replace(HATCHBACK, power=power_kw * 1e3, roll_gradient_deg_per_g=k_roll,
                      pitch_gradient_deg_per_g=k_pitch)
    trace = simulate_lap(track, vehicle, mu=mu, grip=grip, sim_dt=sim_dt)
    roll, pitch = body_attitude(trace.t, trace.accel, vehicle)
    attitude = np.column_stack([roll, pitch, trace.yaw])
    t_out = np.arange(int(math.floor(trace.t[-1] / dt + 1e-9)) + 1) * dt
    f, omega, att_out, pos_out = sample_drive(trace.t, trace.position, attitude, eye, t_out)
    speed = np.interp(t_out, trace.t, np.hypot(trace.velocity[:, 0], trace.velocity[:, 1]))
    length = track.total_length
    params = dict(dt=dt, mu=mu, grip=grip, sim_dt=sim_dt, power_kw=power_kw,
                  roll_gradient_deg_per_g=k_roll, pitch_gradient_deg_per_g=k_pitch,
                  eye_offset=list(eye), track_length=length, lap_time=float(trace.t[-1]),
                  vehicle=asdict(vehicle),
                  corners=[dict(name=n, s_start=s0, s_end=s1) for n, s0, s1 in track.corner_names])
    text = (f"One flying lap of a {length / 1000:.2f} km clockwise GP-class circuit (straights, "
            f"clothoids and arcs, inspired by the Hockenheimring) in a {power_kw:g} kW compact "
            f"hatchback: single-track model with magic-formula tyres, friction-limited speed "
            f"profile (mu = {mu:g}, {grip:.0%} used), lap time {trace.t[-1]:.1f} s, top speed "
            f"{speed.max() * 3.6:.0f} km/h (thesis section 6.1).")
    return Scenario(name="lap", t=t_out, f=f, omega=omega, attitude=att_out, speed=speed,
                    position=pos_out, description=text, parameters=params)

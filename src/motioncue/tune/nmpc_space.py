"""The nonlinear MPC's search space: Table 2's weight groups per channel and the adaptive-weight
law's parameters (thesis eq. 44-45, Table 2).

The space names config fields by path (``weights.perceived_rate[0]``, ``adaptive.floor``), and
:func:`search_space` resolves every path against :class:`motioncue.cueing.nmpc.NMPCConfig`
when it is called, so a field renamed in the NMPC's config is reported as one line naming the
path and the fields that do exist, before any solver is built or any trial runs.

Also searched: the weight on the eye-point specific force itself and the time constant of
the tracking weights' decay along the horizon, both part of the default (``presets.py``).

Ranges: the weights span about two decades either side of Table 2's constants (log scale);
the adaptive law's neutral weights stay small and its limit weights large, as eq. 45 needs a
weight that grows from the neutral value towards the workspace limit.
"""

from __future__ import annotations

from ..cueing.search_space import Param, SearchSpace

__all__ = ["search_space", "PARAMS"]


def _axes(group: str, *idx: int) -> tuple[str, ...]:
    return tuple(f"weights.{group}[{i}]" for i in idx)


#: The NMPC's tunable parameters (validated against ``NMPCConfig`` by :func:`search_space`).
PARAMS = (
    # perceived specific force, per channel (Table 2: 2e-2 each)
    Param("perceived_force.surge", 2e-4, 2.0, log=True, targets=_axes("perceived_force", 0),
          doc="perceived specific-force weight, surge [1/(m/s^2)^2]"),
    Param("perceived_force.sway", 2e-4, 2.0, log=True, targets=_axes("perceived_force", 1),
          doc="perceived specific-force weight, sway [1/(m/s^2)^2]"),
    Param("perceived_force.heave", 2e-4, 2.0, log=True, targets=_axes("perceived_force", 2),
          doc="perceived specific-force weight, heave [1/(m/s^2)^2]"),
    # perceived angular velocity, per channel (Table 2: 10e-2 each)
    Param("perceived_rate.roll", 1e-3, 10.0, log=True, targets=_axes("perceived_rate", 0),
          doc="perceived angular-velocity weight, roll [1/(rad/s)^2]"),
    Param("perceived_rate.pitch", 1e-3, 10.0, log=True, targets=_axes("perceived_rate", 1),
          doc="perceived angular-velocity weight, pitch [1/(rad/s)^2]"),
    Param("perceived_rate.yaw", 1e-3, 10.0, log=True, targets=_axes("perceived_rate", 2),
          doc="perceived angular-velocity weight, yaw [1/(rad/s)^2]"),
    # the eye-point specific force itself, surge and sway (the default's 2e-2; Table 2 has none):
    # what keeps a slow offset from drifting where the otolith no longer sees it
    Param("specific_force.surge", 1e-4, 1.0, log=True, targets=_axes("specific_force", 0),
          doc="specific-force weight, surge [1/(m/s^2)^2]"),
    Param("specific_force.sway", 1e-4, 1.0, log=True, targets=_axes("specific_force", 1),
          doc="specific-force weight, sway [1/(m/s^2)^2]"),
    # how fast the tracking weights decay along the horizon (the default's 0.5 s)
    Param("tracking_decay", 0.1, 5.0, log=True, targets=("weights.tracking_decay",),
          doc="time constant of the tracking weights' decay along the horizon [s]"),
    # the sustained tilt: its weight (0 in the default, log range from small to dominant) and
    # the time constant of its low-pass
    Param("sustained_tilt.roll", 1e-2, 1e2, log=True, targets=("weights.sustained_tilt[0]",),
          doc="weight on roll minus the sustained tilt's roll [1/rad^2]"),
    Param("sustained_tilt.pitch", 1e-2, 1e2, log=True, targets=("weights.sustained_tilt[1]",),
          doc="weight on pitch minus the sustained tilt's pitch [1/rad^2]"),
    Param("sustained_tilt_time", 0.2, 5.0, log=True, targets=("weights.sustained_tilt_time",),
          doc="time constant of the sustained tilt's low-pass [s]"),
    # hexapod inclination and its rate, rotational and tilt parts (Table 2: 1e-3 each)
    Param("rot_rate", 1e-5, 1e-1, log=True, targets=("weights.rot_rate",),
          doc="rotational inclination-rate weight [1/(rad/s)^2]"),
    Param("rot_angle", 1e-5, 1e-1, log=True, targets=("weights.rot_angle",),
          doc="rotational inclination weight [1/rad^2]"),
    Param("tilt_rate", 1e-5, 1e-1, log=True, targets=("weights.tilt_rate",),
          doc="tilt-coordination rate weight [1/(rad/s)^2]"),
    Param("tilt_angle", 1e-5, 1e-1, log=True, targets=("weights.tilt_angle",),
          doc="tilt-coordination angle weight [1/rad^2]"),
    Param("legs", 1e-5, 1e-1, log=True, targets=("weights.legs",),
          doc="actuator displacement weight [1/m^2]"),
    # adaptive weights of platform position and velocity (eq. 45)
    Param("adaptive.position_neutral", 1e-5, 1e-1, log=True, targets=("adaptive.position_neutral",),
          doc="position weight at the neutral point [1/m^2]"),
    Param("adaptive.position_limit", 0.05, 20.0, log=True, targets=("adaptive.position_limit",),
          doc="position weight at the workspace limit [1/m^2]"),
    Param("adaptive.velocity_neutral", 1e-5, 1e-1, log=True, targets=("adaptive.velocity_neutral",),
          doc="velocity weight at the neutral point [1/(m/s)^2]"),
    Param("adaptive.velocity_limit", 0.02, 10.0, log=True, targets=("adaptive.velocity_limit",),
          doc="velocity weight at the workspace limit [1/(m/s)^2]"),
    # their factor per axis (1 each: the thesis)
    Param("adaptive.axis_factor.surge", 0.01, 1.0, log=True, targets=("adaptive.axis_factor[0]",),
          doc="factor on the position and velocity weights along x [-]"),
    Param("adaptive.axis_factor.sway", 0.01, 1.0, log=True, targets=("adaptive.axis_factor[1]",),
          doc="factor on the position and velocity weights along y [-]"),
)


def search_space(config=None) -> SearchSpace:
    """The NMPC's :class:`SearchSpace`, its paths checked against ``config`` (default: the
    config of ``make("nmpc")``'s default weights); a path that names no field raises ConfigError."""
    if config is None:
        from ..cueing.builders import nmpc_adaptive, nmpc_weights
        from ..cueing.nmpc import NMPCConfig

        config = NMPCConfig(weights=nmpc_weights("tuned"), adaptive=nmpc_adaptive("tuned"))
    space = SearchSpace("nmpc", PARAMS)
    space.validate(config)
    return space

"""Named parameter sets for the washout filters, with where their numbers come from.

Pure data: :func:`parameters` returns the keyword arguments of a config (per-mode parameters
as plain dicts), and the config classes build themselves from it, ``ClassicalConfig.preset(
"davsi", gain=0.8)``, ``OptimalConfig.preset(...)``, ``AdaptiveConfig.preset(...)`` (keyword
overrides replace fields). This module imports no filter, so the filters may import it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

from ...errors import ConfigError

__all__ = ["CLASSICAL_PRESETS", "OPTIMAL_PRESETS", "ADAPTIVE_PRESETS", "DAVSI_GAINS", "parameters",
           "build"]


#: Gains of the "davsi" presets: just below what tune() finds on the built-in "lap" (the binding
#: scenario for all three) with K = 0.5 and a 5 mm margin (classical 0.561, optimal 0.323,
#: adaptive 0.508 at gain 1), so that every built-in scenario fits open loop.
DAVSI_GAINS = {"classical": 0.55, "optimal": 0.31, "adaptive": 0.49}


def _classical_sets() -> dict[str, dict[str, Any]]:
    return {
        # Nahon & Reid style: translational high-pass w_n = 2.5 rad/s with damping 1, the tilt
        # low-pass at w_lp = 2 w_n (Nahon & Reid's recommendation, thesis eq. B.12) with
        # damping 1, and the rotational high-pass at 2.5 rad/s. These figures are the
        # constants of the public re-implementation github.com/shoarai/washout
        # (sample_washout/sample_washout.go: breakFrequencyForHighPass = 2.5 "wn",
        # breakFrequencyForLowPass = 2 * wn, dampingRatio = 1), which follows Nahon & Reid's
        # classical algorithm; the original tables of Reid & Nahon (1985, UTIAS Report 296/307)
        # could not be consulted here. That code uses a 2nd-order translational high-pass and a
        # 1st-order rotational one; the first-order washout w_w = 1 rad/s of eq. B.8 and the
        # rotational damping 1 are our choices. Tilt-rate limits: thesis Table 1 (Reid).
        "reid_nahon": dict(
            hp_frequency=(2.5, 2.5, 2.5), hp_damping=(1.0, 1.0, 1.0),
            washout_frequency=(1.0, 1.0, 1.0),
            rot_frequency=(2.5, 2.5, 2.5), rot_damping=(1.0, 1.0, 1.0),
            lp_frequency=None, lp_damping=(1.0, 1.0),
        ),
        # Chosen by us for the "davsi" platform (docs/platforms.md) with the thesis' scaling K = 0.5,
        # by running motioncue.cueing.washout.tuning.tune() on the built-in scenarios: break
        # frequencies a little above "reid_nahon" in heave, a faster rotational washout and a
        # 12 deg tilt bound leave room for the onset cues on DAVSi's +-0.5 m stroke. The gain
        # is the largest that keeps every leg of every built-in scenario inside
        # [leg_min + 5 mm, leg_max - 5 mm] open loop (the lap binds; see GAINS below); tune()
        # raises it for a single gentler scenario (about 2.8 on "slalom").
        "davsi": dict(
            hp_frequency=(2.5, 2.5, 3.0), hp_damping=(1.0, 1.0, 1.0),
            washout_frequency=(1.0, 1.0, 1.0),
            rot_frequency=(1.5, 1.5, 1.5), rot_damping=(1.0, 1.0, 1.0),
            lp_frequency=None, lp_damping=(1.0, 1.0),
            max_tilt=(math.radians(12.0), math.radians(12.0)),
            gain=DAVSI_GAINS["classical"],
        ),
    }


def _optimal_sets() -> dict[str, dict[str, Any]]:
    W = dict  # the fields of optimal.OptimalModeWeights

    # Structure after Sivan et al. (1982) and Telban & Cardullo (2005, NASA/CR-2005-213747):
    # errors of the perceived specific force and angular velocity, platform position /
    # velocity / angle and the inputs weighted, the car motion as first-order filtered noise.
    # Telban & Cardullo's numerical weights could not be consulted here (the stored copies
    # searched did not include their tables), so the numbers are ours, tuned on DAVSi with
    # K = 0.5: a 1 m/s^2 (scaled) surge step moves P0 by 0.25 m at most and tilts to within
    # 3 % of asin(f/g) with a peak tilt rate near the 3.6 deg/s threshold; the low
    # specific-force break frequency (0.01 rad/s) tells the design that car accelerations are
    # sustained, so it cues them by tilt rather than expecting them to vanish.
    tilt_mode = W(q_specific_force=10.0, q_angular_velocity=1000.0, r_position=1.0,
                  r_velocity=1.0, r_angle=0.0, r_acceleration=0.01, r_angular_velocity=10.0,
                  noise_translational=0.01, noise_rotational=1.0)
    return {
        "davsi": dict(
            pitch_surge=tilt_mode,
            roll_sway=tilt_mode,
            heave=W(q_specific_force=10.0, q_angular_velocity=0.0, r_position=0.3,
                    r_velocity=0.3, r_angle=0.0, r_acceleration=0.01, r_angular_velocity=1.0,
                    noise_translational=0.01, noise_rotational=1.0),
            yaw=W(q_specific_force=0.0, q_angular_velocity=10.0, r_position=1.0, r_velocity=0.0,
                  r_angle=3.0, r_acceleration=1.0, r_angular_velocity=1.0,
                  noise_translational=1.0, noise_rotational=0.5),
            gain=DAVSI_GAINS["optimal"],
        ),
    }


def _adaptive_sets() -> dict[str, dict[str, Any]]:
    M = dict  # the fields of adaptive.AdaptiveModeParams

    # Structure: Parrish, Dieudonne & Martin (1975) coordinated adaptive washout as described
    # by Reid & Nahon (1985) and the thesis (B.3): a 2nd-order translational filter with an
    # adaptive gain lambda, an adaptive rotational gain delta, steepest descent with a return
    # term towards the nominal values. The numbers are ours, tuned on DAVSi with K = 0.5
    # (the published coefficient tables could not be consulted here); the bounds keep both
    # gains in [0, 1]: the filter may cue less than the scaled input, never more.
    common = dict(lambda_0=1.0, lambda_min=0.0, lambda_max=1.0,
                  delta_0=1.0, delta_min=0.0, delta_max=1.0)
    tilt = M(hp_frequency=2.5, hp_damping=1.0, rot_washout=0.5, tilt_bandwidth=1.0,
             q_specific_force=1.0, q_angular_velocity=10.0, q_velocity=1.0, q_position=20.0,
             q_angle=1.0, k_lambda=5.0, k_lambda_return=0.1, k_delta=1.0, k_delta_return=0.1,
             **common)
    return {
        "davsi": dict(
            pitch_surge=tilt,
            roll_sway=tilt,
            heave=M(hp_frequency=2.0, hp_damping=1.0, rot_washout=0.5, tilt_bandwidth=1.0,
                    q_specific_force=1.0, q_angular_velocity=0.0, q_velocity=1.0,
                    q_position=5.0, q_angle=0.0, k_lambda=1.0, k_lambda_return=0.1,
                    k_delta=0.0, k_delta_return=0.0, **common),
            yaw=M(hp_frequency=1.0, hp_damping=1.0, rot_washout=1.0, tilt_bandwidth=1.0,
                  q_specific_force=0.0, q_angular_velocity=1.0, q_velocity=0.0,
                  q_position=0.0, q_angle=5.0, k_lambda=0.0, k_lambda_return=0.0,
                  k_delta=1.0, k_delta_return=0.1, **common),
            gain=DAVSI_GAINS["adaptive"],
        ),
    }


CLASSICAL_PRESETS = ("reid_nahon", "davsi")
OPTIMAL_PRESETS = ("davsi",)
ADAPTIVE_PRESETS = ("davsi",)


_SETS = {"ClassicalConfig": _classical_sets, "OptimalConfig": _optimal_sets,
         "AdaptiveConfig": _adaptive_sets}


def parameters(kind: str, name: str) -> dict[str, Any]:
    """Keyword arguments of the config ``kind`` ("ClassicalConfig", "OptimalConfig" or
    "AdaptiveConfig") for the preset ``name``; per-mode parameters are dicts of their fields.

    Raises
    ------
    ConfigError
        For an unknown ``kind`` or preset ``name`` (the message lists the allowed ones).
    """
    if kind not in _SETS:
        raise ConfigError("preset kind", kind, "one of " + ", ".join(repr(k) for k in _SETS))
    sets = _SETS[kind]()
    if name not in sets:
        raise ConfigError(f"{kind}.preset", name, "one of " + ", ".join(repr(n) for n in sets))
    return copy.deepcopy(sets[name])


def build(cls, name: str, overrides: dict, mode_class=None, modes=()):
    """``cls(**parameters(cls.__name__, name))`` with ``overrides``: what every filter's
    ``Config.preset(name, **overrides)`` does. Per-mode entries (``modes``), stored as dicts,
    become ``mode_class`` instances first; an override replaces a whole field."""
    params = parameters(cls.__name__, name)
    for key in modes:
        if isinstance(params.get(key), dict):
            params[key] = mode_class(**params[key])
    params.update(overrides)
    return cls(**params)


def replace(config, **changes):
    """``dataclasses.replace`` that re-runs the config's validation."""
    return dataclasses.replace(config, **changes)

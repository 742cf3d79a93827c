"""``StewartPlatform``: a thin class over the pure kinematics and workspace functions."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np

from .._validate import choice
from ..errors import ConfigError, ConvergenceError
from . import kinematics, workspace
from .geometry import PerformanceReference, PlatformGeometry, PlatformLimits
from .io import read_platform_file, write_platform_file

__all__ = ["StewartPlatform", "PRESETS", "load_platform"]

#: Built-in platforms: name -> platform file in ``motioncue/data``.
PRESETS = {"davsi": "davsi.toml", "home150": "home150.toml", "lab400": "lab400.toml"}


class StewartPlatform:
    """A 6-6 Stewart platform: inverse / forward kinematics, Jacobians and workspace.

    Poses are ``(x, y, z, roll, pitch, yaw)`` of P0 relative to neutral in IF [m, rad], shape
    ``(..., 6)``; every method is vectorised over leading axes. Twists are ``(v, omega)`` in IF
    [m/s, rad/s]; pose rates are time derivatives of the pose (Euler-angle rates).

    Parameters
    ----------
    geometry : PlatformGeometry
        Joints, neutral P0, leg limits and eye point.
    reference : PerformanceReference, optional
        Datasheet single-axis figures for comparison (davsi: thesis Table 3).

    Examples
    --------
    >>> import numpy as np
    >>> p = StewartPlatform.preset("davsi")
    >>> bool(np.allclose(p.leg_lengths(np.zeros(6)), 1.582, atol=1e-3))
    True
    >>> pose = np.array([0.1, 0.0, 0.0, 0.0, 0.05, 0.0])
    >>> bool(np.allclose(p.forward_kinematics(p.leg_lengths(pose)), pose, atol=1e-9))
    True
    """

    def __init__(self, geometry: PlatformGeometry, reference: PerformanceReference | None = None):
        if not isinstance(geometry, PlatformGeometry):
            raise ConfigError("geometry", geometry, "a PlatformGeometry")
        if reference is not None and not isinstance(reference, PerformanceReference):
            raise ConfigError("reference", reference, "a PerformanceReference or None")
        self._geometry = geometry
        self._reference = reference
        self._limits = PlatformLimits.from_geometry(geometry, reference)
        g = geometry
        self._args = (g.base_joints, g.platform_joints, g.p0_neutral)
        self._det_sign = float(np.sign(np.linalg.det(self.jacobian(np.zeros(6)))))
        self._last_fk: np.ndarray | None = None
        self._excursions: workspace.ExcursionTable | None = None

    # -- construction -----------------------------------------------------------------------

    @classmethod
    def preset(cls, name: str) -> StewartPlatform:
        """A built-in platform; ``"davsi"`` is the layout fitted to the thesis' Table 3."""
        choice("name", name, PRESETS)
        path = resources.files("motioncue").joinpath("data", PRESETS[name])
        with resources.as_file(path) as file:
            return cls.from_file(file)

    @classmethod
    def from_file(cls, path: str | Path) -> StewartPlatform:
        """Load a TOML / YAML platform file (format: :mod:`motioncue.platform.io`)."""
        geometry, reference = read_platform_file(path)
        return cls(geometry, reference)

    def to_file(self, path: str | Path) -> Path:
        """Write the platform to a TOML / YAML file (explicit ``[joints]`` form)."""
        return write_platform_file(path, self._geometry, self._reference)

    def __repr__(self) -> str:
        return f"StewartPlatform({self._geometry.name!r})"

    # -- properties -------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """Platform name."""
        return self._geometry.name

    @property
    def geometry(self) -> PlatformGeometry:
        """The platform's :class:`PlatformGeometry`."""
        return self._geometry

    @property
    def limits(self) -> PlatformLimits:
        """Leg range, leg speed / acceleration limits and the reference figures."""
        return self._limits

    @property
    def neutral_legs(self) -> np.ndarray:
        """Leg lengths at the neutral pose, shape (6,) [m]."""
        return self._geometry.neutral_legs

    @property
    def neutral_pose(self) -> np.ndarray:
        """The neutral pose, zeros (6,)."""
        return np.zeros(6)

    # -- inverse kinematics -----------------------------------------------------------------

    def leg_vectors(self, pose) -> np.ndarray:
        """Leg vectors base joint -> platform joint in IF (eq. 25), shape (..., 6, 3) [m]."""
        return kinematics.leg_vectors(*self._args, pose)

    def leg_lengths(self, pose) -> np.ndarray:
        """Leg lengths (eq. 26), shape (..., 6) [m]."""
        return kinematics.leg_lengths(*self._args, pose)

    def leg_units(self, pose) -> np.ndarray:
        """Unit leg vectors (eq. 27), shape (..., 6, 3)."""
        return kinematics.leg_units(*self._args, pose)

    def jacobian(self, pose, wrt: Literal["twist", "pose"] = "twist") -> np.ndarray:
        """Leg-rate Jacobian, shape (..., 6, 6).

        ``wrt="twist"``: rows ``[n_i^T, ((R a_i) x n_i)^T]``, ``l_dot = J @ (v, omega)`` (A.13).
        ``wrt="pose"``: ``d(l)/d(pose) = J_twist @ blockdiag(I, E(angles))``.
        """
        choice("wrt", wrt, ("twist", "pose"))
        if wrt == "twist":
            return kinematics.jacobian_twist(*self._args, pose)
        return kinematics.jacobian_pose(*self._args, pose)

    def leg_velocities(self, pose, twist) -> np.ndarray:
        """Leg rates [m/s] for a twist ``(v, omega)`` in IF [m/s, rad/s]."""
        return kinematics.leg_velocities(*self._args, pose, twist)

    def leg_rates(self, pose, pose_rate) -> np.ndarray:
        """Leg rates [m/s] for a pose rate [m/s, rad/s] (Euler-angle rates)."""
        return kinematics.leg_rates(*self._args, pose, pose_rate)

    def leg_accelerations(self, pose, pose_rate, pose_accel) -> np.ndarray:
        """Exact leg accelerations [m/s^2] (see :func:`kinematics.leg_accelerations`)."""
        return kinematics.leg_accelerations(*self._args, pose, pose_rate, pose_accel)

    def leg_motion(self, pose, pose_rate, pose_accel):
        """Leg lengths [m], rates [m/s] and accelerations [m/s^2] at once
        (:func:`kinematics.leg_motion`)."""
        return kinematics.leg_motion(*self._args, pose, pose_rate, pose_accel)

    def pose_motion_from_leg_motion(self, pose, leg_rates, leg_accels):
        """Pose rate [m/s, rad/s] and acceleration [m/s^2, rad/s^2] that give ``leg_rates``
        and ``leg_accels`` at ``pose`` (:func:`kinematics.pose_motion_from_leg_motion`)."""
        return kinematics.pose_motion_from_leg_motion(*self._args, pose, leg_rates, leg_accels)

    def pose_rate_from_leg_rates(self, pose, leg_rates) -> np.ndarray:
        """Pose rate [m/s, rad/s] that gives ``leg_rates`` [m/s] at ``pose``."""
        return kinematics.pose_rate_from_leg_rates(*self._args, pose, leg_rates)

    def pose_accel_from_leg_accels(self, pose, pose_rate, leg_accels) -> np.ndarray:
        """Pose acceleration [m/s^2, rad/s^2] that gives ``leg_accels`` [m/s^2]."""
        return kinematics.pose_accel_from_leg_accels(*self._args, pose, pose_rate, leg_accels)

    def leg_lengths_expr(self, pose):
        """Leg lengths as a CasADi (6, 1) expression of a CasADi pose (or numpy, as above)."""
        return kinematics.leg_lengths_expr(*self._args, pose)

    def leg_rates_expr(self, pose, pose_rate):
        """Leg rates as a CasADi (6, 1) expression of a CasADi pose and pose rate."""
        return kinematics.leg_rates_expr(*self._args, pose, pose_rate)

    def eye_position(self, pose) -> np.ndarray:
        """Eye point in IF at ``pose``, shape (..., 3) [m]."""
        from ..frames import rotation_matrix

        pose = np.asarray(pose, dtype=float)
        R = rotation_matrix(pose[..., 3:6])
        return (self._geometry.p0_neutral + pose[..., 0:3]
                + np.einsum("...ij,j->...i", R, self._geometry.eye_point))

    # -- forward kinematics -----------------------------------------------------------------

    def forward_kinematics(self, lengths, guess=None, tol: float = 1e-12,
                           max_iter: int = 50) -> np.ndarray:
        """Pose [m, rad] with the given leg lengths [m], by Newton-Raphson (eq. A.14-A.15).

        ``guess=None`` starts from this platform's last forward-kinematics solution (the
        emulator calls this every sample, so that is a few iterations away) or neutral; if
        that start fails to converge, neutral is tried once before giving up.

        Raises
        ------
        WorkspaceError
            A length is outside ``[leg_min, leg_max]`` (names the leg and value).
        ConvergenceError
            No convergence, a singular Jacobian, or another assembly mode (residual and
            iterations in the message). A pose is never returned unless
            ``max|leg_lengths(pose) - lengths| <= tol``.
        """
        g = self._geometry
        kw = dict(leg_min=g.leg_min, leg_max=g.leg_max, tol=tol, max_iter=max_iter,
                  det_sign=self._det_sign)
        if guess is not None:
            pose, _ = kinematics.forward_kinematics(*self._args, lengths, guess=guess, **kw)
        elif self._last_fk is None:
            pose, _ = kinematics.forward_kinematics(*self._args, lengths, **kw)
        else:
            try:
                pose, _ = kinematics.forward_kinematics(*self._args, lengths,
                                                        guess=self._last_fk, **kw)
            except ConvergenceError:
                pose, _ = kinematics.forward_kinematics(*self._args, lengths, **kw)
        self._last_fk = pose
        return pose.copy()

    def forward_kinematics_batch(self, lengths, guess=None, tol: float = 1e-12,
                                 max_iter: int = 50) -> np.ndarray:
        """Vectorised forward kinematics for lengths (n, 6) [m]; guess (n, 6), (6,) or neutral.

        Does not touch the single-pose warm start.
        """
        g = self._geometry
        poses, _ = kinematics.forward_kinematics_batch(
            *self._args, lengths, leg_min=g.leg_min, leg_max=g.leg_max, guess=guess, tol=tol,
            max_iter=max_iter, det_sign=self._det_sign)
        return poses

    def clear_fk_guess(self) -> None:
        """Forget the last forward-kinematics solution (the next default guess is neutral)."""
        self._last_fk = None

    # -- workspace --------------------------------------------------------------------------

    def excursions(self) -> workspace.ExcursionTable:
        """Single-axis excursions from the geometry (computed once, then cached)."""
        if self._excursions is None:
            self._excursions = workspace.single_axis_excursions(self._geometry)
        return self._excursions

    def is_reachable(self, pose, margin: float = 0.0) -> np.ndarray:
        """Whether all legs lie in ``[leg_min + margin, leg_max - margin]``, shape (...)."""
        return workspace.is_reachable(self._geometry, pose, margin)

    def check_reachable(self, pose, margin: float = 0.0) -> None:
        """Raise :class:`~motioncue.errors.WorkspaceError` naming the first leg out of range."""
        workspace.check_reachable(self._geometry, pose, margin)


#: File name endings of platform files (anything else is read as a preset name).
PLATFORM_FILE_SUFFIXES = (".toml", ".yaml", ".yml")


def load_platform(spec: str | Path, field: str = "platform") -> StewartPlatform:
    """A platform by preset name (:data:`PRESETS`) or from a TOML/YAML platform file.

    The one reader of a user's platform choice, used by the CLI (``field="--platform"``), the
    server and ``motioncue tune``, so all of them accept and refuse the same things.

    Parameters
    ----------
    spec : str or Path
        A preset name, or the path of a platform file (``.toml``, ``.yaml``, ``.yml``, or any
        existing file).
    field : str
        The name of the setting or flag, used in the error message.

    Raises
    ------
    ConfigError
        ``field`` and ``spec`` for an unknown preset or a missing file; a bad field of an
        existing file is named with the file.
    """
    allowed = ("a preset name (" + ", ".join(PRESETS) + ") or the path of a TOML/YAML "
               "platform file")
    if not isinstance(spec, (str, Path)) or not str(spec):
        raise ConfigError(field, spec, allowed)
    path = Path(spec)
    if path.exists():
        if not path.is_file():
            raise ConfigError(field, str(spec), allowed + " (it is a directory)")
        return StewartPlatform.from_file(path)
    if str(spec) in PRESETS:
        return StewartPlatform.preset(str(spec))
    if path.suffix.lower() in PLATFORM_FILE_SUFFIXES:
        raise ConfigError(field, str(spec), allowed + " (no such file)")
    raise ConfigError(field, str(spec), allowed)

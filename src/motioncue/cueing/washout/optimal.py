"""Optimal washout filter (thesis B.2; Sivan et al. 1982, Telban & Cardullo 2005).

Per decoupled mode (pitch-surge, roll-sway, heave, yaw) a linear-quadratic problem is set up
and solved once with the algebraic Riccati equation; what runs per sample is the resulting
linear filter ``W(s)`` from the vehicle motion to the simulator motion (eq. B.39-B.40),
discretised for the controller rate (:class:`motioncue.lti.DiscreteLTI`).

The model of one pitch-surge (roll-sway) mode, in the thesis' notation:

* simulator input ``u = (a, w)``: P0 acceleration [m/s^2] and pitch (roll) rate [rad/s];
* simulator states (eq. B.30-B.31) ``x_i = (p, v, theta)``: position, velocity, angle;
* vestibular error states (eq. B.28-B.29) ``x_e = x_s - x_r``: the otolith and canal states of
  the simulator occupant minus those of the driver in the car. The simulator's otolith is
  driven by ``a + sigma g theta`` (the tilt-augmented otolith, eq. B.21-B.23, ``sigma = +1``
  for pitch-surge: ``f_x = g sin(theta)``, ``sigma = -1`` for roll-sway:
  ``f_y = -g cos(theta) sin(phi)``, small angles); the driver's otolith by the car's specific
  force ``f`` (which already contains the car's own tilt), the canals by ``w`` and ``w_v``;
* the car motion ``u_A = (f, w_v)`` as first-order filtered white noise (eq. B.32-B.33), break
  frequencies ``beta``: ``u_A' = -beta u_A + beta n``;
* cost (eq. B.36) ``J = int e' Q e + x_i' R_d x_i + u' R u dt`` with ``e`` the perceived
  specific-force and angular-velocity error. ``e`` has a feed-through of ``u``, so the LQ
  problem has a cross term ``N = C' Q D``: ``scipy.linalg.solve_continuous_are(A, B, Qx, Ru, s=N)``
  with ``Ru = R + D' Q D``; ``K = Ru^-1 (B' P + N')`` (eq. B.37).

Heave has no angle and no canal (``x_i = (p, v)``), yaw only the canal and the angle.
Vestibular models: :func:`motioncue.vestibular.canal` / :func:`~motioncue.vestibular.otolith`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ... import frames
from ..._validate import choice, positive_float, signal_pair
from ...errors import ConfigError, InputDataError
from ...lti import DiscreteLTI, Method
from ...protocol import CueingInput, PlatformCommand, PlatformState
from .blocks import bind, check_sampling

__all__ = ["OptimalModeWeights", "OptimalConfig", "ModeDesign", "design_mode", "design",
           "MODES", "OptimalWashout", "are_residual"]

_G = frames.GRAVITY

#: The decoupled modes: translational axis (or None), rotational axis (or None), tilt sign.
MODES: dict[str, tuple[int | None, int | None, float]] = {
    "pitch_surge": (0, 1, +1.0),
    "roll_sway": (1, 0, -1.0),
    "heave": (2, None, 0.0),
    "yaw": (None, 2, 0.0),
}
_ROT_NAMES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class OptimalModeWeights:
    """Weights and input model of one mode (eq. B.33, B.36). Unused fields of a mode (the
    rotational ones for heave, the translational ones for yaw) are ignored but validated."""

    q_specific_force: float
    """Weight on the perceived specific-force error [1/(m/s^2)^2], >= 0."""
    q_angular_velocity: float
    """Weight on the perceived angular-velocity error [1/(rad/s)^2], >= 0."""
    r_position: float
    """Weight on the platform position [1/m^2], > 0 for modes with translation (washout)."""
    r_velocity: float
    """Weight on the platform velocity [1/(m/s)^2], >= 0."""
    r_angle: float
    """Weight on the platform angle [1/rad^2], >= 0 (> 0 for yaw, which has no otolith)."""
    r_acceleration: float
    """Weight on the P0 acceleration input [1/(m/s^2)^2], > 0."""
    r_angular_velocity: float
    """Weight on the angular-velocity input [1/(rad/s)^2], > 0."""
    noise_translational: float
    """Break frequency of the specific-force input model [rad/s], > 0."""
    noise_rotational: float
    """Break frequency of the angular-velocity input model [rad/s], > 0."""

    def __post_init__(self):
        own = "OptimalModeWeights"
        for name in ("q_specific_force", "q_angular_velocity", "r_position", "r_velocity",
                     "r_angle"):
            object.__setattr__(self, name, positive_float(f"{own}.{name}", getattr(self, name),
                                                          allow_zero=True))
        for name in ("r_acceleration", "r_angular_velocity"):
            object.__setattr__(self, name, positive_float(f"{own}.{name}", getattr(self, name)))
        for name in ("noise_translational", "noise_rotational"):
            object.__setattr__(self, name, positive_float(f"{own}.{name}", getattr(self, name),
                                                          unit="rad/s"))


@dataclass(frozen=True)
class OptimalConfig:
    """Parameters of :class:`OptimalWashout`. Presets: :meth:`preset` (``"telban"``, ``"davsi"``)."""

    pitch_surge: OptimalModeWeights
    """Surge translation with pitch (x force cued by pitch)."""
    roll_sway: OptimalModeWeights
    """Sway translation with roll (y force cued by roll)."""
    heave: OptimalModeWeights
    """Heave translation."""
    yaw: OptimalModeWeights
    """Yaw rotation."""
    vestibular: str = "telban"
    """Vestibular parameter set for :func:`motioncue.vestibular.canal` / ``otolith``."""
    gain: float = 1.0
    """Input gain on all modes [-] (what :func:`motioncue.cueing.washout.tuning.tune` sets), on top of
    the upstream scaling K; the filter is linear, so the motion scales with it."""
    dt: float = 0.01
    """Sample time [s]."""
    method: Method = "tustin"
    """Discretisation of W(s)."""
    name: str = "optimal"
    """Name used in results."""

    def __post_init__(self):
        own = "OptimalConfig"
        for mode in MODES:
            if not isinstance(getattr(self, mode), OptimalModeWeights):
                raise ConfigError(f"{own}.{mode}", getattr(self, mode), "an OptimalModeWeights")
        from ...vestibular import PARAMETER_SETS

        choice(f"{own}.vestibular", self.vestibular, PARAMETER_SETS)
        object.__setattr__(self, "gain", positive_float(f"{own}.gain", self.gain, allow_zero=True))
        check_sampling(self, own)

    @classmethod
    def preset(cls, name: str = "davsi", **overrides) -> "OptimalConfig":
        """A named parameter set (see :mod:`motioncue.cueing.washout.presets`), fields overridable."""
        from .presets import build

        return build(cls, name, overrides, OptimalModeWeights, MODES)


# --------------------------------------------------------------------------- design (pure)


@dataclass(frozen=True)
class ModeDesign:
    """The LQ problem of one mode, its Riccati solution and the filter W(s)."""

    mode: str
    """Mode name (a key of :data:`MODES`)."""
    A: np.ndarray
    """State matrix of ``X = (x_e, x_i, u_A)``."""
    B: np.ndarray
    """Input matrix of ``u``."""
    Q: np.ndarray
    """State weight ``C' Q_e C + S' R_d S``."""
    R: np.ndarray
    """Input weight ``R + D' Q_e D`` (positive definite)."""
    N: np.ndarray
    """Cross weight ``C' Q_e D``."""
    P: np.ndarray
    """Stabilising solution of the Riccati equation."""
    K: np.ndarray
    """Optimal gain, ``u = -K X``."""
    W: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    """``(A_w, B_w, C_w, D_w)`` of W(s): input ``u_A``, outputs :attr:`outputs`."""
    outputs: tuple[str, ...]
    """Names of W's outputs: ``p, v, a`` (translation) and/or ``angle, rate`` (rotation)."""
    inputs: tuple[str, ...]
    """Names of W's inputs: ``f`` and/or ``w`` (car specific force, angular velocity)."""
    states: tuple[str, ...] = field(default=())
    """Names of the states of ``X``."""


def are_residual(design: ModeDesign) -> float:
    """Relative residual of the Riccati equation of ``design`` (Frobenius norms)."""
    A, B, Q, R, N, P = design.A, design.B, design.Q, design.R, design.N, design.P
    PB_N = P @ B + N
    res = A.T @ P + P @ A - PB_N @ np.linalg.solve(R, PB_N.T) + Q
    scale = np.linalg.norm(Q) + 2 * np.linalg.norm(A.T @ P) + np.linalg.norm(
        PB_N @ np.linalg.solve(R, PB_N.T))
    return float(np.linalg.norm(res) / max(scale, 1e-300))


def _pbh_fails(A, M, *, controllability: bool, tol: float = 1e-9):
    """Eigenvalues with Re >= 0 at which the PBH rank test of (A, M) fails.

    ``controllability=True`` tests ``rank [A - l I, M] = n`` (stabilisability of (A, M)),
    otherwise ``rank [A - l I; M] = n`` (detectability of (M, A)).
    """
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A):
        if lam.real < -tol:
            continue
        shifted = A - lam * np.eye(n)
        test = np.hstack([shifted, M]) if controllability else np.vstack([shifted, M])
        s = np.linalg.svd(test, compute_uv=False)
        if np.sum(s > tol * max(1.0, s[0])) < n:
            bad.append(lam)
    return bad


def design_mode(mode: str, weights: OptimalModeWeights, otolith=None, canal=None,
                g: float = _G) -> ModeDesign:
    """Set up and solve the LQ problem of one mode; return the design with W(s).

    Parameters
    ----------
    mode : {"pitch_surge", "roll_sway", "heave", "yaw"}
        Which decoupled mode.
    weights : OptimalModeWeights
        Cost weights and input model.
    otolith, canal : LTIModel
        One-axis models with ``.A, .B, .C, .D`` (:func:`motioncue.vestibular.otolith`,
        :func:`~motioncue.vestibular.canal`); a mode without translation (rotation) ignores
        ``otolith`` (``canal``).
    g : float
        Gravity [m/s^2].

    Raises
    ------
    ConfigError
        If the weights leave an unstable or marginal mode uncontrollable or unobservable in the
        cost (no stabilising Riccati solution), or the solver fails.
    """
    choice("mode", mode, MODES)
    trans_axis, rot_axis, sigma = MODES[mode]
    has_t, has_r = trans_axis is not None, rot_axis is not None
    w = weights
    blocks = []  # (A, B, C, D) of the organs in the error state
    if has_t:
        blocks.append(tuple(np.atleast_2d(np.asarray(m, float))
                            for m in (otolith.A, otolith.B, otolith.C, otolith.D)))
    if has_r:
        blocks.append(tuple(np.atleast_2d(np.asarray(m, float))
                            for m in (canal.A, canal.B, canal.C, canal.D)))
    n_o = blocks[0][0].shape[0] if has_t else 0
    n_c = blocks[-1][0].shape[0] if has_r else 0
    n_e = n_o + n_c
    # simulator states x_i and inputs u, car inputs u_A
    x_names = (["p", "v"] if has_t else []) + (["angle"] if has_r else [])
    u_names = (["a"] if has_t else []) + (["rate"] if has_r else [])
    n_i, n_u = len(x_names), len(u_names)
    n = n_e + n_i + n_u  # the car model has one noise state per input
    ii = n_e + np.arange(n_i)
    ia = n_e + n_i + np.arange(n_u)
    A = np.zeros((n, n))
    B = np.zeros((n, n_u))
    Ce = np.zeros((n_u, n))  # one perceived error per organ (= per input)
    De = np.zeros((n_u, n_u))
    row = 0
    k_u = 0
    if has_t:
        Ao, Bo, Co, Do = blocks[0]
        so = slice(0, n_o)
        A[so, so] = Ao
        A[so, ia[0]] = -Bo[:, 0]  # car specific force drives the driver's otolith
        B[so, 0] = Bo[:, 0]
        Ce[0, so] = Co[0]
        Ce[0, ia[0]] = -Do[0, 0]
        De[0, 0] = Do[0, 0]
        p, v = ii[0], ii[1]
        A[p, v] = 1.0
        B[v, 0] = 1.0
        if has_r:  # tilt: the otolith of the simulator feels sigma g theta
            th = ii[2]
            A[so, th] = sigma * g * Bo[:, 0]
            Ce[0, th] = sigma * g * Do[0, 0]
        row, k_u = 1, 1
    if has_r:
        Ac, Bc, Cc, Dc = blocks[-1]
        sc = slice(n_o, n_o + n_c)
        A[sc, sc] = Ac
        A[sc, ia[k_u]] = -Bc[:, 0]
        B[sc, k_u] = Bc[:, 0]
        Ce[row, sc] = Cc[0]
        Ce[row, ia[k_u]] = -Dc[0, 0]
        De[row, k_u] = Dc[0, 0]
        th = ii[-1]
        B[th, k_u] = 1.0
    beta = ([w.noise_translational] if has_t else []) + ([w.noise_rotational] if has_r else [])
    A[ia, ia] = -np.array(beta)

    q_e = np.diag(([w.q_specific_force] if has_t else []) + ([w.q_angular_velocity] if has_r else []))
    r_d = np.diag(([w.r_position, w.r_velocity] if has_t else []) + ([w.r_angle] if has_r else []))
    r_u = np.diag(([w.r_acceleration] if has_t else []) + ([w.r_angular_velocity] if has_r else []))
    S = np.zeros((n_i, n))
    S[np.arange(n_i), ii] = 1.0
    Qx = Ce.T @ q_e @ Ce + S.T @ r_d @ S
    N = Ce.T @ q_e @ De
    Ru = r_u + De.T @ q_e @ De
    Qx = 0.5 * (Qx + Qx.T)

    states = tuple([f"otolith{i}" for i in range(n_o)] + [f"canal{i}" for i in range(n_c)]
                   + x_names + [f"car_{u}" for u in (["f"] if has_t else []) + (["w"] if has_r else [])])
    label = f"OptimalConfig.{mode}"
    # existence of a stabilising solution: (A, B) stabilisable and, with the cross term folded
    # into the state weight, (A - B Ru^-1 N', Q - N Ru^-1 N') detectable
    uncontrollable = _pbh_fails(A, B, controllability=True)
    if uncontrollable:
        raise ConfigError(label, weights, "weights for which the Riccati equation has a "
                          f"stabilising solution; modes {np.round(uncontrollable, 6)} are not "
                          "stabilisable")
    A_t = A - B @ np.linalg.solve(Ru, N.T)
    Q_t = Qx - N @ np.linalg.solve(Ru, N.T)
    Q_t = 0.5 * (Q_t + Q_t.T)
    evals, evecs = np.linalg.eigh(Q_t)
    if evals.min() < -1e-9 * max(1.0, evals.max()):
        raise ConfigError(label, weights, "weights giving a positive semi-definite cost")
    root = evecs @ np.diag(np.sqrt(np.clip(evals, 0.0, None))) @ evecs.T
    unobservable = _pbh_fails(A_t, root, controllability=False)
    if unobservable:
        hint = ("give r_position > 0 (the platform position must be penalised to wash out)"
                if has_t else "give r_angle > 0 (yaw has no otolith to hold the angle)")
        raise ConfigError(label, weights, "weights for which the Riccati equation has a "
                          f"stabilising solution: modes {np.round(unobservable, 6)} are not "
                          f"seen by the cost; {hint}")
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Qx, Ru, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(label, weights, f"weights the Riccati solver accepts ({exc})") from None
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(Ru, B.T @ P + N.T)
    closed = np.linalg.eigvals(A - B @ K)
    if not np.all(np.isfinite(P)) or closed.real.max() >= 0:
        raise ConfigError(label, weights, "weights giving a stabilising Riccati solution "
                          f"(closed-loop eigenvalue {closed.real.max():.3g} >= 0)")
    if np.linalg.eigvalsh(P).min() < -1e-8 * max(1.0, np.abs(P).max()):
        raise ConfigError(label, weights, "weights giving a positive semi-definite Riccati "
                          "solution")

    # W(s), eq. B.38-B.40: the car motion u_A becomes an input, the controller state is (x_e, x_i)
    iz = np.arange(n_e + n_i)
    Kz, Ka = K[:, iz], K[:, ia]
    Aw = A[np.ix_(iz, iz)] - B[iz] @ Kz
    Bw = A[np.ix_(iz, ia)] - B[iz] @ Ka
    rows_c, rows_d, outs = [], [], []
    sel = np.zeros((n_i, n_e + n_i))
    sel[np.arange(n_i), n_e + np.arange(n_i)] = 1.0
    if has_t:
        rows_c += [sel[0], sel[1], -Kz[0]]
        rows_d += [np.zeros(n_u), np.zeros(n_u), -Ka[0]]
        outs += ["p", "v", "a"]
    if has_r:
        rows_c += [sel[-1], -Kz[-1]]
        rows_d += [np.zeros(n_u), -Ka[-1]]
        outs += ["angle", "rate"]
    Cw, Dw = np.vstack(rows_c), np.vstack(rows_d)
    inputs = tuple((["f"] if has_t else []) + (["w"] if has_r else []))
    return ModeDesign(mode=mode, A=A, B=B, Q=Qx, R=Ru, N=N, P=P, K=K, W=(Aw, Bw, Cw, Dw),
                      outputs=tuple(outs), inputs=inputs, states=states)


def design(config: OptimalConfig) -> dict[str, ModeDesign]:
    """The four mode designs of ``config`` with its vestibular parameter set."""
    from ... import vestibular

    oto = vestibular.otolith(config.vestibular)
    out = {}
    for mode, (_, rot_axis, _) in MODES.items():
        can = vestibular.canal(config.vestibular, _ROT_NAMES[rot_axis]) if rot_axis is not None else None
        out[mode] = design_mode(mode, getattr(config, mode), oto, can)
    return out


# --------------------------------------------------------------------------- the MCA


class OptimalWashout:
    """Optimal washout MCA: the four W(s) of :func:`design_mode` run as one discrete filter.

    Parameters
    ----------
    config : OptimalConfig, optional
        Weights; default ``OptimalConfig.preset("davsi")``.
    platform : StewartPlatform, optional
        The platform it was fitted to (``make`` sets it; :class:`~motioncue.protocol.PlatformBound`).

    Notes
    -----
    Inputs per mode: the car's non-gravity specific force (``f_x``, ``f_y``, ``f_z + g``) and
    angular velocity of the eye point, scaled upstream, times ``config.gain``. The design is
    linear (small angles), so the mode angles are the Euler angles and the mode rates their
    rates; the angular accelerations are backward differences of the rates.
    """

    def __init__(self, config: OptimalConfig | None = None, platform=None):
        c = bind(self, config, OptimalConfig, platform)
        self.designs = design(c)
        blocks = [self.designs[m].W for m in MODES]
        A = scipy.linalg.block_diag(*[b[0] for b in blocks])
        B = scipy.linalg.block_diag(*[b[1] for b in blocks])
        C = scipy.linalg.block_diag(*[b[2] for b in blocks])
        D = scipy.linalg.block_diag(*[b[3] for b in blocks])
        # inputs (f_x, w_pitch | f_y, w_roll | f_z + g | w_yaw); outputs, per mode in order:
        # pitch_surge (p, v, a, angle, rate), roll_sway (same), heave (p, v, a), yaw (angle, rate)
        self._filter = DiscreteLTI.from_continuous(A, B, C, D, c.dt, c.method,
                                                   name="optimal washout W")
        self._in_f = np.array([0, 1, 2])  # where (f_x, f_y, f_z) go in the input vector
        self._rate = np.zeros(3)
        self._last = {}

    def reset(self, state: PlatformState | None = None) -> None:
        """Clear the filter (it starts from neutral)."""
        self._filter.reset()
        self._rate = np.zeros(3)
        self._last = {}

    def step(self, inp: CueingInput, state: PlatformState | None = None) -> PlatformCommand:
        """Advance one sample."""
        f = np.asarray(inp.f, dtype=float).reshape(3)
        w = np.asarray(inp.omega, dtype=float).reshape(3)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
            raise InputDataError("CueingInput.f/omega", "is not finite", value=(f, w))
        k = self.config.gain
        u = k * np.array([f[0], w[1], f[1], w[0], f[2] + _G, w[2]])
        y = self._filter.step(u)
        # y: ps (p v a th w) 0-4, rs (p v a th w) 5-9, heave (p v a) 10-12, yaw (th w) 13-14
        pose = np.array([y[0], y[5], y[10], y[8], y[3], y[13]])
        rate = np.array([y[9], y[4], y[14]])
        acc_rot = (rate - self._rate) / self.dt
        self._rate = rate
        self._last = {"rate_roll": float(rate[0]), "rate_pitch": float(rate[1]),
                      "rate_yaw": float(rate[2]), "gain": float(k)}
        return PlatformCommand(pose=pose,
                               pose_rate=np.array([y[1], y[6], y[11], *rate]),
                               pose_accel=np.array([y[2], y[7], y[12], *acc_rot]))

    def simulate(self, f, omega):
        """Poses, rates and accelerations (n, 6 each) for input arrays ``f``, ``omega`` (n, 3).

        The same numbers as ``n`` calls of :meth:`step` (to rounding), from the current state,
        which is left where those calls would leave it.
        """
        f, omega = signal_pair(f, omega)
        k = self.config.gain
        U = k * np.column_stack([f[:, 0], omega[:, 1], f[:, 1], omega[:, 0], f[:, 2] + _G,
                                 omega[:, 2]])
        y = self._filter.simulate(U)
        pose = y[:, [0, 5, 10, 8, 3, 13]]
        rate = y[:, [9, 4, 14]]
        previous = np.vstack([self._rate[None, :], rate[:-1]])
        acc_rot = (rate - previous) / self.dt
        if len(rate):
            self._rate = rate[-1].copy()
            self._last = {"rate_roll": float(rate[-1, 0]), "rate_pitch": float(rate[-1, 1]),
                          "rate_yaw": float(rate[-1, 2]), "gain": float(k)}
        return (pose, np.column_stack([y[:, [1, 6, 11]], rate]),
                np.column_stack([y[:, [2, 7, 12]], acc_rot]))

    def diagnostics(self) -> dict[str, float]:
        """Angular rates of the last step [rad/s] and the input gain."""
        return dict(self._last)


# --------------------------------------------------------------------------- tuning


def search_space():
    """What ``motioncue tune --mca optimal`` searches (:class:`motioncue.tune.SearchSpace`).

    The gain and, shared by the two tilt modes (pitch-surge and roll-sway), the weights that
    trade tracking against platform excursion, on log scales around the "davsi" preset; the
    heave mode's position weight on its own. The builder's per-drive gain fit is off.
    """
    from ..search_space import mode_washout_space

    return mode_washout_space("optimal", (0.05, 1.2), tilt=(
        ("q_specific_force", 0.1, 1000.0,
         "perceived specific-force error weight, tilt modes [1/(m/s^2)^2]"),
        ("q_angular_velocity", 1.0, 1e5,
         "perceived angular-velocity error weight, tilt modes [1/(rad/s)^2]"),
        ("r_position", 0.01, 100.0, "platform position weight, tilt modes [1/m^2]"),
        ("r_velocity", 0.01, 100.0, "platform velocity weight, tilt modes [1/(m/s)^2]"),
    ), heave=(
        ("r_position", 0.01, 100.0, "platform position weight, heave [1/m^2]"),
    ))

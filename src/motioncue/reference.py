"""Reference generation (thesis section 4.3 and 6.1): scaling, perceived reference, prediction.

From the vehicle's specific force and angular velocity at the driver's eye point (vehicle
frame) this module makes what every MCA tracks:

1. **scaling** of the non-gravity part (eq. B.3), ``f_s = K (f - f_rest) + f_rest`` with
   ``f_rest = (0, 0, -g)``, and ``omega_s = K_rot omega`` (default ``K = K_rot = 0.5``, the
   thesis' choice);
2. the **perceived reference**: the physical vestibular model (otoliths on the deviation from
   upright 1 g, canals on the angular velocity) applied to the scaled and to the unscaled
   signals; both are kept, the unscaled one for the indicators against the real car;
3. **prediction** over an MCA's horizon behind one interface, :class:`Prediction`:
   ``"constant"`` holds the current sample over the horizon (the thesis' default, section
   4.3), ``"known"`` reads the true future of the scenario (the thesis' "Known", E.1.3) and
   ``"trend"`` continues the current sample's recent trend for a short while (causal, like
   "constant"; the thesis' section 6 proposes a prediction strategy against the MPCs' delay).

Offline, :func:`build_reference` computes everything for a whole scenario at once; online (the
server), :class:`ReferenceGenerator` gives the same numbers one sample at a time.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from . import vestibular
from ._validate import choice, finite_float, positive_float
from .errors import ConfigError
from .frames import GRAVITY, upright_specific_force
from .protocol import Preview

__all__ = [
    "ReferenceConfig",
    "Reference",
    "scale_signals",
    "build_reference",
    "ReferenceGenerator",
    "Prediction",
    "ConstantPrediction",
    "KnownPrediction",
    "TrendPrediction",
    "trend_extrapolate",
    "prediction",
    "PREDICTIONS",
]

PredictionName = Literal["constant", "known", "trend"]
PREDICTIONS: tuple[str, ...] = ("constant", "known", "trend")


@dataclass(frozen=True)
class ReferenceConfig:
    """How the reference is made.

    Attributes
    ----------
    scale : float
        Gain K on the non-gravity specific force (eq. B.3) [-]; 0.5 in the thesis.
    rotation_scale : float or None
        Gain on the angular velocity [-]; None uses ``scale`` (uniform scaling, B.1.1).
    vestibular : str
        Vestibular parameter set ("telban", "reid", "ormsby").
    method : {"tustin", "zoh"}
        Discretisation of the vestibular model.
    prediction : {"constant", "known", "trend"}
        Prediction strategy over the MCA's horizon.
    trend_time : float
        ``"trend"``: how long the current trend is believed [s] (:class:`TrendPrediction`).
    trend_window : float
        ``"trend"``: the span of the backward difference that measures the trend [s].
    g : float
        Gravity [m/s^2].
    """

    scale: float = 0.5
    rotation_scale: float | None = None
    vestibular: str = "telban"
    method: Literal["tustin", "zoh"] = "tustin"
    prediction: PredictionName = "constant"
    trend_time: float = 0.5
    trend_window: float = 0.05
    g: float = GRAVITY

    def __post_init__(self):
        # every number is stored as the float it was checked as (a "0.5" from a file is 0.5)
        def keep(name, value):
            object.__setattr__(self, name, value)

        keep("scale", finite_float("reference.scale", self.scale))
        if not 0.0 <= self.scale <= 2.0:
            raise ConfigError("reference.scale", self.scale, "a gain between 0 and 2")
        if self.rotation_scale is not None:
            keep("rotation_scale", finite_float("reference.rotation_scale", self.rotation_scale))
            if not 0.0 <= self.rotation_scale <= 2.0:
                raise ConfigError("reference.rotation_scale", self.rotation_scale, "a gain between 0 and 2")
        choice("reference.vestibular", self.vestibular, ("telban", "reid", "ormsby"))
        choice("reference.method", self.method, ("tustin", "zoh"))
        choice("reference.prediction", self.prediction, PREDICTIONS)
        for name in ("trend_time", "trend_window"):
            keep(name, positive_float(f"reference.{name}", getattr(self, name), unit="s"))
        keep("g", positive_float("reference.g", self.g, unit="m/s^2"))

    @property
    def k_rot(self) -> float:
        return self.scale if self.rotation_scale is None else self.rotation_scale

    def vestibular_model(self, dt: float) -> vestibular.VestibularModel:
        """The physical vestibular model that makes perceived signals at sample time ``dt``."""
        return vestibular.VestibularModel(self.vestibular, dt=dt, method=self.method, g=self.g)


def scale_signals(f, omega, scale: float, rotation_scale: float | None = None, g: float = GRAVITY):
    """Scale the non-gravity part of ``f`` and the angular velocity (eq. B.3).

    Parameters
    ----------
    f : array_like, shape (..., 3)
        Specific force including gravity [m/s^2].
    omega : array_like, shape (..., 3)
        Angular velocity [rad/s].
    scale, rotation_scale : float
        Gains K and K_rot (None: K_rot = K).

    Returns
    -------
    f_s, omega_s : ndarray
    """
    rest = upright_specific_force(g)
    k_rot = scale if rotation_scale is None else rotation_scale
    f = np.asarray(f, dtype=float)
    return scale * (f - rest) + rest, k_rot * np.asarray(omega, dtype=float)


@dataclass(frozen=True)
class Reference:
    """The reference of a whole drive, sampled at the MCA's rate.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    f, omega : ndarray, shape (n, 3)
        Vehicle specific force [m/s^2] and angular velocity [rad/s] at the eye point (unscaled).
    f_scaled, omega_scaled : ndarray, shape (n, 3)
        After scaling.
    perceived : ndarray, shape (n, 6)
        What the driver of the real car perceives [m/s^2, rad/s].
    perceived_scaled : ndarray, shape (n, 6)
        The perceived reference the MCAs track.
    config : ReferenceConfig
    """

    t: np.ndarray
    f: np.ndarray
    omega: np.ndarray
    f_scaled: np.ndarray
    omega_scaled: np.ndarray
    perceived: np.ndarray
    perceived_scaled: np.ndarray
    config: ReferenceConfig

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    def __len__(self) -> int:
        return int(self.t.size)


def build_reference(scenario, config: ReferenceConfig | None = None, dt: float | None = None) -> Reference:
    """The reference for a scenario, resampled to ``dt`` if given (explicitly, never silently).

    Parameters
    ----------
    scenario : motioncue.scenarios.Scenario
        Vehicle motion at the eye point.
    config : ReferenceConfig, optional
    dt : float, optional
        Controller sample time [s]; the scenario is resampled when it differs from its own.
    """
    config = config or ReferenceConfig()
    if dt is not None:
        dt = positive_float("dt", dt, unit="s")
        if abs(dt - scenario.dt) > 1e-9 * dt:
            scenario = scenario.resample(dt)
    t = np.asarray(scenario.t, dtype=float)
    f = np.asarray(scenario.f, dtype=float)
    omega = np.asarray(scenario.omega, dtype=float)
    f_s, omega_s = scale_signals(f, omega, config.scale, config.rotation_scale, config.g)
    model = config.vestibular_model(scenario.dt)
    perceived = model.simulate(np.hstack([f, omega]))
    perceived_s = model.simulate(np.hstack([f_s, omega_s]))
    return Reference(t=t, f=f, omega=omega, f_scaled=f_s, omega_scaled=omega_s,
                     perceived=perceived, perceived_scaled=perceived_s, config=config)


class ReferenceGenerator:
    """Online reference, one sample at a time; the same numbers as :func:`build_reference`.

    Parameters
    ----------
    config : ReferenceConfig
    dt : float
        Sample time [s].
    """

    def __init__(self, config: ReferenceConfig, dt: float):
        self.config = config
        self.dt = positive_float("dt", dt, unit="s")
        self._model = config.vestibular_model(self.dt)
        self._strategy = prediction(config.prediction, config)
        # the samples a causal prediction looks back on: today's, and its window's start
        self._past: deque = deque(maxlen=getattr(self._strategy, "lookback", lambda dt: 0)(self.dt) + 1)

    def reset(self) -> None:
        self._model.reset()
        self._past.clear()

    def step(self, f, omega) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scaled specific force (3), scaled angular velocity (3) and perceived reference (6)."""
        f_s, omega_s = scale_signals(f, omega, self.config.scale, self.config.rotation_scale, self.config.g)
        perceived = self._model.step(np.concatenate([f_s, omega_s]))
        self._past.append((f_s, omega_s, perceived))
        return f_s, omega_s, perceived

    def preview(self, t: float, offsets) -> Preview:
        """The preview of the last :meth:`step` at the times ``t + offsets`` by the config's
        prediction: the same numbers as :class:`ConstantPrediction` or :class:`TrendPrediction`
        on :func:`build_reference`. ``"known"`` needs the future and is refused."""
        if not hasattr(self._strategy, "extend"):
            raise ConfigError("reference.prediction", self.config.prediction, "'constant' or 'trend' "
                              "(an online reference cannot read the future)")
        if not self._past:
            raise ConfigError("reference", "no sample yet", "step() before preview()")
        return self._strategy.extend(t, offsets, self._past[-1], self._past[0],
                                     (len(self._past) - 1) * self.dt)


class Prediction(Protocol):
    """A prediction strategy: the reference over an MCA's horizon at sample ``k``."""

    name: str

    def preview(self, reference: Reference, k: int, offsets: np.ndarray) -> Preview:
        """Preview at the times ``t[k] + offsets`` (offsets [s], ``offsets[0] == 0``)."""


class ConstantPrediction:
    """Hold the current sample over the whole horizon (thesis section 4.3, "Constant")."""

    name = "constant"

    def lookback(self, dt: float) -> int:
        """Past samples the preview needs beside today's: none."""
        return 0

    def extend(self, t: float, offsets, now, before, lag: float) -> Preview:
        """The preview at ``t + offsets`` from today's sample ``now`` = (f, omega, perceived)
        (``before`` and ``lag`` unused), offline and online (:class:`ReferenceGenerator`)."""
        offsets = np.asarray(offsets, dtype=float)
        m = offsets.size
        return Preview(t=t + offsets, f=np.broadcast_to(now[0], (m, 3)),
                       omega=np.broadcast_to(now[1], (m, 3)), perceived=np.broadcast_to(now[2], (m, 6)))

    def preview(self, reference: Reference, k: int, offsets: np.ndarray) -> Preview:
        return _from_samples(self, reference, k, offsets)


class KnownPrediction:
    """The true future of the scenario (thesis E.1.3, "Known"); the last sample is held past the end."""

    name = "known"

    def preview(self, reference: Reference, k: int, offsets: np.ndarray) -> Preview:
        times = reference.t[k] + np.asarray(offsets, dtype=float)
        pos = np.clip((times - reference.t[0]) / reference.dt, 0.0, len(reference) - 1.0)
        lo = np.floor(pos).astype(int)
        hi = np.minimum(lo + 1, len(reference) - 1)
        w = (pos - lo)[:, None]

        def at(a):
            return (1.0 - w) * a[lo] + w * a[hi]

        return Preview(t=times, f=at(reference.f_scaled), omega=at(reference.omega_scaled),
                       perceived=at(reference.perceived_scaled))


def trend_extrapolate(now, before, lag: float, offsets, time_constant: float) -> np.ndarray:
    """``now + slope * T (1 - exp(-tau / T))`` at the horizon offsets ``tau`` (M,): the current
    value (..., n) continued along the backward-difference slope ``(now - before) / lag``,
    which is believed for about ``T = time_constant`` seconds and then held (M, n). With
    ``lag == 0`` (the first sample) the value is held."""
    now = np.asarray(now, dtype=float)
    tau = np.asarray(offsets, dtype=float)
    if lag <= 0.0:
        return np.broadcast_to(now, (tau.size,) + now.shape).copy()
    slope = (now - np.asarray(before, dtype=float)) / lag
    reach = time_constant * -np.expm1(-tau / time_constant)
    return now + reach.reshape((-1,) + (1,) * now.ndim) * slope


class TrendPrediction:
    """Continue the current sample's recent trend over the horizon, for a while (``"trend"``).

    Causal, like :class:`ConstantPrediction`: the slope is the backward difference over the
    last ``window`` seconds, and the preview at ``tau`` seconds ahead is the current value plus
    that slope times ``T (1 - exp(-tau / T))`` (``T = time_constant``): the first samples
    follow the trend, the far ones hold the value it leads to, ``slope T`` beyond today's.
    The constant prediction is ``T -> 0``. A force that is rising is expected to rise a little
    further, one that is falling to fall: the MPC sees a slalom's reversal coming a few tenths
    of a second before it happens instead of after. The difference amplifies noise by about
    ``T / window`` (10 with the defaults), so a noisy recording wants a longer window.
    """

    name = "trend"

    def __init__(self, time_constant: float = ReferenceConfig.trend_time,
                 window: float = ReferenceConfig.trend_window):
        self.time_constant = positive_float("reference.trend_time", time_constant, unit="s")
        self.window = positive_float("reference.trend_window", window, unit="s")

    def lookback(self, dt: float) -> int:
        """Past samples the slope needs beside today's: the window, at least one sample."""
        return max(1, int(round(self.window / dt)))

    def extend(self, t: float, offsets, now, before, lag: float) -> Preview:
        """The preview at ``t + offsets`` from today's sample ``now`` and the one ``lag``
        seconds before, each (f, omega, perceived), offline and online."""
        offsets = np.asarray(offsets, dtype=float)
        f, omega, perceived = (trend_extrapolate(a, b, lag, offsets, self.time_constant)
                               for a, b in zip(now, before))
        return Preview(t=t + offsets, f=f, omega=omega, perceived=perceived)

    def preview(self, reference: Reference, k: int, offsets: np.ndarray) -> Preview:
        return _from_samples(self, reference, k, offsets)


def _from_samples(strategy, reference: Reference, k: int, offsets) -> Preview:
    """``strategy.extend`` on sample ``k`` of a whole-drive reference and the one its
    :meth:`lookback` reaches (clipped at the first sample, as online before the window fills)."""
    j = max(k - strategy.lookback(reference.dt), 0)

    def sample(i):
        return reference.f_scaled[i], reference.omega_scaled[i], reference.perceived_scaled[i]

    return strategy.extend(reference.t[k], offsets, sample(k), sample(j), (k - j) * reference.dt)


def prediction(name: str, config: ReferenceConfig | None = None) -> Prediction:
    """The prediction strategy called ``name`` ("constant", "known" or "trend"; the trend's
    time constant and window from ``config``, else their defaults)."""
    choice("prediction", name, PREDICTIONS)
    if name == "trend":
        config = config or ReferenceConfig()
        return TrendPrediction(config.trend_time, config.trend_window)
    return ConstantPrediction() if name == "constant" else KnownPrediction()

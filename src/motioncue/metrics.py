"""The thesis' performance indicators (section 5) and cue counts.

Tracking (per perceived channel, reference ``r`` and simulator signal ``x``):

* **RMSE** (eq. 47) ``sqrt(mean((r - x)^2))``, in the channel's unit;
* **CC**, the correlation coefficient (eq. 48-49); undefined (NaN, reported as "n/a") when
  either signal is constant, e.g. for an MCA that never moves;
* **ED**, the estimated delay: the shift of the reference, in seconds, that maximises CC
  (Bourke's definition, section 5.1); positive when the simulator lags the reference. Shifts
  up to :data:`DEFAULT_MAX_DELAY` (3 s) either way are searched; a value on the bound of the
  search window is flagged (``ed_at_bound``): the true maximum may lie beyond it;

Workspace: **IQR** of each leg length (75th minus 25th percentile) and their mean (section 5.2).

Cues, judged against the perception thresholds (table A.3):

* a **false cue** is a sample where the simulator's perceived signal is above threshold with the
  opposite sign of the vehicle's (the driver feels motion the wrong way);
* a **missing cue** is a sample where the vehicle's perceived signal is above threshold while
  the simulator's is below it (the driver should feel something and does not);
* a **spurious cue** is a sample where the simulator's perceived signal is above threshold
  while the vehicle's is below it (the driver feels motion the car does not have), whatever
  its sign: a false cue while the vehicle's signal is below threshold is also spurious.

"The vehicle's" signal is the reference the indicators are given: the scaled perceived
reference the MCA is asked to reproduce, in :meth:`SimulationResult.indicators`.

All three are reported as time [s] and as the number of separate episodes (runs of consecutive
samples).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "CHANNELS",
    "rmse",
    "correlation",
    "estimated_delay",
    "iqr",
    "false_cues",
    "missing_cues",
    "spurious_cues",
    "delay_bound",
    "DEFAULT_MAX_DELAY",
    "CueCount",
    "ChannelIndicators",
    "channel_indicators",
    "tracking_indicators",
    "workspace_indicators",
    "nyquist_amplitude",
    "NYQUIST_WINDOW",
]

#: Half-width of the window that :func:`estimated_delay` searches [s]. The classical
#: washout's surge delay on the built-in surge step is about 1.5 s, so the former 1 s window
#: cut it off; 3 s covers the delays of the MCAs on the built-in drives (measured up to 2.3 s,
#: heave on the lap) with room to spare.
DEFAULT_MAX_DELAY = 3.0

#: Perceived channels in order: specific force (x, y, z) [m/s^2], angular velocity (roll, pitch, yaw) [rad/s].
CHANNELS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def _pair(ref, x) -> tuple[np.ndarray, np.ndarray]:
    ref = np.asarray(ref, dtype=float)
    x = np.asarray(x, dtype=float)
    if ref.shape != x.shape:
        raise ValueError(f"reference and signal must have the same shape, got {ref.shape} and {x.shape}")
    return ref, x


def rmse(ref, x) -> float:
    """Root mean square error (eq. 47), in the signals' unit."""
    ref, x = _pair(ref, x)
    if ref.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean((ref - x) ** 2)))


def correlation(ref, x) -> float:
    """Correlation coefficient (eq. 48); NaN when either signal has no variance."""
    ref, x = _pair(ref, x)
    if ref.size < 2:
        return float("nan")
    dr, dx = ref - ref.mean(), x - x.mean()
    den = np.sqrt(np.sum(dr * dr) * np.sum(dx * dx))
    # relative guard: a signal that is constant up to rounding has no shape to correlate
    scale = max(np.max(np.abs(ref), initial=0.0), np.max(np.abs(x), initial=0.0), 1e-300)
    if den <= (1e-12 * scale) ** 2 * ref.size:
        return float("nan")
    return float(np.sum(dr * dx) / den)


def delay_bound(n: int, dt: float, max_delay: float = DEFAULT_MAX_DELAY) -> float:
    """The largest shift [s] :func:`estimated_delay` tries on ``n`` samples of ``dt`` seconds."""
    return max(int(min(round(max_delay / dt), n - 2)), 0) * dt


def estimated_delay(ref, x, dt: float, max_delay: float = DEFAULT_MAX_DELAY) -> float:
    """Shift [s] of the reference that maximises the correlation with ``x``.

    Shifts from ``-max_delay`` to ``+max_delay`` in steps of ``dt`` are tried on the overlapping
    part of the signals (at most ``n - 2`` samples, :func:`delay_bound`); a positive result
    means ``x`` lags ``ref``. NaN when no shift gives a defined correlation.
    """
    ref, x = _pair(ref, x)
    n = ref.size
    max_lag = max(int(min(round(max_delay / dt), n - 2)), 0)
    best, best_lag = -np.inf, None
    for lag in range(-max_lag, max_lag + 1):
        if lag >= 0:
            cc = correlation(ref[: n - lag], x[lag:])
        else:
            cc = correlation(ref[-lag:], x[: n + lag])
        # ties go to the smaller |lag|: visit order makes that explicit
        if np.isfinite(cc) and (cc > best + 1e-12 or (abs(cc - best) <= 1e-12 and abs(lag) < abs(best_lag))):
            best, best_lag = cc, lag
    return float("nan") if best_lag is None else best_lag * dt


def iqr(values, axis: int = 0) -> np.ndarray:
    """Interquartile range (75th - 25th percentile) along ``axis``."""
    q75, q25 = np.percentile(np.asarray(values, dtype=float), [75, 25], axis=axis)
    return q75 - q25


@dataclass(frozen=True)
class CueCount:
    """Samples and episodes of a cue error.

    Attributes
    ----------
    samples : int
        Number of samples.
    seconds : float
        Their duration [s].
    episodes : int
        Runs of consecutive samples.
    """

    samples: int
    seconds: float
    episodes: int


def _count(mask: np.ndarray, dt: float) -> CueCount:
    mask = np.asarray(mask, dtype=bool)
    starts = int(np.count_nonzero(mask[1:] & ~mask[:-1]) + (1 if mask.size and mask[0] else 0))
    n = int(np.count_nonzero(mask))
    return CueCount(samples=n, seconds=n * dt, episodes=starts)


def false_cues(ref, x, threshold: float, dt: float) -> CueCount:
    """Samples where ``x`` is above ``threshold`` with the opposite sign of ``ref``."""
    ref, x = _pair(ref, x)
    return _count((np.abs(x) > threshold) & (np.sign(x) == -np.sign(ref)) & (ref != 0), dt)


def missing_cues(ref, x, threshold: float, dt: float) -> CueCount:
    """Samples where ``ref`` is above ``threshold`` and ``x`` is not."""
    ref, x = _pair(ref, x)
    return _count((np.abs(ref) > threshold) & (np.abs(x) <= threshold), dt)


def spurious_cues(ref, x, threshold: float, dt: float) -> CueCount:
    """Samples where ``x`` is above ``threshold`` and ``ref`` is not."""
    ref, x = _pair(ref, x)
    return _count((np.abs(x) > threshold) & (np.abs(ref) <= threshold), dt)


@dataclass(frozen=True)
class ChannelIndicators:
    """Indicators of one perceived channel.

    Attributes
    ----------
    rmse : float
        [channel unit]
    cc : float
        Correlation coefficient, NaN if undefined.
    ed : float
        Estimated delay [s], NaN if undefined.
    rmse_above : float
        RMSE over the samples where the reference is above threshold [channel unit].
    cc_above : float
        CC over those samples.
    false : CueCount
    missing : CueCount
    spurious : CueCount
    ed_bound : float
        Half-width of the window ED was searched in [s].
    ed_at_bound : bool
        ED sits on the window's bound (the best shift may lie beyond it).
    rmse_still : float
        RMSE of standing still: the reference's own RMS, since a platform that does not move
        perceives nothing. An MCA whose ``rmse`` is above it cues the channel worse than no
        motion at all.
    """

    rmse: float
    cc: float
    ed: float
    rmse_above: float
    cc_above: float
    false: CueCount
    missing: CueCount
    spurious: CueCount
    ed_bound: float
    ed_at_bound: bool
    rmse_still: float

    def to_dict(self) -> dict:
        return asdict(self)


def channel_indicators(ref, x, dt: float, threshold: float,
                       max_delay: float = DEFAULT_MAX_DELAY) -> ChannelIndicators:
    """All tracking indicators of one channel."""
    ref, x = _pair(ref, x)
    above = np.abs(ref) > threshold
    ed = estimated_delay(ref, x, dt, max_delay)
    bound = delay_bound(ref.size, dt, max_delay)
    return ChannelIndicators(
        rmse=rmse(ref, x),
        cc=correlation(ref, x),
        ed=ed,
        rmse_above=rmse(ref[above], x[above]),
        cc_above=correlation(ref[above], x[above]),
        false=false_cues(ref, x, threshold, dt),
        missing=missing_cues(ref, x, threshold, dt),
        spurious=spurious_cues(ref, x, threshold, dt),
        ed_bound=bound,
        ed_at_bound=bool(np.isfinite(ed) and bound > 0 and abs(ed) >= bound - 0.5 * dt),
        rmse_still=rmse(ref, np.zeros_like(ref)),
    )


def tracking_indicators(reference, perceived, dt: float, thresholds,
                        max_delay: float = DEFAULT_MAX_DELAY) -> dict:
    """Indicators for the six perceived channels of (n, 6) arrays; keys are :data:`CHANNELS`."""
    reference = np.asarray(reference, dtype=float)
    perceived = np.asarray(perceived, dtype=float)
    thresholds = np.asarray(thresholds, dtype=float).reshape(len(CHANNELS))
    return {
        name: channel_indicators(reference[:, i], perceived[:, i], dt, thresholds[i], max_delay)
        for i, name in enumerate(CHANNELS)
    }


#: Samples over which :func:`nyquist_amplitude` averages the demodulated signal: a step in
#: the signal counts at most 1/8 of its height, an alternation that lasts 8 samples in full.
NYQUIST_WINDOW = 8


def nyquist_amplitude(x, window: int = NYQUIST_WINDOW) -> np.ndarray:
    """Peak amplitude of the part of ``x`` that changes sign every sample, per column.

    A controller that chatters at half the sample rate (a command that flips between two
    values) is felt as a vibration, and a leg servo takes it as acceleration it may not have.
    The signal is multiplied by ``(-1)^k`` (which moves the Nyquist band to zero frequency),
    averaged over ``window`` consecutive samples and the largest magnitude is returned:
    ``A`` for ``A * (-1)^k`` however long it lasts beyond the window, ``0`` for a constant,
    at most ``a / window`` for a step of height ``a``.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, k)
    window : int

    Returns
    -------
    ndarray, shape () or (k,)
        Zero where ``x`` is shorter than the window.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if n < window:
        return np.zeros(x.shape[1:])
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0).reshape((n,) + (1,) * (x.ndim - 1))
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), sign * x]), axis=0)
    return np.max(np.abs(c[window:] - c[:-window]), axis=0) / window


def workspace_indicators(legs, leg_min: float, leg_max: float, leg_rates=None,
                         dt: float | None = None) -> dict:
    """IQR per leg and its mean [m], the range used, the closest approach to each limit [m]
    and, given the leg rates [m/s] and the sample time [s], ``leg_chatter``: the largest
    :func:`nyquist_amplitude` of the legs' accelerations [m/s^2] (the rates' differences)."""
    legs = np.asarray(legs, dtype=float)
    q = iqr(legs, axis=0)
    extra = {}
    if leg_rates is not None and dt is not None:
        accel = np.diff(np.asarray(leg_rates, dtype=float), axis=0) / dt
        extra["leg_chatter"] = float(np.max(nyquist_amplitude(accel), initial=0.0))
    return {
        "iqr": q.tolist(),
        "iqr_mean": float(np.mean(q)),
        "min": legs.min(axis=0).tolist(),
        "max": legs.max(axis=0).tolist(),
        "margin_to_min": float(legs.min() - leg_min),
        "margin_to_max": float(leg_max - legs.max()),
        **extra,
    }

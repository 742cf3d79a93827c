"""Plain-text tables of indicators, for the terminal and the report."""

from __future__ import annotations

import math
from collections.abc import Mapping

from .metrics import CHANNELS

__all__ = ["format_number", "format_cell", "indicator_rows", "format_table", "display_scale",
           "ROTATIONAL", "COLUMNS"]

#: Columns of the indicator tables (``motioncue run``, the comparison's text table and its HTML
#: report): key in the indicators JSON, header, formatter kind.
COLUMNS = (
    ("rmse", "RMSE", "num"),
    ("cc", "CC", "cc"),
    ("ed", "ED [s]", "delay"),
    ("rmse_above", "RMSE>thr", "num"),
    ("cc_above", "CC>thr", "cc"),
    ("false", "false [s]", "cue"),
    ("spurious", "spurious [s]", "cue"),
    ("missing", "missing [s]", "cue"),
)

#: Channels whose RMSE is an angular velocity: shown in deg/s, as the figures plot them (the
#: indicators JSON stays in SI, rad/s).
ROTATIONAL = ("roll", "pitch", "yaw")
#: Indicator keys that carry the channel's unit (the others are [-] or [s]).
_IN_CHANNEL_UNIT = ("rmse", "rmse_above")


def display_scale(channel: str, key: str) -> float:
    """Factor from the SI indicator to the displayed one: rad/s -> deg/s for rotational RMSE."""
    return math.degrees(1.0) if channel in ROTATIONAL and key in _IN_CHANNEL_UNIT else 1.0


def _scaled(value, factor: float):
    if factor == 1.0 or isinstance(value, Mapping) or value is None:
        return value
    return value * factor


def format_number(value, kind: str = "num") -> str:
    """Text for one indicator value; undefined values (NaN, None) read ``n/a``."""
    if isinstance(value, Mapping):  # a CueCount dict
        value = value.get("seconds")
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if kind == "cc":
        return f"{value:.3f}"
    if kind in ("delay", "cue"):
        return f"{value:.2f}"
    return f"{value:.4f}"


def format_cell(track: Mapping, key: str, kind: str, channel: str | None = None) -> str:
    """Text of one indicator of a channel's ``track`` (rotational RMSE in deg/s when ``channel``
    is given, as the figures show it; ``n/a`` for a missing or undefined value); an ED on its
    search bound is marked ``>=`` (or ``<=``)."""
    value = track.get(key)
    if channel is not None:
        value = _scaled(value, display_scale(channel, key))
    text = format_number(value, kind)
    if key == "ed" and track.get("ed_at_bound") and text != "n/a":
        text = (">=" if track["ed"] > 0 else "<=") + text
    return text


def indicator_rows(indicators_by_mca: Mapping[str, Mapping]) -> list[list[str]]:
    """Rows ``[channel, mca, values...]`` for every channel and MCA."""
    rows = []
    for channel in CHANNELS:
        for mca, ind in indicators_by_mca.items():
            track = ind["tracking"][channel]
            rows.append([channel, mca] + [format_cell(track, key, kind, channel) for key, _, kind in COLUMNS])
    return rows


def align_rows(header: list[str], rows: list[list[str]]) -> list[str]:
    """Lines of an aligned table: the first two columns (channel, mca) left-aligned, the
    numbers right-aligned, a blank line between channels."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def line(cells):
        return "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))

    out = [line(header), line(["-" * w for w in widths])]
    previous = None
    for row in rows:
        if previous is not None and row[0] != previous:
            out.append("")
        out.append(line(row))
        previous = row[0]
    return out


def events_text(ind: Mapping) -> str:
    """The emulator's limit events of one run's indicators, ``"kind count, ..."`` or ``"none"``."""
    return ", ".join(f"{k} {v}" for k, v in sorted(ind.get("events", {}).items()) if v) or "none"


def workspace_line(mca: str, ind: Mapping) -> str:
    """One line on how ``mca`` used the platform: leg IQR, closest approach to a limit, leg
    chatter, compute time and the emulator's limit events."""
    ws, ct = ind["workspace"], ind["compute_time"]
    return (f"{mca}: mean leg IQR {ws['iqr_mean'] * 1000:.1f} mm, closest to limits "
            f"{min(ws['margin_to_min'], ws['margin_to_max']) * 1000:.1f} mm, leg chatter "
            f"{format_number(ws.get('leg_chatter'), 'delay')} m/s^2, compute p99 "
            f"{format_number(ct['p99_s'] * 1000, 'delay')} ms (Ts {ct['sample_time_s'] * 1000:g} ms), "
            f"limit events: {events_text(ind)}")


def format_table(indicators_by_mca: Mapping[str, Mapping]) -> str:
    """The tracking indicators of several MCAs as an aligned text table, plus workspace use."""
    header = ["channel", "mca"] + [h for _, h, _ in COLUMNS]
    out = align_rows(header, indicator_rows(indicators_by_mca))
    out.append("")
    out.append("units: RMSE in m/s^2 (surge, sway, heave) and deg/s (roll, pitch, yaw), as in the figures; "
               "'>thr' = samples where the reference is above the perception threshold")
    out += [workspace_line(mca, ind) for mca, ind in indicators_by_mca.items()]
    return "\n".join(out)

"""A self-contained HTML report of a :class:`~motioncue.compare.Comparison`.

The page embeds its figures as base64 PNGs and needs no server or network: it opens from disk
in any browser. Every number in its indicator table carries the exact JSON value in a
``data-value`` attribute next to the formatted text, so a test (or a reader's script) can check
that the page and ``comparison.json`` agree. A small inline script marks the ``<body>`` with the
number of figures that loaded (``data-figures-loaded``).
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

from . import plots
from ._json import dumps
from .compare import COLUMNS, format_cell
from .metrics import CHANNELS
from .tables import events_text, format_number

__all__ = ["write_report", "write_comparison"]

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
td.l, th.l { text-align: left; }
tr.best td.v { font-weight: bold; }
.holds { color: #17733a; } .fails { color: #b3261e; } .na { color: #777; }
img { max-width: 100%; border: 1px solid #eee; }
.evidence { font-size: 0.85em; color: #444; }
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = document.querySelectorAll('img.figure');
  var ok = 0;
  imgs.forEach(function (im) { if (im.complete && im.naturalWidth > 0) { ok += 1; } });
  document.body.setAttribute('data-figures-loaded', ok + '/' + imgs.length);
});
"""


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img class="figure" alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _value_attr(value) -> str:
    if isinstance(value, dict):
        value = value.get("seconds")
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "nan"
    return repr(float(value))


def _table(indicators: dict[str, dict], group: str, ratios: dict | None = None) -> str:
    ratios = ratios or {}
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in COLUMNS)
    if ratios:
        head += "<th>RMSE / oracle</th>"
    rows = [f'<table data-group="{group}"><tr><th class="l">channel</th><th class="l">MCA</th>{head}</tr>']
    for channel in CHANNELS:
        for mca, ind in indicators.items():
            track = ind["tracking"][channel]
            cells = "".join(
                f'<td class="v" data-mca="{mca}" data-channel="{channel}" data-key="{key}" '
                f'data-value="{_value_attr(track[key])}">{html.escape(format_cell(track, key, kind, channel))}</td>'
                for key, _, kind in COLUMNS)
            if ratios:
                r = ratios.get(mca, {}).get(channel)
                text = "-" if mca == "oracle" else ("n/a" if r is None else f"{r:.2f}")
                cells += (f'<td class="v" data-mca="{mca}" data-ratio="{channel}" '
                          f'data-value="{_value_attr(r)}">{text}</td>')
            rows.append(f'<tr><td class="l">{channel}</td><td class="l">{html.escape(mca)}</td>{cells}</tr>')
    rows.append("</table>")
    return "\n".join(rows)


def _fit_section(cfg: dict) -> str:
    fitted = cfg.get("fitted", {})
    if not fitted:
        return ""
    mode = cfg.get("fit", "none")
    fits = cfg.get("fits", {})
    others = [m for m, text in fitted.items() if m not in fits and "scored on" not in text
              and text != "nothing to fit" and not text.startswith("solved for this drive")]
    if fits:
        budget = sorted({r.get("budget") for r in fits.values()})
        lead = (f"Every MCA with a search space was tuned on this very drive (<code>--fit drive</code>, "
                f"{'/'.join(str(b) for b in budget)} trials each, trial 0 its preset), then scored on it: "
                "the comparison shows each MCA at its best on this drive, not what its presets do "
                "on a drive they were not fitted to.")
        if others:
            lead += (" Not fitted: " + ", ".join(html.escape(m) for m in others)
                     + "; the comparison favours the fitted ones.")
    elif any("scored on" in text for text in fitted.values()):
        lead = ("Some MCAs were fitted to this very drive, the others were not: the comparison "
                "favours the fitted ones.")
    else:
        lead = ("No MCA was fitted to this drive (presets only, <code>--fit none</code>); "
                "<code>--fit drive</code> tunes each on it.")
    items = "".join(f'<li data-mca="{html.escape(m)}"><b>{html.escape(m)}</b>: {html.escape(t)}</li>'
                    for m, t in fitted.items())
    return f'<h2>What each MCA was fitted to</h2><p data-fit="{html.escape(mode)}">{lead}</p><ul>{items}</ul>'


def _workspace_table(indicators: dict[str, dict]) -> str:
    rows = ['<table data-group="workspace"><tr><th class="l">MCA</th><th>mean leg IQR [mm]</th>'
            '<th>closest to a limit [mm]</th><th>leg chatter [m/s^2]</th><th>compute median [ms]</th><th>compute p99 [ms]</th>'
            '<th>overruns</th><th class="l">limit events</th></tr>']
    for mca, ind in indicators.items():
        ws, ct = ind["workspace"], ind["compute_time"]
        events = events_text(ind)
        rows.append(
            f'<tr><td class="l">{html.escape(mca)}</td>'
            f'<td data-mca="{mca}" data-key="iqr_mean" data-value="{ws["iqr_mean"]!r}">{ws["iqr_mean"] * 1000:.1f}</td>'
            f'<td>{min(ws["margin_to_min"], ws["margin_to_max"]) * 1000:.1f}</td>'
            f'<td data-mca="{mca}" data-key="leg_chatter">{format_number(ws.get("leg_chatter"), "delay")}</td>'
            f'<td>{ct["median_s"] * 1000:.3f}</td><td>{ct["p99_s"] * 1000:.3f}</td>'
            f'<td>{ct["overruns"]}</td><td class="l">{html.escape(events)}</td></tr>')
    rows.append("</table>")
    return "\n".join(rows)


def _findings(items: list[dict]) -> str:
    out = ["<ul>"]
    for f in items:
        holds = f.get("holds")
        cls, mark = ("holds", "holds") if holds else (("na", "not judged") if holds is None else ("fails", "does not hold"))
        score = f" ({html.escape(f['score'])})" if f.get("score") else ""
        out.append(f'<li><span class="{cls}"><b>{mark}</b></span>: {html.escape(f["finding"])}{score}'
                   f'<div class="evidence">{html.escape(f["evidence"])}</div></li>')
    out.append("</ul>")
    return "\n".join(out)


def write_report(comparison, out_dir) -> Path:
    """Write ``report.html`` (with figures embedded) and ``comparison.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    runs = list(comparison.results.values())
    figs = plots.plot_all(runs, fig_dir)
    extra = ""
    if comparison.known:
        kruns = list(comparison.known.values())
        for r in kruns:
            r.metadata.setdefault("mca", {})["name"] = f"{r.metadata['mca']['name']}+known"
        kfig = plots.plot_perceived([*runs[:1], *kruns], fig_dir / "perceived_known.png", channels=("surge", "sway"))
        extra = ("<h2>Prediction strategy</h2><p>The MPCs with the <code>known</code> prediction "
                 "(the true future of the drive over their horizon) against the first MCA.</p>"
                 + _img(kfig, "perceived with known prediction") + _table(comparison.indicators["known"], "known"))
    ind = comparison.indicators["mcas"]
    cfg = comparison.config
    body = f"""
<h1>motioncue comparison: {html.escape(comparison.scenario)}</h1>
<p>MCAs {html.escape(', '.join(ind))} on <b>{html.escape(comparison.scenario)}</b>
({cfg.get('duration_s', float('nan')):.1f} s), platform {html.escape(str(cfg.get('platform')))},
sample time {cfg.get('dt', 0) * 1000:g} ms, scaling K = {cfg.get('reference', {}).get('scale')},
prediction {html.escape(str(cfg.get('reference', {}).get('prediction')))}.
Tracking is judged against the scaled perceived reference; rotational channels also on their
above-threshold parts (table A.3 thresholds).</p>
<h2>Which of the thesis' findings hold</h2>
{_findings(comparison.findings)}
<h2>Indicators</h2>
<p>RMSE in m/s&sup2; (surge, sway, heave) and deg/s (roll, pitch, yaw), as in the figures (the <code>data-value</code> attributes and comparison.json stay SI, rad/s); CC correlation
coefficient; ED estimated delay; "&gt;thr" over samples where the reference is above the
perception threshold; false / spurious / missing cues in seconds (definitions in
<code>motioncue.metrics</code>); an ED marked &ge; (or &le;) sits on the bound of its search window.
{"When the oracle ran, the last column is each MCA's RMSE divided by the oracle's (the offline optimum under the same platform, constraints and perception model)." if comparison.indicators.get("oracle_ratio") else ""}</p>
{_table(ind, "mcas", comparison.indicators.get("oracle_ratio"))}
{_fit_section(cfg)}
<h2>Workspace and compute time</h2>
{_workspace_table(ind)}
<h2>Perceived motion (figures 9-14)</h2>
{_img(figs['perceived'], 'perceived vs reference')}
<h2>Leg lengths (figure 15)</h2>
{_img(figs['legs'], 'leg lengths')}
<h2>Workspace traces (E.16, E.19)</h2>
{_img(figs['workspace'], 'workspace traces')}
<h2>Compute time per step (figure 8)</h2>
{_img(figs['compute_time'], 'compute time')}
{extra}
"""
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>motioncue: {html.escape(comparison.scenario)}</title><style>{_CSS}</style>"
            f"<script>{_SCRIPT}</script></head><body>{body}</body></html>\n")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "report.html"
    path.write_text(page, encoding="utf-8")
    return path


def write_comparison(comparison, out_dir) -> dict[str, Path]:
    """Report, JSON of every number in it, and each run's result file."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "comparison.json"
    json_path.write_text(dumps(comparison.to_json(), indent=2))
    for name, res in comparison.results.items():
        res.save(out_dir / "runs" / f"{name}.parquet")
    for name, res in comparison.known.items():
        res.save(out_dir / "runs" / f"{name}_known.parquet")
    return {"report": write_report(comparison, out_dir), "json": json_path}

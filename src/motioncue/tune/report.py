"""What a tune found: a text table and a self-contained HTML page.

The page embeds its figures (the optimisation history and the parameter importances, drawn
with matplotlib) as base64 PNGs, so it opens from disk with no server or network.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path
from typing import Any

__all__ = ["format_result", "write_report", "history_png", "importance_png"]


def _num(x, digits: int = 4) -> str:
    return f"{x:.{digits}g}" if isinstance(x, (int, float)) and math.isfinite(x) else "n/a"


def _rows(result) -> list[tuple[str, str, str, str]]:
    """``(parameter, best, low, high)`` rows."""
    best = result.best["params"] if result.best else {}
    return [(p.name, _num(best.get(p.name, float("nan"))), _num(p.low), _num(p.high) + (" (log)" if p.log else ""))
            for p in result.problem.space.params]


def _scores(result) -> list[tuple[str, str, str]]:
    """``(set, tuned, base config)`` rows."""
    rows = [("train " + ",".join(result.problem.drives), _num(result.train_score),
             _num(result.baseline.get("train", {}).get("value", float("nan"))))]
    if result.test:
        drives = ",".join(result.test_drives)
        tuned = result.test["value"] if result.test["state"] == "complete" else float("nan")
        rows.append(("test " + drives, _num(tuned) + ("" if result.test["state"] == "complete"
                                                       else f" (pruned: {result.test['reason']})"),
                     _num(result.baseline.get("test", {}).get("value", float("nan")))))
    return rows


def format_result(result) -> str:
    """The best parameters and the train / held-out scores as aligned text."""
    states = [r["state"] for r in result.trials]
    head = (f"tune {result.problem.mca}: {len(states)} trials ({states.count('complete')} complete, "
            f"{states.count('pruned')} pruned), seed {result.seed}, sampler {result.sampler}, "
            f"{result.backend}")
    if result.best is None:
        return head + "\nno complete trial: every trial was infeasible"
    lines = [head, f"best trial {result.best['number']}", ""]
    table = [("parameter", "best", "low", "high"), *_rows(result)]
    widths = [max(len(r[i]) for r in table) for i in range(4)]
    for k, row in enumerate(table):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    lines.append("")
    table = [("score (lower is better; 1 = no motion)", "tuned", "base config"), *_scores(result)]
    widths = [max(len(r[i]) for r in table) for i in range(3)]
    for k, row in enumerate(table):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def history_png(result) -> str:
    """Optimisation history (each trial's score and the best so far) as a base64 PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6))
    done = [r for r in result.trials if r["state"] == "complete"]
    pruned = [r["number"] for r in result.trials if r["state"] == "pruned"]
    if done:
        ax.plot([r["number"] for r in done], [r["value"] for r in done], "o", ms=4, label="trial")
        best, xs, ys = math.inf, [], []
        for r in sorted(done, key=lambda r: r["number"]):
            best = min(best, r["value"])
            xs.append(r["number"])
            ys.append(best)
        ax.step(xs, ys, where="post", color="C3", label="best so far")
    for k, n in enumerate(pruned):
        ax.axvline(n, color="0.8", lw=0.8, zorder=0, label="pruned (infeasible)" if k == 0 else None)
    ax.set_xlabel("trial")
    ax.set_ylabel("score [-]")
    ax.set_title("optimisation history")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _png(fig)


def importance_png(result) -> str | None:
    """Parameter importances as a base64 PNG bar chart, or None without importances."""
    if not result.importances:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result.importances)[::-1]
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(names) + 1.2))
    ax.barh(names, [result.importances[n] for n in names], color="C0")
    ax.set_xlabel("importance (PED-ANOVA, normalised) [-]")
    ax.set_title("parameter importances")
    ax.grid(True, axis="x", alpha=0.3)
    return _png(fig)


def _table_html(rows) -> str:
    head, *body = rows
    out = ["<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in head) + "</tr>"]
    for row in body:
        out.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>")
    return "\n".join(out) + "</table>"


def write_report(result, path, preset_path: Path | None = None) -> Path:
    """Write the HTML page of ``result`` to ``path``."""
    p = result.problem
    parts = [f"<h1>motioncue tune {html.escape(p.mca)}</h1>",
             f"<p>Training drives: {html.escape(', '.join(p.drives))}"
             + (f"; held-out drives: {html.escape(', '.join(result.test_drives))}" if result.test_drives else "")
             + f". Seed {result.seed}, sampler {html.escape(result.sampler)}, {len(result.trials)} trials, "
             f"{html.escape(result.backend)}. dt {p.dt:g} s, scale K {p.scale:g}"
             + (f", first {p.duration:g} s of each drive" if p.duration else "") + ".</p>",
             "<p>Score: RMSE of each judged perceived channel over the null MCA's (no motion), "
             f"channel weights {', '.join(_num(w) for w in p.weights.channels)} "
             "(surge, sway, heave, roll, pitch, yaw), plus "
             f"{_num(p.weights.false_cue)} &times; the wrong-cue (false or spurious) time fraction; 1 is no better than "
             "standing still. Trials with an emulator limit event, a leg out of range or a solver "
             "failure are pruned.</p>"]
    if result.best is not None:
        parts.append("<h2>Best parameters</h2>")
        parts.append(_table_html([("parameter", "best", "low", "high"), *_rows(result)]))
        parts.append("<h2>Scores</h2>")
        parts.append(_table_html([("drives", "tuned", "base config"), *_scores(result)]))
    else:
        parts.append("<p><b>No complete trial: every trial was infeasible.</b></p>")
    if preset_path is not None:
        parts.append(f"<p>Preset file: <code>{html.escape(str(preset_path))}</code></p>")
    parts.append(f'<h2>Optimisation history</h2><img alt="history" src="data:image/png;base64,{history_png(result)}">')
    imp = importance_png(result)
    parts.append("<h2>Parameter importances</h2>" + (
        f'<img alt="importances" src="data:image/png;base64,{imp}">' if imp
        else "<p>Too few complete trials (or one parameter) for importances.</p>"))
    reasons: dict[str, int] = {}
    for r in result.trials:
        if r["state"] == "pruned":
            key = r["reason"].split(" at t =")[0]
            reasons[key] = reasons.get(key, 0) + 1
    if reasons:
        parts.append("<h2>Pruned trials</h2>" + _table_html([("reason", "trials"), *reasons.items()]))
    style = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:.2em .6em;"
             "text-align:left}img{max-width:100%}")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>motioncue tune {html.escape(p.mca)}"
            f"</title><style>{style}</style></head><body>{''.join(parts)}</body></html>")
    path = Path(path)
    path.write_text(page)
    return path

"""Learning curves: what each episode of a task left (``dobac_pin.studies.episodes``),
as a figure, a text table and the report's table.

A curve is a list of episode records (``episode``, ``Mz``, ``Mz_max``,
``estimate_rel_rms_max``, ``actor_share``, ``actor_of_truth``, ``wa_norm``, ``wc_norm``,
or ``error`` for an episode that diverged), as a run's record in ``metrics.json`` holds it
under ``episodes``.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

FIGURE = "learning_curve.png"
# The columns of a learning table: (record key, heading, format).
COLUMNS = (
    ("Mz_max", "Mz max", ".4g"),
    ("estimate_rel_rms_max", "estimate err", ".3g"),
    ("actor_share", "actor share", ".3g"),
    ("actor_of_truth", "actor/(f+d)", ".3g"),
    ("wa_norm", "|Wa|", ".4g"),
    ("wc_norm", "|Wc|", ".4g"),
)
CAPTION = (
    "per episode, over the metric window: Mz max = max |z1| over the joints; estimate err "
    "= RMS(f̂ + ξ̂ − (f + d)) / RMS(f + d), the worst joint; actor share = RMS‖f̂‖ / "
    "RMS‖f̂ + ξ̂‖ (the learned part of the compensation); actor/(f+d) = RMS‖f̂‖ / RMS‖f + d‖; "
    "|Wa|, |Wc| = the weights' norms at the episode's end"
)


def learning_curves(runs: Mapping[str, Mapping]) -> dict[str, list[dict]]:
    """The learning curve of each run of a ``metrics.json`` ``runs`` table that has one
    (its ``episodes``), by run name."""
    return {name: list(rec["episodes"]) for name, rec in runs.items()
            if isinstance(rec, Mapping) and isinstance(rec.get("episodes"), list)}  # fmt: skip


def _value(record: Mapping, key: str) -> float:
    value = record.get(key)
    return float(value) if isinstance(value, int | float) else math.nan


def plot_learning_curve(curves: Mapping[str, Sequence[Mapping]], path: str | Path,
                        title: str = "Learning over episodes", unit: str = "rad") -> Path:  # fmt: skip
    """Four panels against the episode: Mz (max over the joints) [``unit``], the compound
    estimate's relative error, the actor's share of the compensation (solid) and of the
    true f + d (dotted), and the actor's weight norm at the episode's end."""
    from .plots import STYLE, _legend, _line, _save, plt  # (matplotlib: imported when drawing)

    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
        fig.suptitle(title)
        (mz, est), (share, wa) = axes
        for i, (label, records) in enumerate(curves.items()):
            kw = {**_line(label, i, lw=1.2), "marker": "o", "ms": 3}
            x = [int(r["episode"]) for r in records]
            mz.plot(x, [_value(r, "Mz_max") for r in records], **kw)
            est.plot(x, [_value(r, "estimate_rel_rms_max") for r in records], **kw)
            share.plot(x, [_value(r, "actor_share") for r in records], **kw)
            share.plot(x, [_value(r, "actor_of_truth") for r in records],
                       **{**kw, "ls": ":", "label": None})  # fmt: skip
            wa.plot(x, [_value(r, "wa_norm") for r in records], **kw)
        mz.set_ylabel(f"Mz, max over joints [{unit}]")
        est.set_ylabel("estimate error, RMS relative [-]")
        share.set_ylabel("actor share: of f̂ + ξ̂ (solid), of f + d (dotted)")
        wa.set_ylabel("‖Wa‖ at the episode's end [-]")
        for ax in (mz, wa):
            if all(v > 0 for line in ax.get_lines() for v in line.get_ydata() if v == v):
                ax.set_yscale("log")
        for ax in axes[1]:
            ax.set_xlabel("episode")
            ax.xaxis.get_major_locator().set_params(integer=True)
        _legend(fig, mz)
        return _save(fig, path)


def _cell(record: Mapping, key: str, spec: str) -> str:
    value = _value(record, key)
    return format(value, spec) if math.isfinite(value) else "-"


def learning_table(curves: Mapping[str, Sequence[Mapping]]) -> str:
    """The learning curves as text: a block per run, a row per episode."""
    blocks = []
    for name, records in curves.items():
        heads = ["episode"] + [h for _, h, _ in COLUMNS]
        col = max(12, *(len(h) + 2 for h in heads))
        lines = [name, "".join(f"{h:>{col}}" for h in heads)]
        lines.append("-" * len(lines[1]))
        for r in records:
            cells = [str(r.get("episode", ""))]
            if "error" in r:
                cells.append(f"  diverged: {r['error']}")
                lines.append(f"{cells[0]:>{col}}{cells[1]}")
                continue
            cells += [_cell(r, key, spec) for key, _, spec in COLUMNS]
            lines.append("".join(f"{c:>{col}}" for c in cells))
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def learning_html(metrics: Mapping) -> str:
    """The report's section for the learning curves of ``metrics.json`` (its ``runs``),
    or "" when no run has episodes."""
    runs = metrics.get("runs")
    curves = learning_curves(runs) if isinstance(runs, Mapping) else {}
    if not curves:
        return ""
    parts = ["<h2>Learning over episodes</h2>", f'<p class="caption">{html.escape(CAPTION)}</p>']
    for name, records in curves.items():
        head = '<th class="name">episode</th>' + "".join(f"<th>{html.escape(h)}</th>"
                                                         for _, h, _ in COLUMNS)  # fmt: skip
        rows = []
        for r in records:
            first = f'<td class="name">{html.escape(str(r.get("episode", "")))}</td>'
            if "error" in r:
                rows.append(f'<tr>{first}<td class="error" colspan="{len(COLUMNS)}">'
                            f"{html.escape(str(r['error']))}</td></tr>")  # fmt: skip
                continue
            rows.append("<tr>" + first + "".join(f"<td>{_cell(r, key, spec)}</td>"
                                                 for key, _, spec in COLUMNS) + "</tr>")  # fmt: skip
        rec = runs[name]
        notes = [f"from {html.escape(str(rec['initial_state']))}" if rec.get("initial_state") else "",
                 f"saved to {html.escape(str(rec['state_file']))}" if rec.get("state_file") else ""]
        note = "; ".join(n for n in notes if n)
        parts.append(f"<h3>{html.escape(str(name))}</h3>" + (f'<p class="facts">{note}</p>' if note else "")
                     + f"<table><thead><tr>{head}</tr></thead><tbody>" + "\n".join(rows)
                     + "</tbody></table>")  # fmt: skip
    return "\n".join(parts)

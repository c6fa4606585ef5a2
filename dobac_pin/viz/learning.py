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

from ..control.registry import ALIASES, REGISTRY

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
    return {
        name: list(rec["episodes"])
        for name, rec in runs.items()
        if isinstance(rec, Mapping) and isinstance(rec.get("episodes"), list)
    }


def maps_the_state(label: str) -> bool:
    """Whether the run ``label`` (``CONTROLLER [VARIANT]``) learns a map of the state (an
    actor: the estimate, share and weight panels are about it); an ILC run's table of the
    task's time has none of those, and a name the registry does not know is drawn whole."""
    base = label.partition(" ")[0].lower()
    entry = REGISTRY.get(ALIASES.get(base, base))
    return entry is None or entry.learns_a_map


def _value(record: Mapping, key: str) -> float:
    value = record.get(key)
    return float(value) if isinstance(value, int | float) else math.nan


# Per variant of a run (the words after its controller's name: "frozen", "load-carrying"),
# in order of first appearance: a dash pattern and a marker (the colour is the controller's).
VARIANTS = (("-", "o"), ((0, (1, 1.2)), "s"), ((0, (5, 2)), "^"), ((0, (3, 1, 1, 1)), "D"))
# The panels: (record key, axis label, log scale).
PANELS = (
    ("Mz_max", "Mz, max over the joints [{unit}]", True),
    ("estimate_rel_rms_max", "estimate error, RMS (fraction of f + d)", False),
    ("actor_share", "actor share of f̂ + ξ̂ (fraction)", False),
    ("actor_of_truth", "actor / (f + d), RMS (fraction)", False),
    ("wa_norm", "‖Wa‖ at the episode's end (no unit)", False),
    ("wc_norm", "‖Wc‖ at the episode's end (no unit)", False),
)


#: The least span of the Mz panel's log axis, as a factor between its ends: a change of
#: 10 % over the episodes fills a quarter of the axis, one of 0.1 % a line's width.
MZ_SPAN = 1.5


#: The least span of a panel of fractions (the estimate's error, the actor's shares),
#: whose scale is 0 to 1: a share that grows from 0.4 % to 1.2 % is drawn near zero,
#: as what it is, not across the axis.
FRACTION_SPAN = 0.1


def least_span(ax, span: float, floor: float | None = None) -> None:
    """Widen a linear value axis to at least ``span`` (in its values' unit) about its
    middle, not below ``floor`` (a fraction's 0) when its values are not."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = (lo + hi) / 2
        lo, hi = mid - span / 2, mid + span / 2
        values = [v for line in ax.get_lines() for v in line.get_ydata() if v == v]
        if floor is not None and lo < floor and values and min(values) >= floor:
            lo, hi = floor, floor + span
        ax.set_ylim(lo, hi)


def least_log_span(ax, factor: float = MZ_SPAN) -> None:
    """Widen a log value axis to at least ``factor`` between its ends, about the
    geometric middle of what it shows: a curve that changes by a part in a thousand is
    drawn flat, not across the axis."""
    lo, hi = ax.get_ylim()
    if lo > 0 and hi / lo < factor:
        mid = math.sqrt(lo * hi)
        ax.set_ylim(mid / math.sqrt(factor), mid * math.sqrt(factor))


def plot_learning_curve(
    curves: Mapping[str, Sequence[Mapping]],
    path: str | Path,
    title: str = "Learning over episodes",
    unit: str = "rad",
    ratios: Mapping[str, float] | None = None,
) -> Path:
    """Six panels against the episode (:data:`PANELS`): Mz (max over the joints)
    [``unit``], the compound estimate's relative error, the actor's share of the
    compensation and of the true f + d, and the weights' norms at the episode's end (the
    last five for runs that learn a map of the state only: an ILC run is drawn in the Mz
    panel alone, :func:`maps_the_state`). A run named ``CONTROLLER VARIANT``
    (``controller1 frozen``) takes its controller's colour and its variant's dashes and
    marker; ``ratios``, by run, its last episode's Mz
    over its best's (:func:`dobac_pin.studies.learning_study.final_over_best`), which its
    legend entry says.

    The axes are honest: no offset or scale factor on any tick label, each linear value
    axis spans at least :data:`~dobac_pin.viz.layout.RESOLUTION` of its values
    (:func:`~dobac_pin.viz.layout.honest_axis`), a panel of fractions at least
    :data:`FRACTION_SPAN` (:func:`least_span`) and the Mz axis at least a factor
    :data:`MZ_SPAN` (:func:`least_log_span`), so that a flat curve looks flat; the
    episodes are whole numbers."""
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

    from .layout import RESOLUTION, honest_axis  # (matplotlib: when drawing)
    from .plots import STYLE, display_label, figure_legend, line_color, plt, save_figure

    variants: dict[str, int] = {}
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 3, figsize=(11, 6), sharex=True)
        fig.suptitle(title)
        flat = axes.ravel()
        for i, (label, records) in enumerate(curves.items()):
            base, _, variant = label.partition(" ")
            ls, marker = VARIANTS[variants.setdefault(variant, len(variants)) % len(VARIANTS)]
            ratio = (ratios or {}).get(label)
            kw = {
                "color": line_color(base, i),
                "ls": ls,
                "marker": marker,
                "ms": 3.5,
                "lw": 1.2,
                "label": display_label(base)
                + (f", {variant}" if variant else "")
                + (
                    f" (last / best Mz {ratio:.3g})"
                    if ratio is not None and ratio < math.inf
                    else ""
                ),
            }
            x = [int(r["episode"]) for r in records]
            drawn = PANELS if maps_the_state(label) else PANELS[:1]  # ILC: Mz alone
            for ax, (key, _, _) in zip(flat, drawn, strict=False):
                ax.plot(x, [_value(r, key) for r in records], **kw)
        for ax, (_, ylabel, log) in zip(flat, PANELS, strict=True):
            ax.set_ylabel(ylabel.format(unit=unit))
            if not ax.get_lines():  # only ILC runs: nothing of an actor to show
                ax.text(
                    0.5,
                    0.5,
                    "no run here learns an actor",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    color="#666",
                )
                ax.set_yticks([])
                continue
            values = [v for line in ax.get_lines() for v in line.get_ydata() if v == v]
            if log and values and min(values) > 0:
                ax.set_yscale("log")
                least_log_span(ax)
                lo, hi = ax.get_ylim()
                # within a decade, plain values (1, 2, 5 may not fall in it), else 1-2-5
                within = hi / lo < 10
                locator = MaxNLocator(4) if within else LogLocator(subs=(1.0, 2.0, 5.0))
                ax.yaxis.set_major_locator(locator)
                ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:.3g}"))
                ax.yaxis.set_minor_formatter(NullFormatter())
            else:
                honest_axis(ax)
                if "fraction" in ylabel:
                    least_span(ax, FRACTION_SPAN, floor=0.0)
        for ax in axes[1]:
            ax.set_xlabel("episode")
            ax.xaxis.set_major_locator(MaxNLocator(6, integer=True))  # episodes are whole
        figure_legend(
            fig,
            flat[0],
            f"Each linear value axis spans at least {RESOLUTION:.1%} of its values, "
            f"a fraction's at least {FRACTION_SPAN:g}, the Mz axis at least a factor {MZ_SPAN:g}: "
            "a flat curve is drawn flat.",
        )
        return save_figure(fig, path)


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


def learning_html(groups: Sequence[tuple[str, Mapping]]) -> str:
    """The report's section for the learning curves of the runs of ``groups`` ((title,
    runs) pairs, as the report reads them from ``metrics.json``), or "" when no run has
    episodes."""
    found = [(title, runs, learning_curves(runs)) for title, runs in groups]
    found = [group for group in found if group[2]]
    if not found:
        return ""
    parts = ["<h2>Learning over episodes</h2>", f'<p class="caption">{html.escape(CAPTION)}</p>']
    for title, runs, curves in found:
        if title:
            parts.append(f"<h3>{html.escape(title)}</h3>")
        parts.append(_curve_tables(runs, curves))
    return "\n".join(parts)


def _curve_tables(runs: Mapping, curves: Mapping[str, list[dict]]) -> str:
    parts = []
    for name, records in curves.items():
        head = '<th class="name">episode</th>' + "".join(
            f"<th>{html.escape(h)}</th>" for _, h, _ in COLUMNS
        )
        rows = []
        for r in records:
            first = f'<td class="name">{html.escape(str(r.get("episode", "")))}</td>'
            if "error" in r:
                rows.append(
                    f'<tr>{first}<td class="error" colspan="{len(COLUMNS)}">'
                    f"{html.escape(str(r['error']))}</td></tr>"
                )
                continue
            cells = "".join(f"<td>{_cell(r, key, spec)}</td>" for key, _, spec in COLUMNS)
            rows.append(f"<tr>{first}{cells}</tr>")
        rec = runs[name]
        notes = [
            f"{what} {html.escape(str(rec[key]))}"
            for key, what in (("initial_state", "from"), ("state_file", "saved to"))
            if rec.get(key)
        ]
        note = f'<p class="facts">{"; ".join(notes)}</p>' if notes else ""
        parts.append(
            f"<p><b>{html.escape(str(name))}</b></p>{note}<table><thead><tr>{head}"
            "</tr></thead><tbody>" + "\n".join(rows) + "</tbody></table>"
        )
    return "\n".join(parts)

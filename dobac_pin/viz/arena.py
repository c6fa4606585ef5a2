"""The controller arena's outputs: the heat map, the encoder figure, arena.md, arena.csv and
the arena's report.html.

Everything here reads an arena table (:class:`dobac_pin.studies.arena_table.ArenaTable`: its
``controllers``, its ``columns`` of (arm, condition), ``matrix(field)``, ``errors()``,
``rows()`` and ``worst()``) and the encoder study's series
(:func:`dobac_pin.studies.arena_table.encoder_series`), passed in as they are: viz and studies
never import each other. ``titles`` maps an arm's or a condition's name to what the
figures and tables call it.
"""

from __future__ import annotations

import csv
import html
import io
import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import ticker  # noqa: E402

from ..exceptions import ConfigError  # noqa: E402
from .plots import STYLE, save_figure  # noqa: E402
from .report import figure_html, files_html, format_number, write_page  # noqa: E402

# (field, title, unit, format) of the tables, in their order.
TABLES = (
    ("Mz", "Mz, max |z1| over the last half, the worst joint", "rad", ".3g"),
    ("Mz_ratio_pd", "Mz over pd's Mz in the same column", "1", ".3g"),
    ("torque_rms", "RMS torque over the last half, the largest joint's", "N m", ".3g"),
    (
        "torque_tv",
        "total variation of the torque per second (noise amplification), the largest joint's",
        "N m/s",
        ".3g",
    ),
    (
        "actor_share",
        "the actor's share of the compensation, RMS|f_hat| / RMS|f_hat + xi_hat|",
        "1",
        ".2g",
    ),
    ("tick_cost_us", "wall time per control tick", "us", ".3g"),
)
CSV_FIELDS = (
    "controller",
    "arm",
    "condition",
    "Mz",
    "Mz_ratio_pd",
    "torque_rms",
    "torque_tv",
    "tick_cost_us",
    "actor_share",
    "saturated_fraction",
    "error",
)
CSV_ENGINE = ("engine", "integrator")  # the columns csv_text adds when given the engine
CSV_UNITS = {"Mz": "rad", "torque_rms": "N m", "torque_tv": "N m/s", "tick_cost_us": "us"}
DIVERGED = "diverged"
SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
MAX_DECADES = 2.0  # the heat map's colour spans at most 10^-2 .. 10^2 times pd's Mz


def _title(titles: Mapping[str, str], name: str) -> str:
    return titles.get(name, name)


def _column_title(titles: Mapping[str, str], column: tuple[str, str], sep: str = ", ") -> str:
    arm, condition = column
    return f"{_title(titles, arm)}{sep}{_title(titles, condition)}"


def _cell_text(value: float, label: str, spec: str) -> str:
    """A cell's figure, or what it shows instead (``ArenaTable.labels``)."""
    if label:
        return label
    return "–" if not math.isfinite(value) else format(value, spec)


# --------------------------------------------------------------------------- figures


def plot_heatmap(
    table,
    path: str | Path,
    titles: Mapping[str, str] | None = None,
    title: str = "The controller arena: Mz against pd's",
) -> Path:
    """A heat map: a row per controller, a column per (arm, condition) grouped by arm,
    coloured by log10(Mz / Mz_pd) (green: better than pd, red: worse), each cell showing
    its Mz [rad] and the ratio; a cell that diverged or failed is grey and says so."""
    if not table.controllers or not table.columns:
        raise ConfigError(
            "table", "empty", "has no arena cells to draw (encoder cells are drawn by plot_encoder)"
        )
    titles = titles or {}
    mz = np.array(table.matrix("Mz"), dtype=float).reshape(len(table.controllers), -1)
    ratio = np.array(table.matrix("Mz_ratio_pd"), dtype=float).reshape(mz.shape)
    labels = table.labels()
    with np.errstate(divide="ignore", invalid="ignore"):
        colour = np.log10(ratio)
    finite = colour[np.isfinite(colour)]
    # From half a decade to two (beyond, the colour saturates: the oracle's can be 1e-4,
    # and would wash out the factors of 2 between the others).
    span = min(MAX_DECADES, max(0.5, float(np.abs(finite).max()) if finite.size else 0.5))
    rows, cols = mz.shape
    with plt.rc_context(STYLE | {"axes.grid": False}):
        fig, ax = plt.subplots(figsize=(max(6.0, 1.05 * cols + 2.2), 0.52 * rows + 2.4))
        fig.suptitle(title)
        cmap = plt.get_cmap("RdYlGn_r").with_extremes(bad="#d0d0d0")
        image = ax.imshow(
            np.ma.masked_invalid(colour), cmap=cmap, vmin=-span, vmax=span, aspect="auto"
        )
        for i in range(rows):
            for j in range(cols):
                if labels[i][j]:
                    ax.text(j, i, labels[i][j], ha="center", va="center", fontsize=7, color="#333")
                    continue
                shown = f"{mz[i, j]:.2g}"
                if np.isfinite(ratio[i, j]):
                    shown += f"\n×{ratio[i, j]:.2g}"
                dark = np.isfinite(colour[i, j]) and abs(colour[i, j]) > 0.7 * span
                ax.text(
                    j,
                    i,
                    shown,
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if dark else "black",
                )
        ax.set_yticks(range(rows), table.controllers)
        # Each column's arm over its condition (the arm's name above the axis would
        # collide with the title in the fixed layout), the arms' groups split by lines.
        ax.set_xticks(
            range(cols),
            [
                f"{textwrap.fill(_title(titles, a), 16)}\n{textwrap.fill(_title(titles, k), 16)}"
                for a, k in table.columns
            ],
            fontsize=7.5,
        )
        arms = [a for a, _ in table.columns]
        for j in range(1, cols):
            if arms[j] != arms[j - 1]:
                ax.axvline(j - 0.5, color="white", lw=3)
        ax.set_ylim(rows - 0.5, -0.5)
        bar = fig.colorbar(
            image,
            ax=ax,
            fraction=0.035,
            pad=0.02,
            extend="both" if span == MAX_DECADES else "neither",
        )
        bar.set_label("log10(Mz / Mz of pd)")
        ax.set_title(  # above the axis: the two-line column labels fill the bottom margin
            "each cell: Mz [rad] (max over the joints, last half of the run) and "
            "its ratio to pd's Mz in the same column",
            fontsize=7.5,
            color="#555",
        )
        return save_figure(fig, path)


ENCODER_TITLE = "What the encoder costs: the paper's arm, realistic sensing"


def plot_encoder(
    series: Mapping[str, Mapping], path: str | Path, title: str = ENCODER_TITLE
) -> Path:
    """Four panels: Mz (top) and the torque's total variation per second (bottom, the
    noise the sensors put into the command) against the encoder's counts per revolution
    (log2 axis, left) and against the measurement delay [ticks] (right), the other sensor
    settings the realistic preset's. Each row shares its (log) y axis, so that the two
    settings' effects compare at a glance; a point that diverged is marked at the top."""
    rows = (("Mz", "Mz of {c} [rad]"), ("torque_tv", "torque variation of {c} [N m/s]"))
    columns = (("counts", "encoder counts per revolution"), ("delay", "measurement delay [ticks]"))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.4), sharey="row")
        fig.suptitle(title)
        for (field_name, ylabel), row in zip(rows, axes, strict=True):
            for (setting, xlabel), ax in zip(columns, row, strict=True):
                _encoder_panel(ax, series.get(setting), setting, field_name)
                ax.set_xlabel(xlabel)
                s = series.get(setting)
                if ax is row[0] and s:
                    ax.set_ylabel(ylabel.format(c=s["controller"]))
        return save_figure(fig, path)


def _encoder_panel(ax, s: Mapping | None, setting: str, field_name: str) -> None:
    """One panel of :func:`plot_encoder`: ``field_name`` of the series ``s`` against its
    setting's values, each point labelled."""
    if not s or not s["x"]:
        ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center")
        return
    values = np.asarray(s["x"], dtype=float)
    # counts on a log2 axis; delays (0 to 4, then sparser) one step apart, labelled
    x = values if setting == "counts" else np.arange(len(values), dtype=float)
    y = np.asarray(s[field_name], dtype=float)
    ok = np.isfinite(y) & (y > 0)
    ax.plot(x[ok], y[ok], "o-", color="#1f77b4", lw=1.2, ms=4)
    for xi, yi in zip(x[ok], y[ok], strict=True):
        ax.annotate(
            f"{yi:.2g}",
            (xi, yi),
            textcoords="offset points",
            xytext=(0, 5),
            ha="center",
            fontsize=6.5,
            color="#333",
        )
    if ok.any():
        ax.set_yscale("log")  # plain labels (the house style parses no mathtext)
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
    status = np.array([label or DIVERGED for label in s.get("status", [""] * len(y))])
    for xi, label in zip(x[~ok], status[~ok], strict=True):
        ax.annotate(
            label,
            (xi, 1.0),
            xycoords=("data", "axes fraction"),
            ha="center",
            va="top",
            fontsize=7,
            color="#b00",
            rotation=90,
        )
    if setting == "counts":
        ax.set_xscale("log", base=2)
        ax.set_xticks(x, [f"2{str(round(math.log2(v))).translate(SUPERSCRIPT)}" for v in x])
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
    else:
        ax.set_xticks(x, [f"{v:g}" for v in values])


# --------------------------------------------------------------------------- text tables


def _md(text: str) -> str:
    """Text for a Markdown table cell (a ``|`` would split it)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_table(
    head: Sequence[str], rows: Sequence[Sequence[str]], left: int = 1, text_last: bool = False
) -> list[str]:
    """A Markdown table, its first ``left`` columns (and its last, with ``text_last``)
    left-aligned, the numbers between right-aligned."""
    right = len(head) - left - int(text_last)
    rule = "|" + "---|" * left + "---:|" * right + "---|" * int(text_last)
    return (
        ["| " + " | ".join(_md(h) for h in head) + " |", rule]
        + ["| " + " | ".join(_md(c) for c in row) + " |" for row in rows]
        + [""]
    )


def markdown(
    table,
    titles: Mapping[str, str] | None = None,
    facts: str = "",
    series: Mapping[str, Mapping] | None = None,
    fields: Sequence[str] | None = None,
    worst: bool = True,
) -> str:
    """arena.md: one Markdown table per figure of :data:`TABLES` (a row per controller, a
    column per (arm, condition); ``fields``: those only), each controller's worst cell
    (unless not ``worst``), and the encoder study (``series``)."""
    titles = titles or {}
    heads = ["controller", *(_column_title(titles, c) for c in table.columns)]
    labels = table.labels()
    out = ["# The controller arena", ""] + ([facts, ""] if facts else [])
    for key, what, unit, spec in TABLES:
        if fields is not None and key not in fields:
            continue
        rows = [
            [name, *(_cell_text(v, e, spec) for v, e in zip(values, errs, strict=True))]
            for name, values, errs in zip(table.controllers, table.matrix(key), labels, strict=True)
        ]
        out += [f"## {key} [{unit}]: {what}", "", *_md_table(heads, rows)]
    if worst:
        rows = [
            [
                name,
                _title(titles, cell["arm"]),
                _title(titles, cell["condition"]),
                _cell_text(cell["Mz"], "", ".3g"),
                _cell_text(cell["Mz_ratio_pd"], "", ".3g"),
                cell["error"],
            ]
            for name, cell in table.worst().items()
        ]
        out += [
            "## Each controller's worst cell",
            "",
            *_md_table(
                ("controller", "arm", "condition", "Mz [rad]", "Mz / pd", "error"),
                rows,
                left=3,
                text_last=True,
            ),
        ]
    for setting, s in (series or {}).items():
        rows = [
            [str(x), _cell_text(mz, label, ".3g")]
            for x, mz, label in zip(s["x"], s["Mz"], s["status"], strict=True)
        ]
        out += [
            f"## Encoder study: Mz of {s['controller']} against {setting}",
            "",
            *_md_table((setting, "Mz [rad]"), rows, left=0),
        ]
    return "\n".join(out)


def csv_text(table, engine: Mapping | None = None) -> str:
    """arena.csv: one row per cell (:meth:`ArenaTable.rows`), the units in the header, an
    empty field for a figure a diverged cell has not; with ``engine`` (the record of
    :func:`~dobac_pin.plant.engines.engine_record`) each row also names the engine and
    integrator that integrated its true plant (:data:`CSV_ENGINE`), so that rows of
    arenas on different engines stay told apart when pooled."""
    fields = CSV_FIELDS + (CSV_ENGINE if engine is not None else ())
    stamp = {} if engine is None else {"engine": engine["name"], "integrator": engine["integrator"]}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([f"{k} [{CSV_UNITS[k]}]" if k in CSV_UNITS else k for k in fields])
    for row in table.rows():
        row = {**row, **stamp}
        values = []
        for k in fields:
            v = row.get(k, "")
            values.append(
                ""
                if isinstance(v, float) and not math.isfinite(v)
                else (repr(v) if isinstance(v, float) else v)
            )
        writer.writerow(values)
    return buffer.getvalue()


# --------------------------------------------------------------------------- the page


def _html_table(table, key: str, spec: str, titles: Mapping[str, str]) -> str:
    arms = [a for a, _ in table.columns]
    groups: list[tuple[str, int]] = []
    for a in arms:
        if groups and groups[-1][0] == a:
            groups[-1] = (a, groups[-1][1] + 1)
        else:
            groups.append((a, 1))
    head1 = '<th class="name"></th>' + "".join(
        f'<th colspan="{n}">{html.escape(_title(titles, a))}</th>' for a, n in groups
    )
    head2 = '<th class="name">controller</th>' + "".join(
        f"<th>{html.escape(_title(titles, k))}</th>" for _, k in table.columns
    )
    rows = []
    for name, values, errs, labels in zip(
        table.controllers, table.matrix(key), table.errors(), table.labels(), strict=True
    ):
        cells = []
        for v, e, label in zip(values, errs, labels, strict=True):
            if label:
                cells.append(f'<td class="error" title="{html.escape(e, quote=True)}">{label}</td>')
            else:
                cells.append(f"<td>{_cell_text(v, '', spec)}</td>")
        rows.append(f'<tr><td class="name">{html.escape(name)}</td>{"".join(cells)}</tr>')
    return (
        f"<table><thead><tr>{head1}</tr><tr>{head2}</tr></thead><tbody>"
        + "\n".join(rows)
        + "</tbody></table>"
    )


def write_arena_report(
    out_dir: str | Path,
    table,
    titles: Mapping[str, str] | None = None,
    facts: Sequence[str] = (),
    series: Mapping[str, Mapping] | None = None,
    figures: Sequence[str | Path] = (),
) -> Path:
    """``out_dir/report.html``: the full table (a table per figure), each controller's
    worst cell, the encoder study, the cells that diverged or failed (with their error),
    links to arena.md, arena.csv and arena.jsonl where the folder has them, and ``figures``
    (PNG files, embedded). The page fetches nothing."""
    titles = titles or {}
    out_dir = Path(out_dir)
    heading = "The controller arena"
    body = [
        f"<h1>{heading}</h1>",
        f'<p class="facts">{html.escape(str(out_dir))}'
        + "".join(f" &middot; {html.escape(f)}" for f in facts)
        + "</p>",
    ]
    body.append("<h2>The table</h2>")
    for key, what, unit, spec in TABLES:
        body.append(
            f'<p class="caption"><b>{key}</b> [{html.escape(unit)}], {html.escape(what)}</p>'
        )
        body.append(_html_table(table, key, spec, titles))
    body.append(
        "<h2>Each controller's worst cell</h2><table><thead><tr>"
        '<th class="name">controller</th><th class="name">arm</th>'
        '<th class="name">condition</th><th>Mz [rad]</th><th>Mz / pd</th>'
        '<th class="name">error</th></tr></thead><tbody>'
    )
    for name, cell in table.worst().items():
        body.append(
            f'<tr><td class="name">{html.escape(name)}</td>'
            f'<td class="name">{html.escape(_title(titles, cell["arm"]))}</td>'
            f'<td class="name">{html.escape(_title(titles, cell["condition"]))}</td>'
            f"<td>{format_number(cell['Mz'])}</td><td>{format_number(cell['Mz_ratio_pd'])}</td>"
            f'<td class="error">{html.escape(cell["error"])}</td></tr>'
        )
    body.append("</tbody></table>")
    for setting, s in (series or {}).items():
        body.append(
            f"<h2>Encoder study: Mz of {html.escape(s['controller'])} against "
            f"{html.escape(setting)}</h2><table><thead><tr><th>{html.escape(setting)}"
            "</th><th>Mz [rad]</th></tr></thead><tbody>"
        )
        for x, mz, err in zip(s["x"], s["Mz"], s["error"], strict=True):
            shown = (
                f'<td class="error">{html.escape(err)}</td>'
                if err
                else f"<td>{format_number(mz)}</td>"
            )
            body.append(f"<tr><td>{format_number(x)}</td>{shown}</tr>")
        body.append("</tbody></table>")
    failed = [r for r in table.rows() if r["error"]]
    if failed:
        body.append(
            "<h2>Warnings</h2><ul class='warnings'>"
            + "\n".join(
                f"<li><b>{html.escape(r['controller'])}</b> on "
                f"{html.escape(_column_title(titles, (r['arm'], r['condition'])))}: "
                f"{html.escape(r['error'])}</li>"
                for r in failed
            )
            + "</ul>"
        )
    files = [f for f in ("arena.md", "arena.csv", "arena.jsonl") if (out_dir / f).is_file()]
    if files:
        body.append(files_html(files))
    body.append("<h2>Figures</h2>")
    body += [figure_html(Path(fig)) for fig in figures if Path(fig).is_file()]
    return write_page(out_dir / "report.html", heading, body)

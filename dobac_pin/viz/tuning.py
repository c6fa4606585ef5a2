"""A tuning's outputs: the optimisation history, the Pareto front of Mz against the roughness
ratio, the gains' importances, the summary table and report.html.

Everything here reads a tuning record (the content of tuning.json, which
:func:`dobac_pin.studies.tuning.tune` returns) as plain data: viz and studies never
import each other.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import ticker  # noqa: E402

from .plots import STYLE, save_figure  # noqa: E402
from .report import figure_html, files_html, format_number, write_page  # noqa: E402

FIGURES = ("tuning_history.png", "tuning_pareto.png", "tuning_importances.png")
REPORT = "report.html"
MRAD = 1e3  # the figures show Mz in mrad


def _grid(n: int, width: float = 4.2, height: float = 3.0):
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _searched(record: Mapping) -> list[str]:
    """The controllers that had gains to search (pd and ctc have none)."""
    return [n for n, e in record["controllers"].items() if e["space"] and e["trials"]]


def _plain_log(ax, axis: str = "y") -> None:
    """A log scale with plain numbers on its ticks (the style draws no mathtext)."""
    which = ax.yaxis if axis == "y" else ax.xaxis
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    which.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))  # a tick in a decade's part
    which.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    which.set_minor_formatter(ticker.NullFormatter())


def plot_history(record: Mapping, path: str | Path) -> Path:
    """Per controller: each trial's Mz [mrad] by trial number (within the budget: filled;
    over it: hollow; failed: a cross at the top) and the best within the budget so far."""
    names = _searched(record)
    budget = record["budget"]
    with plt.rc_context(STYLE):
        fig, axes = _grid(len(names))
        for ax, name in zip(axes, names, strict=True):
            rows = record["controllers"][name]["trials"]
            ok = [r for r in rows if r["Mz"] is not None]
            good = [r for r in ok if r["feasible"]]
            over = [r for r in ok if not r["feasible"]]
            ax.plot(
                [r["number"] for r in good],
                [MRAD * r["Mz"] for r in good],
                "o",
                ms=4,
                color="C0",
                label=f"within ρ ≤ {budget:g}",
            )
            ax.plot(
                [r["number"] for r in over],
                [MRAD * r["Mz"] for r in over],
                "o",
                ms=4,
                mfc="none",
                color="C3",
                label="over the budget",
            )
            best, line = math.inf, []
            for r in sorted(ok, key=lambda r: r["number"]):
                if r["feasible"]:
                    best = min(best, r["Mz"])
                line.append((r["number"], MRAD * best if math.isfinite(best) else math.nan))
            if line:
                ax.step(
                    *zip(*line, strict=True), where="post", color="k", lw=1, label="best so far"
                )
            failed = [r["number"] for r in rows if r["Mz"] is None]
            if failed:
                top = max((MRAD * r["Mz"] for r in ok), default=1.0)
                ax.plot(failed, [top] * len(failed), "x", color="0.4", label="diverged")
            if ok:
                _plain_log(ax)
            ax.set_title(name)
            ax.xaxis.set_major_locator(ticker.MaxNLocator(6, integer=True))  # trials are whole
            ax.set_xlabel("trial")
            ax.set_ylabel("Mz, worst joint [mrad]")
        axes[0].legend(loc="upper right")
        fig.suptitle(f"{record['arm']}: optimisation history")
        return save_figure(fig, path)


def plot_pareto(record: Mapping, path: str | Path) -> Path:
    """Per controller: Mz [mrad] against the roughness ratio of every finished trial, the
    Pareto front (no trial better in both) and the budget."""
    names = _searched(record)
    budget = record["budget"]
    with plt.rc_context(STYLE):
        fig, axes = _grid(len(names))
        for ax, name in zip(axes, names, strict=True):
            entry = record["controllers"][name]
            rows = [r for r in entry["trials"] if r["Mz"] is not None and r["roughness_ratio"]]
            ax.plot(
                [r["roughness_ratio"] for r in rows],
                [MRAD * r["Mz"] for r in rows],
                "o",
                ms=3,
                color="0.6",
                label="trials",
            )
            by_number = {r["number"]: r for r in rows}
            front = [by_number[n] for n in entry["pareto"] if n in by_number]
            ax.plot(
                [r["roughness_ratio"] for r in front],
                [MRAD * r["Mz"] for r in front],
                "-o",
                ms=4,
                color="C0",
                label="Pareto front",
            )
            ax.axvline(budget, color="C3", ls="--", lw=1, label=f"budget {budget:g}")
            best = entry.get("best")
            if best is not None and best.get("Mz") is not None:
                ax.plot(
                    [best["roughness_ratio"]],
                    [MRAD * best["Mz"]],
                    "*",
                    ms=11,
                    color="C1",
                    label="best within the budget",
                )
            if rows:
                _plain_log(ax, "x")
                _plain_log(ax)
            ax.set_title(name)
            ax.set_xlabel("roughness ratio to pd, worst joint [1]")
            ax.set_ylabel("Mz, worst joint [mrad]")
        axes[0].legend(loc="upper right")
        fig.suptitle(f"{record['arm']}: Mz against roughness")
        return save_figure(fig, path)


def plot_importances(record: Mapping, path: str | Path) -> Path:
    """Per controller with gains: each gain's importance (Optuna's PED-ANOVA, summing to 1)."""
    names = [n for n in _searched(record) if record["controllers"][n]["importances"]]
    names = names or _searched(record)[:1]
    with plt.rc_context(STYLE):
        fig, axes = _grid(len(names), height=2.6)
        for ax, name in zip(axes, names, strict=True):
            shares = record["controllers"][name]["importances"]
            keys = sorted(shares, key=lambda k: shares[k])
            ax.barh(keys, [shares[k] for k in keys], height=0.5, color="C0")
            ax.set_xlim(0, 1)
            ax.set_title(name)
            ax.set_xlabel("importance (PED-ANOVA, normalised)")
            if not keys:
                ax.text(0.5, 0.5, "nothing tuned", ha="center", va="center", transform=ax.transAxes)
        fig.suptitle(f"{record['arm']}: which gains matter")
        return save_figure(fig, path)


def _mean_spread(series: Mapping | None, key: str, scale: float = 1.0) -> str:
    if not series:
        return "–"
    stats = series.get(f"{key}_stats") or {}
    if stats.get("mean") is None:
        return "diverged"
    text = f"{scale * stats['mean']:.3g} ± {scale * stats['std']:.2g}"
    return text + (f" ({stats['diverged']} diverged)" if stats.get("diverged") else "")


def _gains_text(gains: Mapping | None) -> str:
    if not gains:
        return "–"
    return ", ".join(
        f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in gains.items()
    )


def summary_rows(record: Mapping) -> list[dict]:
    """A row per controller: its tuned gains, and Mz [mrad] and the roughness ratio on the
    held-out seeds (mean ± std) at its defaults and tuned, and on the second reference."""
    rows = []
    for name, e in record["controllers"].items():
        tuned = e.get("heldout")
        best = e.get("best")
        rows.append(
            {
                "controller": name,
                "learns": "yes" if e["learns"] else "",
                "gains": _gains_text(best["gains"] if best else None) if e["space"] else "(none)",
                "default Mz": _mean_spread(e["defaults"].get("heldout"), "Mz", MRAD),
                "default ρ": _mean_spread(e["defaults"].get("heldout"), "roughness_ratio"),
                "tuned Mz": _mean_spread(tuned, "Mz", MRAD) if best else "no trial within",
                "tuned ρ": _mean_spread(tuned, "roughness_ratio") if best else "–",
                "tuned Mz, 2nd ref.": _mean_spread(e.get("second_reference"), "Mz", MRAD),
            }
        )
    return rows


def summary_text(record: Mapping) -> str:
    """The summary table as text (what the command line prints): a row per controller,
    then each controller's tuned gains on a line of its own."""
    rows = summary_rows(record)
    gains = {r["controller"]: r.pop("gains") for r in rows}
    keys = list(rows[0]) if rows else []
    widths = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in keys}
    head = "  ".join(f"{k:<{widths[k]}}" for k in keys)
    lines = [head, "-" * len(head)]
    lines += ["  ".join(f"{str(r[k]):<{widths[k]}}" for k in keys) for r in rows]
    lines.append(f"Mz in mrad, mean ± std over the held-out seeds; ρ ≤ {record['budget']:g}")
    lines += [f"tuned gains of {name}: {text}" for name, text in gains.items() if text != "(none)"]
    return "\n".join(lines)


def facts(record: Mapping) -> list[str]:
    """The settings of a tuning, one phrase each."""
    sensor = record.get("sensor")
    seeds = record.get("heldout_seeds") or []
    return [
        f"arm {record['arm']}",
        f"budget ρ ≤ {record['budget']:g} × pd's roughness",
        f"{record['duration']:g} s runs, Mz over the last {record['window']:g} s",
        "realistic-type sensing" if sensor else "ideal sensing",
        f"tuning noise seed {record['seed']}, held-out seeds {', '.join(map(str, seeds))}",
        f"learners judged at episode {record['episodes']}",
        f"studies in {record['storage']}",
    ]


def write_tuning_report(
    out_dir: str | Path, record: Mapping, figures: Sequence[str | Path] = ()
) -> Path:
    """``out_dir/report.html``: the rule, the settings, the summary table (Mz in mrad and
    the roughness ratio ρ, mean ± std over the held-out seeds), each controller's search
    space and best gains, and ``figures`` (embedded PNGs). The page fetches nothing."""
    out_dir = Path(out_dir)
    heading = f"Tuning on {record['arm']}"
    body = [
        f"<h1>{html.escape(heading)}</h1>",
        '<p class="facts">' + " &middot; ".join(html.escape(f) for f in facts(record)) + "</p>",
        f"<p>{html.escape(record['rule'])}.</p>",
        "<h2>Defaults against tuned, on held-out noise seeds</h2>",
        "<p class='caption'>Mz [mrad] and the roughness ratio ρ [1]: mean ± standard "
        "deviation over the held-out seeds; the last column on the second reference.</p>",
    ]
    rows = summary_rows(record)
    if rows:
        keys = list(rows[0])
        body.append(
            "<table><thead><tr>"
            + "".join(f'<th class="name">{html.escape(k)}</th>' for k in keys)
            + "</tr></thead><tbody>"
        )
        for r in rows:
            body.append(
                "<tr>" + "".join(f'<td class="name">{html.escape(str(r[k]))}</td>' for k in keys)
            )
        body.append("</tbody></table>")
    body.append("<h2>Search spaces</h2>")
    for name, e in record["controllers"].items():
        if not e["space"]:
            continue
        done = sum(r["Mz"] is not None for r in e["trials"])
        body.append(
            f"<h3>{html.escape(name)}</h3><p>{len(e['trials'])} trials, {done} finished</p>"
            "<table><thead><tr><th class='name'>gain</th><th class='name'>meaning</th>"
            "<th>low</th><th>high</th><th>default</th><th>best</th></tr></thead><tbody>"
        )
        best = (e.get("best") or {}).get("gains", {})
        for d in e["space"]:
            default = e["defaults"]["gains"].get(d["name"])
            numbers = (d["low"], d["high"], default, best.get(d["name"], math.nan))
            body.append(
                f"<tr><td class='name'>{html.escape(d['name'])} [{html.escape(d['unit'])}]</td>"
                f"<td class='name'>{html.escape(d['meaning'])}</td>"
                + "".join(f"<td>{format_number(x)}</td>" for x in numbers)
                + "</tr>"
            )
        body.append("</tbody></table>")
    files = [f for f in ("tuning.json", "tuned.toml") if (out_dir / f).is_file()]
    body += [files_html(files), "<h2>Figures</h2>"]
    body += [figure_html(Path(fig)) for fig in figures if Path(fig).is_file()]
    return write_page(out_dir / REPORT, heading, body)


def write_tuning_outputs(out_dir: str | Path, record: Mapping) -> list[Path]:
    """The three figures and report.html of a tuning in ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    drawn = []
    if _searched(record):
        drawn = [
            plot_history(record, out_dir / FIGURES[0]),
            plot_pareto(record, out_dir / FIGURES[1]),
            plot_importances(record, out_dir / FIGURES[2]),
        ]
    return [*drawn, write_tuning_report(out_dir, record, drawn)]


# --------------------------------------------------------------------------- the arena, tuned


def plot_budget_front(by_budget: Mapping[float, Mapping], path: str | Path, title: str) -> Path:
    """One arm's tuned arena: for each controller, its mean held-out Mz [mrad] against its
    mean roughness ratio at each budget (a point per budget, joined), and its defaults
    (a hollow marker); the budgets as dashed lines."""
    budgets = sorted(by_budget)
    first = by_budget[budgets[0]]
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for i, name in enumerate(first["controllers"]):
            points = []
            for b in budgets:
                e = by_budget[b]["controllers"].get(name)
                stats = (e or {}).get("heldout") or {}
                mz, rho = stats.get("Mz_stats", {}), stats.get("roughness_ratio_stats", {})
                if e and e.get("best") and mz.get("mean") is not None:
                    points.append((rho["mean"], MRAD * mz["mean"]))
            color = f"C{i % 10}"
            if points:
                ax.plot(*zip(*points, strict=True), "-o", ms=4, color=color, label=name)
            d = (first["controllers"][name]["defaults"].get("heldout") or {}).get("Mz_stats", {})
            r = (first["controllers"][name]["defaults"].get("heldout") or {}).get(
                "roughness_ratio_stats", {}
            )
            if d.get("mean") is not None and r.get("mean") is not None:
                ax.plot([r["mean"]], [MRAD * d["mean"]], "o", ms=6, mfc="none", color=color)
        for b in budgets:
            ax.axvline(b, color="0.5", ls="--", lw=0.8)
            ax.annotate(
                f"ρ ≤ {b:g}",
                (b, 1.0),
                xycoords=("data", "axes fraction"),
                ha="right",
                va="top",
                rotation=90,
                fontsize=7,
                color="0.4",
            )
        ax.set_xlim(0, max(budgets) * 1.1)
        _plain_log(ax)
        ax.set_xlabel("roughness ratio to pd, worst joint, held-out mean [1]")
        ax.set_ylabel("Mz, worst joint, held-out mean [mrad]")
        ax.set_title(
            f"{title}: tuned at budgets {', '.join(f'{b:g}' for b in budgets)} (hollow: defaults)"
        )
        ax.legend(loc="center right", ncol=2)
        return save_figure(fig, path)


def _pm(mean: float, std: float, scale: float = 1.0) -> str:
    return "–" if not math.isfinite(mean) else f"{scale * mean:.3g} ± {scale * std:.2g}"


def ranking_markdown(rankings: Mapping[str, Sequence[Mapping]], budget: float, titles=None) -> str:
    """The tuned arena as Markdown: per arm, the controllers best first at ``budget``,
    each with its tuned gains, Mz [mrad] and ρ (mean ± std over the held-out seeds), and
    its Mz at its defaults."""
    titles = titles or {}
    out = [
        f"## Tuned: every controller at its best with ρ ≤ {budget:g} (realistic sensing)",
        "",
        "Mz [mrad] and the roughness ratio ρ: mean ± std over the held-out noise seeds.",
        "",
    ]
    for arm, rows in rankings.items():
        out += [
            f"### {titles.get(arm, arm)}",
            "",
            "| rank | controller | Mz tuned | ρ tuned | Mz at defaults | tuned gains |",
            "|---:|---|---:|---:|---:|---|",
        ]
        for rank, r in enumerate(rows, start=1):
            out.append(
                f"| {rank} | {r['controller']} | {_pm(r['Mz'], r['Mz_std'], MRAD)} | "
                f"{_pm(r['roughness_ratio'], r['roughness_ratio_std'])} | "
                f"{_pm(r['default_Mz'], r['default_Mz_std'], MRAD)} | "
                f"{_gains_text(r['gains']) if r['gains'] else '(none)'} |"
            )
        out.append("")
    return "\n".join(out)

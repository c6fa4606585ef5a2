"""One page per results folder: ``report.html`` with the metrics, the figures and the playbacks.

It reads ``metrics.json`` in any of the project's layouts (``runs`` at the top, as written
by ``dobac-pin simulate`` and the paper scenarios, or per arm under ``arms``, as written by
the any-arm scenario), shows Mz, mu and sigma per joint for every run, each joint with its
unit (and the paper's Mz where the file carries it), the warnings the runs raised, embeds
every PNG figure of the folder as a data URI, and links the playback HTML files. The page
fetches nothing.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from ..exceptions import DobacError
from ..io import write_atomic
from ..plant.engines import engine_text
from ..sim import result_file
from .learning import learning_html

REPORT = "report.html"
INDICES = (("Mz", "max |z1|"), ("mu", "mean |z1|"), ("sigma", "std |z1|"))
# The estimate's error, a fraction (no unit): RMS of (f_hat + xi_hat) - (f + d) over RMS of f + d.
ESTIMATE = ("estimate_rel_rms", "relative RMS error of the estimate f̂ + ξ̂ of f + d")
# The figures in the paper's order (Fig. 2 tracking, 3 errors, 4-5 estimates, 6 inputs,
# then the learning and the payload study's), by the start of their file names; others after.
FIGURE_ORDER = ("tracking", "errors", "estimate", "inputs", "learning", "mz_vs_payload")
# A run's Mz this many times the paper's (or more) is flagged, with the page that says why.
FLAG_RATIO = 1.5
WHY_PAGE = "reproduction.md"
WHY_ANCHOR = "where-the-numbers-differ-and-why"

PAGE_STYLE = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #222;
       margin: 24px auto; max-width: 1180px; padding: 0 16px; }
h1 { font-size: 22px; margin-bottom: 4px; }
h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; padding-bottom: 3px; }
h3 { font-size: 15px; margin: 18px 0 6px; }
.facts { color: #555; }
table { border-collapse: collapse; margin: 6px 0 14px; font-variant-numeric: tabular-nums; }
th, td { padding: 3px 9px; border-bottom: 1px solid #e4e4e4; text-align: right; }
th { background: #f3f4f6; font-weight: 600; }
td.name, th.name { text-align: left; }
p.caption { margin: 14px 0 2px; }
td.paper { color: #666; }
span.paper { display: block; color: #666; font-size: 12px; }
a.flag { color: #b00; font-weight: 600; text-decoration: none; }
td.error { color: #b00; text-align: left; }
ul.warnings li { color: #8a5a00; margin: 3px 0; }
figure { margin: 14px 0 24px; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { color: #555; font-size: 13px; }
ul.files li { margin: 3px 0; }
"""


def format_number(x) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return html.escape(str(x))
    return "&ndash;" if not math.isfinite(v) else f"{v:.4g}"


def _joint_names(rec: Mapping, out_dir: Path, n: int) -> list[str]:
    """Joint names of a run, from its .npz header when the folder has it."""
    file = rec.get("file")
    if file and (out_dir / file).is_file():
        try:
            names = result_file.read(out_dir / file, arrays=False)[0]["joint_names"]
            if len(names) == n:
                return list(names)
        except DobacError:  # a damaged or foreign file: the table still shows
            pass
    return [f"joint {j + 1}" for j in range(n)]


def run_groups(metrics: Mapping) -> list[tuple[str, Mapping, Mapping]]:
    """(title, runs, context) for each table the metrics call for."""
    if isinstance(metrics.get("runs"), Mapping):
        return [("", metrics["runs"], metrics)]
    groups = []
    for robot, rec in (metrics.get("arms") or {}).items():
        if isinstance(rec, Mapping) and isinstance(rec.get("runs"), Mapping):
            locked = rec.get("locked") or []
            title = robot + (f" (locked: {', '.join(locked)})" if locked else "")
            groups.append((title, rec["runs"], rec))
    return groups


def _paper_mz(metrics: Mapping, rec: Mapping):
    """The paper's Mz of the run's controller, where the run is the paper's: the same
    duration and metric window (a 2 s run's Mz over 1 s is no match for the paper's last
    20 s of 40, and is not put beside it)."""
    paper = metrics.get("paper")
    if not (isinstance(paper, Mapping) and isinstance(paper.get("Mz"), Mapping)):
        return None
    for key in ("duration_s", "window_s"):
        if key in paper and metrics.get(key) != paper[key]:
            return None
    return paper["Mz"].get(rec.get("controller", ""))


def _why_link() -> str:
    """The page that explains where the numbers differ from the paper's: the repository's
    docs/reproduction.md beside the package when it is there (a source checkout), else its
    name."""
    page = Path(__file__).resolve().parents[2] / "docs" / WHY_PAGE
    return f"{page.as_uri()}#{WHY_ANCHOR}" if page.is_file() else f"docs/{WHY_PAGE}#{WHY_ANCHOR}"


def _mz_cell(value, ref) -> str:
    """A run's Mz of one joint, with the paper's, their ratio, and a flag where it is
    FLAG_RATIO or more."""
    if ref is None:
        return f"<td>{format_number(value)}</td>"
    try:
        ratio = float(value) / float(ref)
    except (TypeError, ValueError, ZeroDivisionError):
        return (
            f"<td>{format_number(value)}<span class='paper'>paper {format_number(ref)}</span></td>"
        )
    flag = ""
    if math.isfinite(ratio) and ratio >= FLAG_RATIO:
        flag = (
            f' <a class="flag" href="{html.escape(_why_link(), quote=True)}" '
            f'title="{ratio:.2g} times the paper: see why">&#9873; why</a>'
        )
    return (
        f"<td>{format_number(value)}<span class='paper'>paper {format_number(ref)} &middot; "
        f"&times;{ratio:.2g}{flag}</span></td>"
    )


def _tables(title: str, runs: Mapping, context: Mapping, metrics: Mapping, out_dir: Path) -> str:
    good = {k: v for k, v in runs.items() if isinstance(v, Mapping) and "Mz" in v}
    bad = {k: v for k, v in runs.items() if isinstance(v, Mapping) and "Mz" not in v}
    parts = [f"<h3>{html.escape(title)}</h3>"] if title else []
    if good:
        first = next(iter(good.values()))
        n = len(first["Mz"])
        joints = first.get("joints") or context.get("joints") or _joint_names(first, out_dir, n)
        joints = list(joints) if len(joints) == n else [f"joint {j + 1}" for j in range(n)]
        payload = any("payload_kg" in r for r in good.values())
        paper = any(_paper_mz(metrics, r) is not None for r in good.values())
        for key, what in INDICES:
            units = list((first.get("units") or {}).get(key) or [])
            units = units if len(units) == n else ["rad"] * n
            head = ['<th class="name">run</th>']
            if payload:
                head.append("<th>payload [kg]</th>")
            same = len(set(units)) == 1  # then the unit is in the caption, else by joint
            head += [
                f"<th>{html.escape(j if same else f'{j} [{u}]')}</th>"
                for j, u in zip(joints, units, strict=True)
            ]
            if key == "Mz":
                head.append("<th>saturated</th>")
            rows = []
            for name, rec in good.items():
                cells = [f'<td class="name">{html.escape(str(name))}</td>']
                if payload:
                    cells.append(f"<td>{format_number(rec.get('payload_kg', ''))}</td>")
                values = list(rec.get(key, []))[:n]
                values += [""] * (n - len(values))
                ref = _paper_mz(metrics, rec) if key == "Mz" and paper else None
                refs = list(ref)[:n] + [None] * (n - len(ref)) if ref is not None else [None] * n
                cells += [_mz_cell(v, r) for v, r in zip(values, refs, strict=True)]
                if key == "Mz":
                    sat = rec.get("saturated_fraction")
                    cells.append(f"<td>{'' if sat is None else f'{100 * float(sat):.2g} %'}</td>")
                rows.append("<tr>" + "".join(cells) + "</tr>")
            parts.append(
                f'<p class="caption"><b>{key}</b>{f" [{html.escape(units[0])}]" if same else ""}, '
                f"{what} over the metric window</p>"
                "<table><thead><tr>"
                + "".join(head)
                + "</tr></thead><tbody>"
                + "\n".join(rows)
                + "</tbody></table>"
            )
    if any(ESTIMATE[0] in r for r in good.values()):
        parts.append(_estimate_table(good, joints))
    for name, rec in bad.items():
        msg = rec.get("error", "no indices recorded")
        parts.append(
            f'<table><tr><td class="name">{html.escape(str(name))}</td>'
            f'<td class="error">{html.escape(str(msg))}</td></tr></table>'
        )
    return "\n".join(parts)


def _estimate_table(runs: Mapping, joints: list[str]) -> str:
    """The estimate's relative RMS error per joint (a fraction: 0 exact, 1 no estimate)."""
    key, what = ESTIMATE
    n = len(joints)
    head = '<th class="name">run</th>' + "".join(f"<th>{html.escape(j)}</th>" for j in joints)
    rows = []
    for name, rec in runs.items():
        values = list(rec.get(key) or [])[:n]
        cells = "".join(f"<td>{format_number(v)}</td>" for v in values + [""] * (n - len(values)))
        rows.append(f'<tr><td class="name">{html.escape(str(name))}</td>{cells}</tr>')
    return (
        f'<p class="caption"><b>estimate error</b> (a fraction: 0 exact, 1 no estimate), '
        f"{html.escape(what)} over the metric window</p><table><thead><tr>{head}</tr></thead>"
        "<tbody>" + "\n".join(rows) + "</tbody></table>"
    )


def _figure_rank(path: Path) -> tuple[int, str]:
    """Where a figure goes: the paper's order (FIGURE_ORDER), then by name."""
    for rank, stem in enumerate(FIGURE_ORDER):
        if path.stem.startswith(stem):
            return rank, path.name
    return len(FIGURE_ORDER), path.name


def _warnings(metrics: Mapping) -> str:
    """The warnings metrics.json records (``warnings``: {category, message}), or ""."""
    items = metrics.get("warnings")
    items = [w for w in items if isinstance(w, Mapping)] if isinstance(items, list) else []
    if not items:
        return ""
    rows = [
        f"<li><b>{html.escape(str(w.get('category', 'warning')))}</b>: "
        f"{html.escape(str(w.get('message', '')))}</li>"
        for w in items
    ]
    return "<h2>Warnings</h2><ul class='warnings'>" + "\n".join(rows) + "</ul>"


def _facts(metrics: Mapping) -> str:
    facts = []
    for key, label, unit in (
        ("scenario", "scenario", ""),
        ("robot", "robot", ""),
        ("duration_s", "duration", " s"),
        ("window_s", "metric window", " s"),
        ("dt_s", "control period", " s"),
    ):
        if key in metrics:
            value = metrics[key]
            shown = (
                format_number(value) if isinstance(value, (int, float)) else html.escape(str(value))
            )
            facts.append(f"{label} {shown}{unit}")
    engine = metrics.get("engine")
    if isinstance(engine, Mapping) and {"name", "version", "integrator"} <= set(engine):
        facts.append(html.escape(engine_text(engine)))  # (older metrics.json: none)
    return " &middot; ".join(facts)


def data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def figure_html(path: Path) -> str:
    """A PNG figure embedded in a page (as a data URI), captioned with its file's name."""
    return (
        f'<figure><img src="{data_uri(path)}" alt="{html.escape(path.stem, quote=True)}">'
        f"<figcaption>{html.escape(path.name)}</figcaption></figure>"
    )


def files_html(names) -> str:
    """A list of links to the files ``names`` beside the page."""
    links = "".join(
        f'<li><a href="{html.escape(n, quote=True)}">{html.escape(n)}</a></li>' for n in names
    )
    return f"<h2>Files</h2><ul class='files'>{links}</ul>"


def write_page(target: Path, heading: str, body: list[str]) -> Path:
    """A self-contained page of ``body`` (HTML blocks) under the title ``heading`` (text),
    in the reports' style, written atomically to ``target``."""
    page = (
        f'<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(heading)}</title>\n<style>{PAGE_STYLE}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )
    return write_atomic(target, lambda f: f.write(page.encode("utf-8")))


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 1e6:.1f} MB" if n >= 1e6 else f"{n / 1e3:.0f} kB"


def load_metrics(out_dir: str | Path) -> dict | None:
    """``out_dir/metrics.json``, or None when the folder has none."""
    path = Path(out_dir) / "metrics.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DobacError(f"{path} is not readable JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise DobacError(f"{path} does not hold a JSON object")
    return data


def write_report(
    out_dir: str | Path, playbacks: Iterable[str | Path] = (), title: str | None = None
) -> Path:
    """Write ``out_dir/report.html``: metrics, figures (embedded) and links to the playbacks
    (every .html file in the folder, and ``playbacks`` wherever they are)."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise DobacError(f"no results folder at {out_dir}")
    metrics = load_metrics(out_dir)
    target = out_dir / REPORT
    name = (metrics or {}).get("scenario") or (metrics or {}).get("robot") or out_dir.resolve().name
    heading = title or f"Results: {name}"

    body = [
        f"<h1>{html.escape(heading)}</h1>",
        f'<p class="facts">{html.escape(str(out_dir))}'
        + (f" &middot; {_facts(metrics)}" if metrics else "")
        + "</p>",
    ]

    body.append("<h2>Tracking indices</h2>")
    if metrics is None:
        body.append("<p>No metrics.json in this folder.</p>")
    else:
        groups = run_groups(metrics)
        if not groups:
            body.append("<p>metrics.json has no runs with tracking indices.</p>")
        for group_title, runs, context in groups:
            body.append(_tables(group_title, runs, context, metrics, out_dir))

    body.append(learning_html([(title, runs) for title, runs, _ in run_groups(metrics or {})]))
    body.append(_warnings(metrics or {}))

    links: dict[Path, None] = {}
    for p in sorted(out_dir.glob("*.html")):
        if p.name != REPORT:
            links[p.resolve()] = None
    for p in playbacks:
        if Path(p).is_file():
            links[Path(p).resolve()] = None
    body.append("<h2>Playback</h2>")
    if links:
        items = []
        for p in links:
            rel = os.path.relpath(p, out_dir.resolve())
            href = html.escape(Path(rel).as_posix(), quote=True)
            items.append(
                f'<li><a href="{href}">{html.escape(p.stem)}</a> '
                f'<span class="facts">({_size(p)}, opens offline)</span></li>'
            )
        body.append('<ul class="files">' + "\n".join(items) + "</ul>")
    else:
        body.append(
            "<p>No playback files (write them with <code>dobac-pin play RESULT.npz</code> "
            "or <code>--html</code>).</p>"
        )

    figures = sorted(out_dir.glob("*.png"), key=_figure_rank)
    body.append("<h2>Figures</h2>")
    if not figures:
        body.append("<p>No figures in this folder.</p>")
    body += [figure_html(fig) for fig in figures]

    results = sorted(out_dir.glob("*.npz"))
    if results:
        body.append(
            "<h2>Result files</h2><ul class='files'>"
            + "".join(
                f'<li><a href="{html.escape(p.name, quote=True)}">{html.escape(p.name)}</a> '
                f"<span class='facts'>({_size(p)}: <code>dobac-pin play {html.escape(p.name)}"
                "</code> plays it)</span></li>"
                for p in results
            )
            + "</ul>"
        )

    return write_page(target, heading, body)

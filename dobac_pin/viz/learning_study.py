"""The learning study's record (``dobac_pin.studies.learning_study``) as text tables and a
page: each learner's curve (first, last and best episode, last over best) and, per test
reference, where it lies against the trained box and each learner's Mz from its trained
state and from zero, beside the peers'.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from pathlib import Path

from .report import figure_html, write_page

PAGE = "report.html"
RECORD = "learning.json"


def _num(value, spec: str = ".4g") -> str:
    return format(value, spec) if isinstance(value, int | float) and math.isfinite(value) else "-"


def curve_rows(record: Mapping) -> list[list[str]]:
    """A row per learner: name, Mz of the first and the last episode, the best (and its
    episode), last / best."""
    rows = []
    for name, rec in record["learners"].items():
        curve = rec["curve"]
        mz = [r.get("Mz_max") for r in curve]
        best = rec["best_episode"]
        rows.append(
            [
                name,
                _num(mz[0]),
                _num(mz[-1]),
                f"{_num(mz[best - 1])} ({best})",
                _num(rec["final_over_best"], ".3f"),
            ]
        )
    return rows


TRANSFER_NOTE = (
    "mean Mz [rad or m] over the held-out seeds; trained / zero below 1: the trained state "
    "helps on this reference; ahead of the best other: the least, over every other run "
    "(another learner trained, a peer), of its Mz over this learner's trained Mz (above 1: "
    "ahead of them all by that factor)"
)
CURVE_HEADS = ("controller", "Mz ep 1", "Mz last", "best (episode)", "last / best")
TRANSFER_HEADS = (
    "reference",
    "box",
    "run",
    "Mz trained",
    "Mz from zero",
    "trained / zero",
    "ahead of the best other",
)


def _box(box: Mapping) -> str:
    where = box["where"]
    share = box["outside_fraction"]
    amp, speed = box.get("amplitude_ratio"), box.get("speed_ratio")
    return (
        f"{where} ({100 * share:.0f} % out; x{_num(amp, '.2g')} amplitude, "
        f"x{_num(speed, '.2g')} speed)"
    )


def _ahead(ratios: Mapping) -> str:
    """The least of a learner's ratios (another's Mz over its own), with whose: above 1,
    the learner is ahead of every other by that factor."""
    known = {k: v for k, v in ratios.items() if isinstance(v, int | float)}
    if not known:
        return ""
    other = min(known, key=known.get)
    return f"x{known[other]:.2f} ({other})"


def transfer_rows(record: Mapping) -> list[list[str]]:
    """A row per test reference and run: the reference, its place against the box (the
    fraction of its samples out, its amplitude and speed against the training's), the
    run, its mean Mz over the held-out seeds from the trained state and from zero, and
    their ratio; a peer's row has its Mz from zero alone."""
    rows = []
    for label, test in record["tests"].items():
        first = True
        for name, rec in test["learners"].items():
            head = [label, _box(test["box"])] if first else ["", ""]
            first = False
            if "error" in rec:
                rows.append([*head, name, rec["error"], "", "", ""])
                continue
            rows.append(
                [
                    *head,
                    name,
                    _num(rec["mean_trained"]),
                    _num(rec["mean_zero"]),
                    _num(rec["trained_over_zero"], ".3f")
                    + (" (refused: from zero)" if any(rec.get("refused", ())) else ""),
                    _ahead(test.get("ahead", {}).get(name, {})),
                ]
            )
        for name, rec in test["peers"].items():
            head = [label, _box(test["box"])] if first else ["", ""]
            first = False
            rows.append([*head, f"{name} (peer)", "", _num(rec["mean"]), "", ""])
    return rows


def _text(heads, rows) -> str:
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(heads)
    ]
    line = "  ".join(h.ljust(w) for h, w in zip(heads, widths, strict=True))
    out = [line, "-" * len(line)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def summary_text(record: Mapping) -> str:
    """The study as two text tables: the learning curves, then the transfer."""
    seeds = record["heldout_seeds"]
    seeds_text = ", ".join(str(s) for s in seeds) if seeds != [None] else "none (ideal sensing)"
    return (
        f"{record['robot']}: {record['episodes']} episode(s) of {record['duration_s']:g} s, "
        f"Mz [rad or m] = worst joint's max |z1| over the last {record['window_s']:g} s\n"
        + _text(CURVE_HEADS, curve_rows(record))
        + f"\n\ntransfer: one run per held-out seed ({seeds_text}); {TRANSFER_NOTE}\n"
        + _text(TRANSFER_HEADS, transfer_rows(record))
    )


NAMES = ("controller", "reference", "box", "run", "ahead of the best other")  # text columns


def _html_table(heads, rows) -> str:
    kind = [' class="name"' if h in NAMES else "" for h in heads]
    head = "".join(f"<th{k}>{html.escape(h)}</th>" for h, k in zip(heads, kind, strict=True))
    body = "".join(
        "<tr>"
        + "".join(f"<td{k}>{html.escape(c)}</td>" for c, k in zip(r, kind, strict=True))
        + "</tr>"
        for r in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_study_page(out_dir: str | Path, record: Mapping, figures: list[Path]) -> Path:
    """``out_dir/report.html``: the study's tables and its figures."""
    out_dir = Path(out_dir)
    heading = f"Learning study: {record['robot']}"
    body = [
        f"<h1>{html.escape(heading)}</h1>",
        f'<p class="facts">{record["episodes"]} episode(s) of {record["duration_s"]:g} s, '
        f"indices over the last {record['window_s']:g} s; held-out noise seeds "
        f"{html.escape(str(record['heldout_seeds']))}; the trained box: each joint's range "
        "of s and s' over the training reference, a test reference inside it when none of "
        f"its samples leaves it by more than {100 * record['tolerance']:g} % of its width</p>",
        "<h2>Learning curves</h2>",
        _html_table(CURVE_HEADS, curve_rows(record)),
        "<h2>Transfer</h2>",
        f'<p class="caption">{html.escape(TRANSFER_NOTE)}</p>',
        _html_table(TRANSFER_HEADS, transfer_rows(record)),
        "<h2>Figures</h2>",
        *(figure_html(p) for p in figures),
    ]
    return write_page(out_dir / PAGE, heading, body)

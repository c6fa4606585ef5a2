"""Text tables and figure opening shared by the scenarios and the command line."""

from __future__ import annotations

import os
import sys
import webbrowser
from collections.abc import Iterable, Mapping
from pathlib import Path


def fmt_vector(values: Iterable[float], spec: str = ".4g") -> str:
    return "(" + ", ".join(format(x, spec) for x in values) + ")"


def metrics_table(runs: Mapping[str, dict], paper: Mapping[str, Iterable[float]] | None = None) -> str:
    """One line per run: Mz, mu, sigma per joint, and the paper's Mz beside it."""
    head = f"{'run':<22} {'Mz [rad]':<26} {'mu [rad]':<26} {'sigma [rad]':<26}"
    if paper:
        head += " paper Mz [rad]"
    lines = [head, "-" * len(head)]
    for name, rec in runs.items():
        line = (
            f"{name:<22} {fmt_vector(rec['Mz']):<26} {fmt_vector(rec['mu']):<26} "
            f"{fmt_vector(rec['sigma']):<26}"
        )
        if paper and rec.get("controller") in paper:
            line += " " + fmt_vector(paper[rec["controller"]])
        lines.append(line)
    return "\n".join(lines)


def has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )


def show(paths: Iterable[Path]) -> None:
    """Open written figures in the desktop's viewer; says so when there is no display."""
    paths = list(paths)
    if not has_display():
        print(f"(no display: {len(paths)} figure(s) written, not shown)")
        return
    for p in paths:
        webbrowser.open(Path(p).resolve().as_uri())

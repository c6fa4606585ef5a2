"""Helpers of the figure and unit tests: a URDF with a prismatic joint, a CLI run, and the
matplotlib figures a call writes, kept for inspection."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import dobac_pin.viz.plots as plots
from dobac_pin.cli import main

SLIDER = Path(__file__).parent / "data" / "slider_arm.urdf"


def slider_urdf(folder: Path, effort: float = 50.0) -> Path:
    """The revolute-prismatic test arm with ``effort`` [N m, N] as both joints' limit."""
    path = folder / f"slider_arm_{effort:g}.urdf"
    text = SLIDER.read_text().replace("EFFORT_YAW", f"{effort:g}")
    path.write_text(text.replace("EFFORT_SLIDE", f"{effort:g}"))
    return path


def simulate(robot: str | Path, out: Path, *extra: str) -> tuple[int, str, str, dict]:
    """``dobac-pin simulate --robot ROBOT --out OUT --quiet EXTRA``:
    (exit status, stdout, stderr, metrics.json)."""
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["simulate", "--robot", str(robot), "--out", str(out), "--quiet", *extra])
    metrics = json.loads((out / "metrics.json").read_text()) if code in (0, 1) else {}
    return code, stdout.getvalue(), stderr.getvalue(), metrics


class Captured(dict):
    """The figures saved while installed, by file name (``Captured.install(monkeypatch)``)."""

    @classmethod
    def install(cls, monkeypatch) -> Captured:
        figures = cls()
        save = plots.save_figure

        def keep(fig, path):
            figures[Path(path).name] = fig
            return save(fig, path)

        monkeypatch.setattr(plots, "save_figure", keep)
        # figures drawn here, not in forked processes (plots.draw), to be kept
        monkeypatch.setattr(plots, "fork_map", lambda fn, items, workers=None: list(map(fn, items)))
        return figures


def ylabels(fig) -> list[str]:
    """The y labels of the figure's axes, in order."""
    return [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]

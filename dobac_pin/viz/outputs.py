"""A run's outputs, written in one place: the commands that simulate (``simulate``, the
paper's studies) write their metrics, figures, playbacks and report through
:func:`write_run_outputs`, in that order, into a folder made for them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import ConfigError
from ..io import write_json
from ..model.arm import Arm
from ..sim.result import SimulationResult
from .report import write_report

METRICS = "metrics.json"
PLAYBACK = "playback.html"  # a folder's one playback page of several runs


@dataclass
class RunOutputs:
    """What :func:`write_run_outputs` wrote.

    Attributes:
        metrics: The metrics file, or None when none was given to write.
        figures: The figures drawn.
        playback: The one playback page of every run (None: none asked for, or no run).
        played: The runs that page plays, by name, in its list's order.
        report: The folder's ``report.html``.
    """

    metrics: Path | None
    figures: list[Path] = field(default_factory=list)
    playback: Path | None = None
    played: list[str] = field(default_factory=list)
    report: Path | None = None


def write_playback(
    results: Mapping[str, SimulationResult], arm: Arm, target: Path, fps: float = 30.0
) -> Path:
    """The offline playback page of ``results`` (by name), one page for every run with the
    meshes once (:func:`~dobac_pin.viz.playback.write_html_runs`), at ``target`` (a file,
    or a folder: :func:`~dobac_pin.viz.playback.playback_path`); a file that cannot be
    written is a ConfigError naming it."""
    from .playback import playback_path, write_html_runs  # (meshcat's scene: only here)

    path = playback_path(target, list(results))
    try:
        return write_html_runs(results, arm, path, fps=fps)
    except OSError as exc:
        raise ConfigError(
            "--html", str(path), f"cannot be written ({exc.strerror or exc})"
        ) from None


def write_run_outputs(
    out_dir: str | Path,
    results: Mapping[str, SimulationResult],
    arm: Arm,
    *,
    metrics: dict | None = None,
    figures: Callable[[], list[Path]] | None = None,
    playback: str | Path | None = None,
    fps: float = 30.0,
) -> RunOutputs:
    """Write a folder's outputs of ``results`` (runs of ``arm``).

    Args:
        out_dir: The output folder (it exists).
        results: The runs to play back, by name (those that did not diverge).
        arm: The arm they ran on.
        metrics: What to write as ``out_dir/metrics.json`` (None: it is written already).
        figures: Draws the command's figures into the folder, returning their paths.
        playback: Where the one playback page of the runs goes
            (:func:`~dobac_pin.viz.playback.playback_path`: a folder, or a file name),
            None for none.
        fps: The playback's frame rate [1/s].

    Returns:
        :class:`RunOutputs`: the files written; the report, last, links the playbacks
        (its page) and embeds the folder's figures.
    """
    out_dir = Path(out_dir)
    written = RunOutputs(write_json(out_dir / METRICS, metrics) if metrics is not None else None)
    if figures is not None:
        written.figures = list(figures())
    if playback is not None and results:
        written.playback = write_playback(results, arm, Path(playback), fps)
        written.played = list(results)
    playbacks = [] if written.playback is None else [written.playback]
    written.report = write_report(out_dir, playbacks=playbacks)
    return written

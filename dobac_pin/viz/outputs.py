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


@dataclass
class RunOutputs:
    """What :func:`write_run_outputs` wrote.

    Attributes:
        metrics: The metrics file, or None when none was given to write.
        figures: The figures drawn.
        playbacks: Each run's playback page, by run name.
        report: The folder's ``report.html``.
    """

    metrics: Path | None
    figures: list[Path] = field(default_factory=list)
    playbacks: dict[str, Path] = field(default_factory=dict)
    report: Path | None = None


def write_playback(result: SimulationResult, arm: Arm, path: Path, fps: float = 30.0) -> Path:
    """One run's offline playback page at ``path`` (:func:`~dobac_pin.viz.playback.write_html`);
    a file that cannot be written is a ConfigError naming it."""
    from .playback import write_html  # (meshcat's scene: only for a playback)

    try:
        return write_html(result, arm, path, fps=fps)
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
        playback: Where the playback pages go (:func:`~dobac_pin.viz.playback.run_paths`:
            a folder, or a file name), None for none.
        fps: The playback's frame rate [1/s].

    Returns:
        :class:`RunOutputs`: the files written; the report, last, links the playbacks
        and embeds the folder's figures.
    """
    from .playback import run_paths  # (meshcat's scene: only for a playback)

    out_dir = Path(out_dir)
    written = RunOutputs(write_json(out_dir / METRICS, metrics) if metrics is not None else None)
    if figures is not None:
        written.figures = list(figures())
    if playback is not None and results:
        for name, path in run_paths(Path(playback), list(results)).items():
            written.playbacks[name] = write_playback(results[name], arm, path, fps)
    written.report = write_report(out_dir, playbacks=written.playbacks.values())
    return written

"""What the actor learned, drawn against what it is meant to carry: the actor's map
``f_hat`` along the trajectory against the true lumped term ``f + d``
(``SimulationResult.lumped_true``), per joint, for a learning controller's last episode
(and its first, when given), over the same window as the metrics.

A learner whose actor carries the lumped term draws its ``f_hat`` on the black truth; one
whose observer carries it (Controller 1 at the paper's gains) draws a line near zero. The
figure says, per joint, the residual's RMS over the truth's, ``RMS(f_hat - (f + d)) /
RMS(f + d)``: 0 when the actor has learned the truth, 1 when it has learned nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.registry import ALIASES, REGISTRY
from ..sim.metrics import result_units, unit_of, window_mask
from ..sim.result import SimulationResult

FIGURE = "learning_map.png"
MAX_JOINTS = 12  # joints drawn at most: those with the largest true f + d
FIRST_COLOR = "#8c8c8c"  # the first episode's map, under the last's colour


@dataclass(frozen=True)
class LearnedMap:
    """One episode's learned map, as the figure draws it: the sample times ``t`` [s], the
    actor's ``f_hat`` and the true ``truth`` = f + d, each (n, nv) [rad/s^2 or m/s^2], over
    the window."""

    t: np.ndarray
    f_hat: np.ndarray
    truth: np.ndarray

    @classmethod
    def of(cls, result: SimulationResult, window: float | None = None) -> LearnedMap:
        """The map of ``result`` over its last ``window`` s (None: the whole run)."""
        m = window_mask(result, window) if window is not None else slice(None)
        return cls(result.t[m], result.f_hat[m], result.lumped_true[m])

    def residual(self) -> np.ndarray:
        """Per joint, RMS(f_hat - (f + d)) / RMS(f + d) (NaN for a joint with no f + d)."""
        truth = np.sqrt(np.mean(self.truth**2, axis=0))
        error = np.sqrt(np.mean((self.f_hat - self.truth) ** 2, axis=0))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(truth > 0, error / np.where(truth > 0, truth, 1.0), np.nan)


def _residual(learned: LearnedMap, j: int) -> str:
    value = learned.residual()[j]
    return f"{value:.2g}" if math.isfinite(value) else "–"


def short_name(name: str) -> str:
    """The name a narrow title shows of run ``name``: its controller's short name (the
    registry entry's first alias, else its name), or the run's name."""
    entry = REGISTRY.get(ALIASES.get(name, name))
    return entry.short if entry is not None else name


def shown_joints(maps: Mapping[str, tuple[LearnedMap, ...]], nv: int) -> list[int]:
    """The joints drawn: all of them up to :data:`MAX_JOINTS`, else those with the largest
    RMS true f + d, in joint order."""
    if nv <= MAX_JOINTS:
        return list(range(nv))
    last = [episodes[-1] for episodes in maps.values()]
    size = np.max([np.sqrt(np.mean(m.truth**2, axis=0)) for m in last], axis=0)
    return sorted(np.argsort(-size)[:MAX_JOINTS].tolist())


def plot_learned_map(
    runs: Mapping[str, tuple[SimulationResult, ...]],
    path: str | Path,
    window: float | None = None,
    title: str = "What the actor learned: f̂ against the true f + d",
    episodes: Mapping[str, tuple[int, ...]] | None = None,
) -> Path:
    """A column per run (by name), a row per joint: the true f + d (black) and the actor's
    ``f_hat`` of the run's last episode (its colour) and, when the run gives two results
    (first, last), of its first episode (grey, dashed), over the last ``window`` s of
    each. ``episodes``: the episode numbers of each run's results, for the legend (default:
    1 and "last"). Each axis' title gives the residual (:meth:`LearnedMap.residual`) of
    each episode drawn, first → last."""
    from .layout import honest_axis, plot_line, time_column  # (matplotlib: when drawing)
    from .plots import STYLE, display_label, figure_legend, line_color, plt, save_figure

    maps = {name: tuple(LearnedMap.of(r, window) for r in rs) for name, rs in runs.items()}
    first = next(iter(runs.values()))[-1]
    units = [unit_of(u, "acceleration") for u in result_units(first)]
    joints = shown_joints(maps, first.nv)
    names = list(first.joint_names) or [f"joint {j + 1}" for j in range(first.nv)]
    cols = len(maps)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            len(joints),
            cols,
            figsize=(max(7.0, 4.6 * cols), 1.75 * len(joints) + 1.6),
            squeeze=False,
        )
        fig.suptitle(title)
        for c, (name, episodes_of) in enumerate(maps.items()):
            color = line_color(name, c)
            label = display_label(name)
            numbers = (episodes or {}).get(name) or ((1, "last") if len(episodes_of) == 2 else ())
            for row, j in enumerate(joints):
                ax = axes[row, c]
                last = episodes_of[-1]
                plot_line(ax, last.t, last.truth[:, j], color="k", lw=1.5, label="true f + d")
                if len(episodes_of) > 1:  # (grey for every run: one legend entry)
                    early = episodes_of[0]
                    plot_line(
                        ax,
                        early.t,
                        early.f_hat[:, j],
                        color=FIRST_COLOR,
                        lw=1.0,
                        ls=(0, (3, 1.5)),
                        zorder=3,
                        label=f"actor's map, episode {numbers[0] if numbers else 1}",
                    )
                plot_line(
                    ax,
                    last.t,
                    last.f_hat[:, j],
                    color=color,
                    lw=1.0,
                    label=f"actor's map, {label}, episode {numbers[-1] if numbers else 'last'}",
                )
                shown = " → ".join(_residual(m, j) for m in episodes_of)  # first → last
                ax.set_title(f"{short_name(name)}, {names[j]}: residual {shown}", loc="left")
                ax.set_ylabel(f"[{units[j]}]")
                honest_axis(ax)
            axes[-1, c].set_xlabel("time [s]")
        time_column(fig, *(list(axes[:, c]) for c in range(cols)))
        figure_legend(
            fig,
            axes[0, 0],
            "f̂: the actor's map; f + d = v' − M⁻¹ τ, what it is meant to carry; "
            "residual = RMS(f̂ − (f + d)) / RMS(f + d)",
            more=[axes[0, c] for c in range(1, cols)],
        )
        return save_figure(fig, path)

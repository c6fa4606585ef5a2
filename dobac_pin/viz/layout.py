"""The figures' shared style and layout: matplotlib's style for them, lines of at most
MAX_POINTS points, one legend under the title, columns over one time span, honest value
axes, and a fixed layout in inches (no tight_layout: :func:`save_figure`).
"""

from __future__ import annotations

import weakref
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import AutoLocator, MaxNLocator, ScalarFormatter  # noqa: E402

from ..io import write_atomic  # noqa: E402

STYLE = {
    "figure.dpi": 110,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "font.size": 9,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "axes.titlesize": 9,
    "text.parse_math": False,  # a name such as "j$\\frac$" is text, not (broken) mathtext
}
MAX_POINTS = 4000  # drawn per line at most: a min/max envelope keeps every peak
# What a figure is to get when saved (save_figure), kept beside it, not on it: its time
# columns (time_column) and its legend and note (figure_legend).
COLUMNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
LEGENDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def decimate(t: np.ndarray, y: np.ndarray, max_points: int | None = None):
    """(t, y) with at most ``max_points`` (default :data:`MAX_POINTS`) points, for drawing:
    the samples are cut into ``max_points / 2`` consecutive buckets and each keeps its
    minimum and its maximum (in time order), so every peak of y stays on the line. Short
    series are returned as is."""
    t, y = np.asarray(t), np.asarray(y)
    max_points = MAX_POINTS if max_points is None else max_points
    n = len(t)
    buckets = max(max_points // 2, 1)
    if n <= max_points:
        return t, y
    size = -(-n // buckets)  # ceil
    pad = buckets * size - n
    yy = np.concatenate([y, np.full(pad, y[-1])]).reshape(buckets, size)
    lo, hi = yy.argmin(axis=1), yy.argmax(axis=1)
    base = np.arange(buckets) * size
    idx = np.minimum(
        np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=1) + base[:, None], n - 1
    ).ravel()
    return t[idx], y[idx]


def plot_line(ax, t, y, **kw):
    """``ax.plot`` of (t, y) decimated to at most :data:`MAX_POINTS` points."""
    return ax.plot(*decimate(t, y), **kw)


def time_column(fig, *columns) -> None:
    """Mark columns of axes over one time span: :func:`save_figure` gives each column one x
    range and tick labels on its last axis only. (What ``sharex`` does, without the pass
    matplotlib makes, as it draws each axis, over the tick labels of every axis sharing
    it: n^2 in the joints, a third of a 6-joint figure's time.)"""
    COLUMNS[fig] = [list(c) for c in columns]


def _align_column(fig) -> bool:
    """Apply :func:`time_column`; whether the figure has such columns."""
    columns = COLUMNS.get(fig)
    if not columns:
        return False
    for axes in columns:
        lo = min(ax.get_xlim()[0] for ax in axes)
        hi = max(ax.get_xlim()[1] for ax in axes)
        for ax in axes:
            ax.set_xlim(lo, hi)
        for ax in axes[:-1]:
            ax.tick_params(labelbottom=False)
    return True


def _few_ticks(fig) -> None:
    """At most 5 ticks on each time axis, 4 on each value axis: every tick is five
    artists, whose creation is most of what a figure of many axes costs to draw."""
    for ax in fig.axes:
        for axis, n in ((ax.xaxis, 5), (ax.yaxis, 4)):
            if type(axis.get_major_locator()) is AutoLocator:  # not a log or integer one
                axis.set_major_locator(MaxNLocator(n))


#: The least relative span of a value axis (:func:`honest_axis`): curves whose values
#: change by less than this fraction of their magnitude are drawn flat.
RESOLUTION = 1e-3


def honest_axis(ax, resolution: float = RESOLUTION) -> None:
    """Plain tick labels (no offset, no scale factor) on ax's value axis, and a span of
    at least ``resolution`` times the largest magnitude drawn: a change of 1e-8 in 0.18
    is not drawn as a slope across the axis."""
    values = np.concatenate([np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()])
    values = values[np.isfinite(values)]
    formatter = ScalarFormatter(useOffset=False)
    formatter.set_scientific(False)
    ax.yaxis.set_major_formatter(formatter)
    if not len(values) or ax.get_yscale() != "linear":
        return
    lo, hi = float(values.min()), float(values.max())
    least = resolution * max(abs(lo), abs(hi), 1e-300)
    if hi - lo < least:
        mid = (lo + hi) / 2
        ax.set_ylim(mid - least, mid + least)


def figure_legend(fig, ax, note: str = "", more=()) -> None:
    """One legend for the figure, under the title, as many columns as fit in its width;
    ``note`` a line of text under it; ``more``: other axes whose lines it names too (a
    twin axis). :func:`save_figure` makes room for both."""
    handles, labels = ax.get_legend_handles_labels()
    for other in more:
        h, lab = other.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    seen = dict(zip(labels, handles, strict=True))  # one entry per label
    LEGENDS[fig] = (list(seen.values()), list(seen), note)


def _under_title(fig, renderer) -> float:
    """Put the figure's title (if any) at its top; the figure fraction left under it."""
    title = fig._suptitle  # (matplotlib keeps the title's artist under this name only)
    top = 1.0 - 0.01
    if title is not None:
        title.set_y(top)
        title.set_va("top")
        top = fig.transFigure.inverted().transform(title.get_window_extent(renderer))[0, 1] - 0.005
    return top


def _place_legend(fig) -> float:
    """Draw the legend (and note) of :func:`figure_legend` inside the figure, under the title;
    the figure fraction left above the axes."""
    handles, labels, note = LEGENDS[fig]
    renderer = fig.canvas.get_renderer()
    top = _under_title(fig, renderer)
    legend = None
    for rows in range(1, len(labels) + 1):  # the fewest rows that fit, balanced columns
        ncol = -(-len(labels) // rows)
        if legend is not None:
            legend.remove()
        legend = fig.legend(
            handles,
            labels,
            loc="upper center",
            ncol=ncol,
            bbox_to_anchor=(0.5, top),
            bbox_transform=fig.transFigure,
        )
        box = legend.get_window_extent(renderer).transformed(fig.transFigure.inverted())
        if box.x0 >= 0.005 and box.x1 <= 0.995:
            break
    top = box.y0
    if note:
        text = fig.text(0.5, top, note, ha="center", va="top", fontsize=7.5, color="#555")
        top = fig.transFigure.inverted().transform(text.get_window_extent(renderer))[0, 1]
    return top - 0.005


# A fixed layout, in inches (matplotlib's tight_layout measured every tick label of every
# axis, twice: 60 % of a 6-joint figure's time, for margins these fixed ones give alike).
MARGIN = {"left": 0.9, "right": 0.25, "bottom": 0.5, "wspace": 0.85}  # [in]
ROW_GAP = {"shared": 0.32, "own": 0.5}  # [in] between rows: a joint's title (+ tick labels)
TITLE_ROOM = 0.24  # [in] above the first row: its joint's title


def _layout(fig, top: float) -> None:
    """Place the figure's grid of axes in fixed margins (:data:`MARGIN`) under ``top``
    (a figure fraction: the legend's bottom)."""
    width, height = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    gap = ROW_GAP["shared" if _align_column(fig) else "own"]
    right = MARGIN["right"]
    top_in = top * height - TITLE_ROOM
    left, bottom = MARGIN["left"], MARGIN["bottom"]
    axis_h = max((top_in - bottom - (rows - 1) * gap) / rows, 0.1)  # [in]
    axis_w = max((width - left - right - (cols - 1) * MARGIN["wspace"]) / cols, 0.1)
    fig.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=top_in / height,
        hspace=gap / axis_h,
        wspace=MARGIN["wspace"] / axis_w,
    )


def save_figure(fig, path: str | Path) -> Path:
    """Lay ``fig`` out (its legend, columns and fixed margins), write it to ``path`` as a
    PNG (atomically) and close it; returns the path written."""
    _few_ticks(fig)
    top = _place_legend(fig) if fig in LEGENDS else _under_title(fig, fig.canvas.get_renderer())
    _layout(fig, min(top, 1.0))
    out = write_atomic(path, lambda f: fig.savefig(f, format="png"))
    plt.close(fig)
    return out

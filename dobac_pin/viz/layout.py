"""The figures' shared style and layout: matplotlib's style for them, lines of at most
MAX_POINTS points, one legend under the title, columns over one time span, honest value
axes, and a fixed layout in inches (no tight_layout: :func:`save_figure`).

What a figure costs to draw is matplotlib's Python: thousands of artists (five per tick),
each measured and drawn. :func:`save_figure` keeps that down without changing a pixel:
no tick made outside its axis' view, titles left where they are set where nothing can
be under them, Python's cyclic garbage collector paused while a figure is made
(:func:`gc_paused`), and the PNG written without its (opaque) alpha channel.
"""

from __future__ import annotations

import contextlib
import gc
import weakref
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import AutoLocator, MaxNLocator, ScalarFormatter  # noqa: E402
from PIL import Image, PngImagePlugin  # noqa: E402 - matplotlib's own PNG writer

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
    """(t, y) with at most ``max_points`` (default :data:`MAX_POINTS`, at least 4) points,
    for drawing: the first and the last sample, and between them the samples cut into
    ``(max_points - 2) / 2`` consecutive buckets, each keeping its minimum and its maximum
    (in time order), so the line starts and ends where the series does and every peak of
    y stays on it. The points kept are samples of (t, y), bit for bit. Short series are
    returned as is."""
    t, y = np.asarray(t), np.asarray(y)
    max_points = MAX_POINTS if max_points is None else max_points
    if max_points < 4:
        raise ValueError(f"max_points must be at least 4, not {max_points}")
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = (max_points - 2) // 2
    inner = n - 2  # the samples between the first and the last
    size = -(-inner // buckets)  # ceil
    pad = buckets * size - inner
    yy = np.concatenate([y[1:-1], np.full(pad, y[-2])]).reshape(buckets, size)
    lo, hi = yy.argmin(axis=1), yy.argmax(axis=1)
    base = 1 + np.arange(buckets) * size
    pairs = np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=1) + base[:, None]
    idx = np.unique(np.concatenate([[0], np.minimum(pairs, n - 2).ravel(), [n - 1]]))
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


class InViewLocator(MaxNLocator):
    """:class:`~matplotlib.ticker.MaxNLocator`'s ticks within the axis' view only.

    MaxNLocator also returns the ticks just outside the view (one beyond each end), which
    matplotlib makes (five artists each) and never draws: a third of a figure's ticks."""

    def __call__(self):
        locs = super().__call__()
        lo, hi = sorted(self.axis.get_view_interval())
        slack = 1e-10 * (hi - lo)  # a tick on an end, rounded
        inside = locs[(locs >= lo - slack) & (locs <= hi + slack)]
        return inside if len(inside) >= 2 else locs  # (the formatter needs two)


def _few_ticks(fig) -> None:
    """At most 5 ticks on each time axis, 4 on each value axis, made only within the
    view: every tick is five artists, whose creation is most of what a figure of many
    axes costs to draw."""
    for ax in fig.axes:
        for axis, n in ((ax.xaxis, 5), (ax.yaxis, 4)):
            if type(axis.get_major_locator()) is AutoLocator:  # not a log or integer one
                axis.set_major_locator(InViewLocator(n))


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
TICK_LINE = 0.13  # [in] more at the bottom for each line of an x tick label beyond one
COLORBAR_ROOM = 0.75  # [in] more on the right for a colour bar's tick labels and label


def _tick_lines(fig) -> int:
    """The most lines an x tick label of the figure has (a column's "arm\ncondition")."""
    texts = [t.get_text() for ax in fig.axes for t in ax.get_xticklabels()]
    return max((t.count("\n") + 1 for t in texts if t), default=1)


def _layout(fig, top: float) -> None:
    """Place the figure's grid of axes in fixed margins (:data:`MARGIN`) under ``top``
    (a figure fraction: the legend's bottom)."""
    width, height = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    gap = ROW_GAP["shared" if _align_column(fig) else "own"]
    right = MARGIN["right"]
    if any(getattr(ax, "_colorbar", None) is not None for ax in fig.axes):
        right += COLORBAR_ROOM  # (matplotlib marks a colour bar's axes so)
    top_in = top * height - TITLE_ROOM
    left, bottom = MARGIN["left"], MARGIN["bottom"] + TICK_LINE * (_tick_lines(fig) - 1)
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


def _fixed_titles(fig) -> None:
    """Keep each axis' titles where ``set_title`` put them, where matplotlib would not
    move them: it lifts a title, as it draws, over what sits on top of its axis (a top x
    axis, a y offset text such as "1e−5", a twin's), measuring every tick label to find
    out (a sixth of a figure's time). An axis with any of those, or a title that would be
    lifted over the axis' own top, keeps matplotlib's placement.

    (``_autotitlepos``, ``_left_title`` and ``_right_title`` are matplotlib's names for
    that switch and those titles: where a version lacks them, nothing is fixed here and
    matplotlib places every title, as before.)"""
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        titles = [getattr(ax, name, None) for name in ("title", "_left_title", "_right_title")]
        if not hasattr(ax, "_autotitlepos") or None in titles:
            return
        if ax._autotitlepos is False or not any(t.get_text() for t in titles):
            continue
        tick = ax.xaxis.majorTicks[0]  # as every tick is (matplotlib copies the first)
        alone = (
            not ax.child_axes
            and len(ax.get_shared_x_axes().get_siblings(ax)) == 1
            and len(ax.get_shared_y_axes().get_siblings(ax)) == 1
            and not (tick.tick2line.get_visible() or tick.label2.get_visible())  # top
            and ax.xaxis.get_label_position() == "bottom"
            and getattr(ax.xaxis, "offset_text_position", None) == "bottom"
        )
        if not alone or _has_offset(ax.yaxis):
            continue
        top = ax.get_window_extent().ymax
        if all(t.get_window_extent(renderer).ymin >= top for t in titles if t.get_text()):
            ax._autotitlepos = False


def _unlabelled_axes_unmeasured(fig) -> None:
    """An axis with no label (a column's upper time axes) is given its label's place:
    matplotlib would measure the tick labels of the axis, as it draws, to place its
    empty label clear of them."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.get_label_text():
                axis.set_label_coords(*axis.label.get_position())


def _has_offset(axis) -> bool:
    """Whether ``axis`` will draw an offset text (what its formatter makes of its ticks)."""
    if not axis.offsetText.get_visible():
        return False
    formatter = axis.get_major_formatter()
    formatter.set_locs(axis.get_majorticklocs())  # what drawing does first
    return bool(formatter.get_offset())


@contextlib.contextmanager
def gc_paused():
    """Python's cyclic garbage collector paused while a figure is made, then run once over
    what it allocated: a figure is tens of thousands of objects that live until it is
    saved, which the collector would otherwise traverse again and again (a fifth to
    half of a figure's time). Nested uses pause it once."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.collect(0)  # the youngest generation: everything allocated while paused


PNG_COMPRESSION = 3  # zlib's level: as small a file as the default (6) at half the time
# The savefig settings under which savefig writes the canvas as drawn (matplotlib's
# defaults); under others (a user's matplotlibrc), :func:`save_figure` calls savefig.
AS_DRAWN = {
    "savefig.dpi": "figure",
    "savefig.facecolor": "auto",
    "savefig.edgecolor": "auto",
    "savefig.transparent": False,
    "savefig.bbox": None,
}


def _write_png(fig, f) -> None:
    """Draw ``fig`` and write it to the binary file ``f`` as a PNG: what ``savefig`` writes
    (the figure's pixels, its dpi, matplotlib's "Software" tag), without the alpha
    channel where every pixel is opaque (a quarter of the bytes to filter and deflate)."""
    if any(matplotlib.rcParams[key] != value for key, value in AS_DRAWN.items()):
        fig.savefig(f, format="png", pil_kwargs={"compress_level": PNG_COMPRESSION})
        return
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    opaque = bool(rgba[..., 3].min() == 255)
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]) if opaque else rgba)
    info = PngImagePlugin.PngInfo()
    info.add_text(
        "Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    )
    image.save(
        f, format="png", dpi=(fig.dpi, fig.dpi), pnginfo=info, compress_level=PNG_COMPRESSION
    )


def save_figure(fig, path: str | Path) -> Path:
    """Lay ``fig`` out (its legend, columns and fixed margins), write it to ``path`` as a
    PNG (atomically) and close it; returns the path written."""
    with gc_paused():
        _few_ticks(fig)
        top = _place_legend(fig) if fig in LEGENDS else _under_title(fig, fig.canvas.get_renderer())
        _layout(fig, min(top, 1.0))
        _fixed_titles(fig)
        _unlabelled_axes_unmeasured(fig)
        out = write_atomic(path, lambda f: _write_png(fig, f))
        plt.close(fig)
    return out

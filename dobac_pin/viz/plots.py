"""Figures in the spirit of the paper's Figs. 2-6 and 8-14, one consistent style.

Each function takes results keyed by a label and writes one PNG; none shows a window
(the Agg backend), so they run headless.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .._parallel import fork_map  # noqa: E402
from ..control.registry import ALIASES, REGISTRY  # noqa: E402
from ..io import write_atomic  # noqa: E402
from ..sim.metrics import result_units, unit_of  # noqa: E402
from ..sim.result import SimulationResult  # noqa: E402

# What is drawn beside the runs (a controller's colour and label are its registry entry's).
COLORS = {"reference": "#000000", "truth": "#000000"}
# Line styles that keep runs apart where their curves coincide (``ac`` and ``pd`` differ by
# about 1e-5 relative on the UR5): pd a wide pale band, the others thin lines on top of it.
LINES = {
    "pd": {"lw": 2.6, "alpha": 0.45, "zorder": 1},
    "controller2": {"ls": (0, (4, 2))},
    "ac": {"ls": (0, (4, 2))},
    "oracle": {"ls": "-."},
}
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
PAD = 1.08  # [font sizes] tight_layout's padding (its default)
MAX_JOINT_AXES = 12  # joints a figure draws at most (the ones with the largest |z1|)
SAME = 1e-3  # two runs whose curves differ by less than this (relative) get a note


def _entry(label: str):
    """The registry entry of a run named ``label`` (a controller or an alias), or None."""
    return REGISTRY.get(ALIASES.get(label, label))


def _color(label: str, i: int) -> str:
    entry = _entry(label)
    return entry.color if entry is not None else COLORS.get(label, f"C{i % 10}")


def controller_label(label: str) -> str:
    """The legend label of a run: its controller's registry label, or the run's name."""
    entry = _entry(label)
    return entry.label if entry is not None else label


_label = controller_label  # the name viz.learning draws its legend with


def _line(label: str, i: int, lw: float = 0.9) -> dict:
    """Colour, width, dashes and legend label of run ``label`` (the ``i``-th)."""
    return {
        "color": _color(label, i),
        "lw": lw,
        "zorder": 2,
        "label": controller_label(label),
        **LINES.get(label, {}),
    }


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


def _plot(ax, t, y, **kw):
    return ax.plot(*decimate(t, y), **kw)


def _units(result: SimulationResult, quantity: str) -> list[str]:
    return [unit_of(u, quantity) for u in result_units(result)]


def shown_joints(results: Mapping[str, SimulationResult] | SimulationResult) -> list[int]:
    """The joints a figure draws: all of them up to MAX_JOINT_AXES, else the
    MAX_JOINT_AXES with the largest |z1| over the runs (in joint order): a figure of a
    200-joint chain stays readable, and cheap to draw."""
    runs = [results] if isinstance(results, SimulationResult) else list(results.values())
    nv = runs[0].nv
    if nv <= MAX_JOINT_AXES:
        return list(range(nv))
    peak = np.max([np.nan_to_num(np.abs(r.z1)).max(axis=0, initial=0.0) for r in runs], axis=0)
    return sorted(np.argsort(-peak, kind="stable")[:MAX_JOINT_AXES].tolist())


def _subset_title(title: str, joints: list[int], nv: int) -> str:
    if len(joints) == nv:
        return title
    return f"{title}\n({len(joints)} of {nv} joints: those with the largest |z1|)"


def _joint_axes(joints: list[int], nv: int, title: str, width: float = 8.0):
    n = len(joints)
    fig, axes = plt.subplots(n, 1, figsize=(width, 1.9 + 1.6 * n), sharex=True, squeeze=False)
    fig.suptitle(_subset_title(title, joints, nv))
    return fig, axes[:, 0]


def _joint_title(ax, result: SimulationResult, j: int) -> None:
    """The joint's name above its axis (long URDF names do not fit beside the ticks)."""
    ax.set_title(_joint_name(result, j), loc="left", fontsize=8.5, pad=3)


def _legend(fig, ax, note: str = "") -> None:
    """One legend for the figure, under the title, as many columns as fit in its width;
    ``note`` a line of text under it. :func:`_save` makes room for both."""
    handles, labels = ax.get_legend_handles_labels()
    seen = dict(zip(labels, handles, strict=True))  # one entry per label
    fig._dobac_legend = (list(seen.values()), list(seen), note)


def _place_legend(fig) -> float:
    """Draw the legend (and note) of :func:`_legend` inside the figure, under the title;
    the figure fraction left above the axes."""
    handles, labels, note = fig._dobac_legend
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle
    top = 1.0 - 0.01
    if title is not None:
        title.set_y(top)
        title.set_va("top")
        top = fig.transFigure.inverted().transform(title.get_window_extent(renderer))[0, 1] - 0.005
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


def _save(fig, path: str | Path) -> Path:
    if getattr(fig, "_dobac_legend", None):
        # tight_layout keeps a pad inside the rectangle: under the legend, give it back
        top = _place_legend(fig) + PAD * plt.rcParams["font.size"] / 72 / fig.get_figheight()
    else:
        top = 0.97
    fig.tight_layout(pad=PAD, rect=(0, 0, 1, min(top, 1.0)))
    out = write_atomic(path, lambda f: fig.savefig(f, format="png"))
    plt.close(fig)
    return out


def _joint_name(result: SimulationResult, j: int) -> str:
    return result.joint_names[j] if j < len(result.joint_names) else f"joint {j + 1}"


def _coincide(results: Mapping[str, SimulationResult], series: str) -> str:
    """A note naming the runs whose ``series`` coincide (within SAME, relative), else ""."""
    items = list(results.items())
    pairs = []
    for i, (a, ra) in enumerate(items):
        for b, rb in items[i + 1 :]:
            xa, xb = getattr(ra, series), getattr(rb, series)
            if xa.shape != xb.shape:
                continue
            scale = max(np.abs(xa).max(initial=0.0), 1e-300)
            diff = np.abs(xa - xb).max(initial=0.0) / scale
            if diff < SAME:
                pairs.append(f"{a} and {b} differ by {diff:.1g} (relative)")
    return ("; ".join(pairs) + ": their lines overlap, drawn in distinct styles") if pairs else ""


def plot_tracking(result: SimulationResult, path: str | Path, title: str = "") -> Path:
    """Joint positions against the reference (Fig. 2), as q - q_home per joint.

    In the reference's own chart (tangent coordinates about home), so a continuous joint
    is drawn unwrapped: q - q_home = s_ref + z1, in rad (m for a prismatic joint)."""
    units = _units(result, "position")
    with plt.rc_context(STYLE):
        joints = shown_joints(result)
        fig, axes = _joint_axes(
            joints, result.nv, title or f"Tracking, {controller_label(result.controller)}"
        )
        for j, ax in zip(joints, axes, strict=True):
            _plot(ax, result.t, result.s_ref[:, j], color="k", lw=1.0, ls="--", label="reference")
            _plot(
                ax,
                result.t,
                result.s_ref[:, j] + result.z1[:, j],
                color=_color(result.controller, 0),
                lw=1.0,
                label="q (measured)",
            )
            _joint_title(ax, result, j)
            ax.set_ylabel(f"q − q_home [{units[j]}]")
        _legend(fig, axes[0])
        axes[-1].set_xlabel("time [s]")
        return _save(fig, path)


def plot_errors(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    title: str = "Tracking errors",
    window: float | None = None,
    paper_mz: Mapping[str, Sequence[float]] | None = None,
) -> Path:
    """Tracking error z1 of each controller, per joint, on one axis (Figs. 3, 8, 10, 12).

    With ``window``, a second column zooms on the last ``window`` seconds. ``paper_mz``
    (the paper's Mz by controller, e.g. ``study.paper["Mz"]``) is drawn as dotted lines
    at +-Mz, in the controller's colour, for the runs it names (on the zoom column when
    there is one: Mz is a maximum over the metric window).
    """
    first = next(iter(results.values()))
    units = _units(first, "position")
    ncol = 2 if window else 1
    with plt.rc_context(STYLE):
        joints = shown_joints(results)
        fig, axes = plt.subplots(
            len(joints), ncol, figsize=(5.0 * ncol + 1, 1.9 + 1.6 * len(joints)), squeeze=False
        )
        fig.suptitle(_subset_title(title, joints, first.nv))
        for row, j in enumerate(joints):
            for i, (label, r) in enumerate(results.items()):
                kw = _line(label, i, lw=0.8)
                _plot(axes[row, 0], r.t, r.z1[:, j], **kw)
                if window:
                    m = r.t >= r.duration - window
                    _plot(axes[row, 1], r.t[m], r.z1[m, j], **kw)
            for i, label in enumerate(results):
                mz = (paper_mz or {}).get(label)
                if mz is not None and j < len(mz):
                    ax = axes[row, -1]
                    for sign in (1, -1):
                        ax.axhline(
                            sign * mz[j],
                            color=_color(label, i),
                            lw=1.0,
                            ls=":",
                            zorder=3,
                            label=f"± paper Mz, {controller_label(label)}",
                        )
            _joint_title(axes[row, 0], first, j)
            axes[row, 0].set_ylabel(f"z1 [{units[j]}]")
        if window:
            axes[0, 1].set_title(f"last {window:g} s (the metric window)", fontsize=9)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        _legend(fig, axes[0, -1], _coincide(results, "z1"))
        return _save(fig, path)


def has_estimate(result: SimulationResult) -> bool:
    """Whether the controller estimates f + d at all (pd's lumped_hat is zero throughout)."""
    return bool(np.any(result.lumped_hat))


def plot_estimates(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    title: str = "Compound estimate of f + d",
    window: float | None = None,
    truth_per_run: bool = False,
) -> Path:
    """Each run's lumped_hat against the true f + d, per joint (Figs. 4, 5, 9, 11, 13).

    The truth is drawn once (black) when every run shares it; with ``truth_per_run``
    (runs on different plants, e.g. payloads) each run's truth is drawn in its colour.
    Runs without an estimate (pd: zero throughout) draw no estimate line. ``window``
    keeps only the last ``window`` seconds.
    """
    first = next(iter(results.values()))
    units = _units(first, "acceleration")
    with plt.rc_context(STYLE):
        joints = shown_joints(results)
        fig, axes = _joint_axes(joints, first.nv, title)
        for j, ax in zip(joints, axes, strict=True):
            for i, (label, r) in enumerate(results.items()):
                m = r.t >= r.duration - window if window else slice(None)
                color = _color(label, i)
                if truth_per_run or i == 0:
                    truth = f"true f + d, {label}" if truth_per_run else "true f + d"
                    _plot(
                        ax,
                        r.t[m],
                        r.lumped_true[m, j],
                        lw=1.4,
                        color=color if truth_per_run else "k",
                        label=truth,
                    )
                if has_estimate(r):
                    _plot(
                        ax,
                        r.t[m],
                        r.lumped_hat[m, j],
                        color=color,
                        lw=0.9,
                        ls="--",
                        label=f"estimate, {controller_label(label)}",
                    )
            _joint_title(ax, first, j)
            ax.set_ylabel(f"f + d [{units[j]}]")
        shown = {k: r for k, r in results.items() if has_estimate(r)}
        _legend(fig, axes[0], _coincide(shown, "lumped_hat"))
        axes[-1].set_xlabel("time [s]")
        return _save(fig, path)


def plot_inputs(
    results: Mapping[str, SimulationResult], path: str | Path, title: str = "Control inputs"
) -> Path:
    """Joint torques (forces, for prismatic joints) of each controller, per joint (Fig. 6)."""
    first = next(iter(results.values()))
    units = _units(first, "effort")
    with plt.rc_context(STYLE):
        joints = shown_joints(results)
        fig, axes = _joint_axes(joints, first.nv, title)
        for j, ax in zip(joints, axes, strict=True):
            for i, (label, r) in enumerate(results.items()):
                _plot(ax, r.t, r.tau[:, j], **_line(label, i, lw=0.8))
            _joint_title(ax, first, j)
            ax.set_ylabel(f"{'F' if units[j] == 'N' else 'τ'} [{units[j]}]")
        _legend(fig, axes[0], _coincide(results, "tau"))
        axes[-1].set_xlabel("time [s]")
        return _save(fig, path)


def plot_learning(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    title: str = "Learning: weight norms and critic value",
) -> Path:
    """‖Wa‖, ‖Wc‖ and V_hat over time for the learning controllers."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
        fig.suptitle(title)
        for i, (label, r) in enumerate(results.items()):
            kw = _line(label, i)
            _plot(axes[0], r.t, r.wa_norm, **kw)
            _plot(axes[1], r.t, r.wc_norm, **kw)
            _plot(axes[2], r.t, r.value, **kw)
        axes[0].set_ylabel("‖Wa‖ [-]")
        axes[1].set_ylabel("‖Wc‖ [-]")
        axes[2].set_ylabel("V̂ [-]")
        axes[2].set_xlabel("time [s]")
        _legend(fig, axes[0])
        return _save(fig, path)


def plot_index_vs_payload(
    payloads: Sequence[float],
    mz: Mapping[str, Sequence[float]],
    path: str | Path,
    title: str = "Mz against payload",
) -> Path:
    """Mz of each controller against the payload mass (Fig. 14)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        fig.suptitle(title)
        n = len(mz)
        width = 0.8 / n
        x = np.arange(len(payloads))
        for i, (label, values) in enumerate(mz.items()):
            ax.bar(
                x + (i - (n - 1) / 2) * width,
                values,
                width,
                color=_color(label, i),
                label=controller_label(label),
            )
        ax.set_xticks(x, [f"{p:g}" for p in payloads])
        ax.set_xlabel("payload mp [kg]")
        ax.set_ylabel("Mz [rad]")
        _legend(fig, ax)
        return _save(fig, path)


def draw(jobs: Sequence[Callable[[], Path]], workers: int | None = None) -> list[Path]:
    """Draw independent figures (each job draws and saves one, returning its path) side
    by side in forked processes (:func:`dobac_pin._parallel.fork_map`: in this process
    where forking is not safe); the paths in the jobs' order."""
    return fork_map(lambda job: job(), list(jobs), workers)


# The files of standard_figures (after its prefix).
STANDARD_FIGURES = TRACKING, ERRORS, ESTIMATE, INPUTS, LEARNING = (
    "tracking.png",
    "errors.png",
    "estimate.png",
    "inputs.png",
    "learning.png",
)


def standard_figures(
    results: Mapping[str, SimulationResult],
    out_dir: str | Path,
    window: float | None = None,
    prefix: str = "",
    paper_mz: Mapping[str, Sequence[float]] | None = None,
) -> list[Path]:
    """The usual set for a folder of runs: tracking (first learning run, else the first),
    errors of every run on one axis (with the paper's Mz, ``paper_mz``, where given),
    compound estimates against the truth, control inputs, and weight norms and critic
    value of the learning runs."""
    out_dir = Path(out_dir)
    if not results:
        return []
    learning = {k: r for k, r in results.items() if np.any(r.wa_norm)} or dict(results)
    main = next(iter(learning.values()))
    return [
        plot_tracking(main, out_dir / f"{prefix}{TRACKING}"),
        plot_errors(results, out_dir / f"{prefix}{ERRORS}", window=window, paper_mz=paper_mz),
        plot_estimates(results, out_dir / f"{prefix}{ESTIMATE}"),
        plot_inputs(results, out_dir / f"{prefix}{INPUTS}"),
        plot_learning(learning, out_dir / f"{prefix}{LEARNING}"),
    ]

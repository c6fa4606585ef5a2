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
from ..sim.metrics import estimate_rel_rms, result_units, unit_of  # noqa: E402
from ..sim.result import SimulationResult  # noqa: E402
from .layout import (  # noqa: E402
    RESOLUTION,
    STYLE,
    figure_legend,
    gc_paused,
    honest_axis,
    plot_line,
    save_figure,
    time_column,
)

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
MAX_JOINT_AXES = 12  # joints a figure draws at most (the ones with the largest |z1|)
SAME = 1e-3  # two runs whose curves differ by less than this (relative) get a note


def _entry(label: str):
    """The registry entry of a run named ``label`` (a controller or an alias), or None."""
    return REGISTRY.get(ALIASES.get(label, label))


def line_color(label: str, i: int) -> str:
    """The colour of run ``label`` (the ``i``-th): its controller's registry colour."""
    entry = _entry(label)
    return entry.color if entry is not None else COLORS.get(label, f"C{i % 10}")


def display_label(label: str) -> str:
    """The legend label of a run: its controller's registry label, or the run's name."""
    entry = _entry(label)
    return entry.label if entry is not None else label


def _line(label: str, i: int, lw: float = 0.9) -> dict:
    """Colour, width, dashes and legend label of run ``label`` (the ``i``-th)."""
    return {
        "color": line_color(label, i),
        "lw": lw,
        "zorder": 2,
        "label": display_label(label),
        **LINES.get(label, {}),
    }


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
    fig, axes = plt.subplots(n, 1, figsize=(width, 1.9 + 1.6 * n), squeeze=False)
    fig.suptitle(_subset_title(title, joints, nv))
    time_column(fig, axes[:, 0])
    return fig, axes[:, 0]


def _joint_title(ax, result: SimulationResult, j: int) -> None:
    """The joint's name above its axis (long URDF names do not fit beside the ticks)."""
    ax.set_title(_joint_name(result, j), loc="left", fontsize=8.5, pad=3)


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
    """Joint positions against the reference (Fig. 2), as q - q_home per joint, and beside
    them the tracking error z1 = q - q_ref on its own scale (where q and the reference
    overlap on the left).

    In the reference's own chart (tangent coordinates about home), so a continuous joint
    is drawn unwrapped: q - q_home = s_ref + z1, in rad (m for a prismatic joint)."""
    units = _units(result, "position")
    with plt.rc_context(STYLE):
        joints = shown_joints(result)
        n = len(joints)
        fig, axes = plt.subplots(n, 2, figsize=(11.0, 1.9 + 1.6 * n), squeeze=False)
        fig.suptitle(
            _subset_title(
                title or f"Tracking, {display_label(result.controller)}", joints, result.nv
            )
        )
        time_column(fig, axes[:, 0], axes[:, 1])
        for row, j in enumerate(joints):
            ax, err = axes[row]
            plot_line(
                ax, result.t, result.s_ref[:, j], color="k", lw=1.0, ls="--", label="reference"
            )
            plot_line(
                ax,
                result.t,
                result.s_ref[:, j] + result.z1[:, j],
                color=line_color(result.controller, 0),
                lw=1.0,
                label="q (measured)",
            )
            plot_line(
                err, result.t, result.z1[:, j], color=ERROR_COLOR, lw=0.8, label="z1 = q − q_ref"
            )
            _joint_title(ax, result, j)
            ax.set_ylabel(f"q − q_home [{units[j]}]")
            err.set_ylabel(f"z1 [{units[j]}]")
        axes[0, 1].set_title("tracking error", fontsize=9)
        figure_legend(fig, axes[0, 0], more=[axes[0, 1]])
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        return save_figure(fig, path)


ERROR_COLOR = "#e6550d"  # the tracking error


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
        time_column(fig, *axes.T)
        for row, j in enumerate(joints):
            for i, (label, r) in enumerate(results.items()):
                kw = _line(label, i, lw=0.8)
                plot_line(axes[row, 0], r.t, r.z1[:, j], **kw)
                if window:
                    m = r.t >= r.duration - window
                    plot_line(axes[row, 1], r.t[m], r.z1[m, j], **kw)
            for i, label in enumerate(results):
                mz = (paper_mz or {}).get(label)
                if mz is not None and j < len(mz):
                    ax = axes[row, -1]
                    for sign in (1, -1):
                        ax.axhline(
                            sign * mz[j],
                            color=line_color(label, i),
                            lw=1.0,
                            ls=":",
                            zorder=3,
                            label=f"± paper Mz, {display_label(label)}",
                        )
            _joint_title(axes[row, 0], first, j)
            axes[row, 0].set_ylabel(f"z1 [{units[j]}]")
        if window:
            axes[0, 1].set_title(f"last {window:g} s (the metric window)", fontsize=9)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        figure_legend(fig, axes[0, -1], _coincide(results, "z1"))
        return save_figure(fig, path)


#: A run draws an estimate line when its estimate's relative RMS error (over the second
#: half of the run, the default metric window) is below this on some joint: at 1 an
#: estimate is no better than none (pd's zero; Controller 2's f_hat, the actor alone).
NO_ESTIMATE = 0.9


def _estimate_error(result: SimulationResult) -> float:
    """The smallest over the joints of the estimate's relative RMS error (sim.metrics)."""
    if not result.n or not np.any(result.lumped_hat):
        return 1.0
    return float(np.nanmin(estimate_rel_rms(result, result.duration / 2)))


def has_estimate(result: SimulationResult) -> bool:
    """Whether the controller estimates f + d at all (see :data:`NO_ESTIMATE`)."""
    return _estimate_error(result) < NO_ESTIMATE


def _no_estimate_note(results: Mapping[str, SimulationResult]) -> str:
    """A note naming the runs drawn without an estimate line, and why."""
    parts = [
        f"{label} ({_estimate_error(r):.2f})" if np.any(r.lumped_hat) else label
        for label, r in results.items()
        if not has_estimate(r)
    ]
    if not parts:
        return ""
    return (
        f"no estimate drawn for {', '.join(parts)}: a relative RMS error of "
        f"{NO_ESTIMATE:g} or more, no better than none"
    )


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
                color = line_color(label, i)
                if truth_per_run or i == 0:
                    truth = f"true f + d, {label}" if truth_per_run else "true f + d"
                    plot_line(
                        ax,
                        r.t[m],
                        r.lumped_true[m, j],
                        lw=1.4,
                        color=color if truth_per_run else "k",
                        label=truth,
                    )
                if has_estimate(r):
                    plot_line(
                        ax,
                        r.t[m],
                        r.lumped_hat[m, j],
                        color=color,
                        lw=0.9,
                        ls="--",
                        label=f"estimate, {display_label(label)}",
                    )
            _joint_title(ax, first, j)
            ax.set_ylabel(f"f + d [{units[j]}]")
        shown = {k: r for k, r in results.items() if has_estimate(r)}
        notes = [_coincide(shown, "lumped_hat"), _no_estimate_note(results)]
        figure_legend(fig, axes[0], "; ".join(n for n in notes if n))
        axes[-1].set_xlabel("time [s]")
        return save_figure(fig, path)


def plot_inputs(
    results: Mapping[str, SimulationResult], path: str | Path, title: str = "Control inputs"
) -> Path:
    """Joint torques (forces, for prismatic joints) of each controller, per joint (Fig. 6),
    and beside them each run's difference from a baseline run (pd where it ran, else the
    first): where two torques overlap on the left, their difference shows on the right."""
    first = next(iter(results.values()))
    units = _units(first, "effort")
    base = "pd" if "pd" in results else next(iter(results))
    others = {k: r for k, r in results.items() if k != base}
    ncol = 2 if others else 1
    with plt.rc_context(STYLE):
        joints = shown_joints(results)
        n = len(joints)
        fig, axes = plt.subplots(n, ncol, figsize=(5.5 * ncol, 1.9 + 1.6 * n), squeeze=False)
        fig.suptitle(_subset_title(title, joints, first.nv))
        time_column(fig, *axes.T)
        for row, j in enumerate(joints):
            ax = axes[row, 0]
            symbol = "F" if units[j] == "N" else "τ"
            for i, (label, r) in enumerate(results.items()):
                plot_line(ax, r.t, r.tau[:, j], **_line(label, i, lw=0.8))
                if label != base and r.tau.shape == results[base].tau.shape:
                    diff = r.tau[:, j] - results[base].tau[:, j]
                    plot_line(axes[row, 1], r.t, diff, **{**_line(label, i, lw=0.8), "label": None})
            _joint_title(ax, first, j)
            ax.set_ylabel(f"{symbol} [{units[j]}]")
            if ncol == 2:
                axes[row, 1].set_ylabel(f"{symbol} − {symbol}_{base} [{units[j]}]")
        if ncol == 2:
            axes[0, 1].set_title(f"difference from {base}", fontsize=9)
        figure_legend(fig, axes[0, 0], _coincide(results, "tau"))
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        return save_figure(fig, path)


def plot_learning(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    title: str = "Learning: weight norms and critic value",
) -> Path:
    """‖Wa‖, ‖Wc‖ and V_hat over time for the learning controllers."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(3, 1, figsize=(8, 6))
        fig.suptitle(title)
        time_column(fig, axes)
        for i, (label, r) in enumerate(results.items()):
            kw = _line(label, i)
            plot_line(axes[0], r.t, r.wa_norm, **kw)
            plot_line(axes[1], r.t, r.wc_norm, **kw)
            plot_line(axes[2], r.t, r.value, **kw)
        axes[0].set_ylabel("‖Wa‖ (weights, no unit)")
        axes[1].set_ylabel("‖Wc‖ (weights, no unit)")
        axes[2].set_ylabel("V̂ (cost-to-go, no unit)")
        axes[2].set_xlabel("time [s]")
        for ax in axes:
            honest_axis(ax)
        negative = [k for k, r in results.items() if np.nanmin(r.value, initial=0.0) < 0]
        note = (
            f"V̂ = Wc·φ(z1) approximates the cost-to-go, a sum of costs z1ᵀQz1 + uᵀRu ≥ 0:\n"
            f"below 0 ({', '.join(negative)}) it is the critic's approximation error. "
            if negative
            else ""
        ) + f"Each value axis spans at least {RESOLUTION:.1%} of its values."
        figure_legend(fig, axes[0], note)
        return save_figure(fig, path)


def plot_index_vs_payload(
    payloads: Sequence[float],
    mz: Mapping[str, Sequence[float]],
    path: str | Path,
    title: str = "Mz against payload",
    paper_growth: Mapping[str, Sequence[float | None]] | None = None,
) -> Path:
    """Mz of each controller against the payload mass (Fig. 14). ``paper_growth``: per
    controller, the paper's Mz at each payload as a factor of its Mz at the first (None
    where it gives none), drawn as diamonds at our first Mz times that factor: the
    growth the paper reports, against ours."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        fig.suptitle(title)
        n = len(mz)
        width = 0.8 / n
        x = np.arange(len(payloads))
        for i, (label, values) in enumerate(mz.items()):
            at = x + (i - (n - 1) / 2) * width
            ax.bar(at, values, width, color=line_color(label, i), label=display_label(label))
            growth = (paper_growth or {}).get(label)
            if growth is not None:
                keep = [k for k, g in enumerate(growth) if g is not None]
                ax.plot(
                    at[keep],
                    [values[0] * growth[k] for k in keep],
                    ls="none",
                    marker="D",
                    ms=6,
                    mfc="white",
                    mec="k",
                    zorder=3,
                    label="paper's growth from our 0 kg",
                )
        ax.set_xticks(x, [f"{p:g}" for p in payloads])
        ax.set_xlabel("payload mp [kg]")
        ax.set_ylabel("Mz [rad]")
        figure_legend(fig, ax)
        return save_figure(fig, path)


def draw(jobs: Sequence[Callable[[], Path]], workers: int | None = None) -> list[Path]:
    """Draw independent figures (each job draws and saves one, returning its path) side
    by side in forked processes (:func:`dobac_pin._parallel.fork_map`: in this process
    where forking is not safe), each with the garbage collector paused
    (:func:`~dobac_pin.viz.layout.gc_paused`); the paths in the jobs' order."""
    return fork_map(_drawn, list(jobs), workers)


def _drawn(job: Callable[[], Path]) -> Path:
    with gc_paused():
        return job()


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
    # Drawn side by side on the machine's cores (forked: :func:`draw`), the two costliest
    # (tracking and errors: two columns of axes each) first.
    return draw(
        [
            lambda: plot_tracking(main, out_dir / f"{prefix}{TRACKING}"),
            lambda: plot_errors(
                results, out_dir / f"{prefix}{ERRORS}", window=window, paper_mz=paper_mz
            ),
            lambda: plot_estimates(results, out_dir / f"{prefix}{ESTIMATE}"),
            lambda: plot_inputs(results, out_dir / f"{prefix}{INPUTS}"),
            lambda: plot_learning(learning, out_dir / f"{prefix}{LEARNING}"),
        ]
    )

"""Figures in the spirit of the paper's Figs. 2-6 and 8-14, one consistent style.

Each function takes results keyed by a label and writes one PNG; none shows a window
(the Agg backend), so they run headless.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io import write_atomic  # noqa: E402
from ..sim.result import SimulationResult  # noqa: E402

COLORS = {
    "controller1": "#1f77b4", "controller2": "#d62728", "pd": "#7f7f7f", "oracle": "#2ca02c",
    "dobac": "#1f77b4", "ac": "#d62728",
    "reference": "#000000", "truth": "#000000",
}  # fmt: skip
LABELS = {
    "controller1": "Controller 1 (DOBAC)", "controller2": "Controller 2 (AC, no observer)",
    "pd": "PD (no compensation)", "oracle": "oracle (true f + d)",
    "dobac": "DOBAC (Controller 1)", "ac": "AC, no observer (Controller 2)",
}  # fmt: skip
STYLE = {
    "figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
    "axes.spines.right": False, "font.size": 9, "legend.fontsize": 8, "legend.frameon": False,
}  # fmt: skip


def _color(label: str, i: int) -> str:
    return COLORS.get(label, f"C{i % 10}")


def _label(label: str) -> str:
    return LABELS.get(label, label)


def _joint_axes(nv: int, title: str, width: float = 8.0):
    fig, axes = plt.subplots(nv, 1, figsize=(width, 1.9 + 1.6 * nv), sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _legend(fig, ax, ncol: int = 4) -> None:
    """One legend for the figure, in a row under the title, clear of the curves."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(ncol, len(labels)),
               bbox_to_anchor=(0.5, 0.955))  # fmt: skip
    fig._dobac_legend = True


def _save(fig, path: str | Path) -> Path:
    top = 0.90 if getattr(fig, "_dobac_legend", False) else 0.97
    fig.tight_layout(rect=(0, 0, 1, top))
    out = write_atomic(path, lambda f: fig.savefig(f, format="png"))
    plt.close(fig)
    return out


def _joint_name(result: SimulationResult, j: int) -> str:
    return result.joint_names[j] if j < len(result.joint_names) else f"joint {j + 1}"


def plot_tracking(result: SimulationResult, path: str | Path, title: str = "") -> Path:
    """Joint angles against the reference (Fig. 2)."""
    with plt.rc_context(STYLE):
        fig, axes = _joint_axes(result.nv, title or f"Tracking, {_label(result.controller)}")
        for j, ax in enumerate(axes):
            # In the reference's own chart (tangent coordinates about home), so a
            # continuous joint is drawn unwrapped: q = s_ref + z1.
            ax.plot(result.t, result.s_ref[:, j], color="k", lw=1.0, ls="--", label="reference")
            ax.plot(result.t, result.s_ref[:, j] + result.z1[:, j],
                    color=_color(result.controller, 0), lw=1.0, label="q")  # fmt: skip
            ax.set_ylabel(f"{_joint_name(result, j)} [rad]")
        _legend(fig, axes[0])
        axes[-1].set_xlabel("time [s]")
        return _save(fig, path)


def plot_errors(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    title: str = "Tracking errors",
    window: float | None = None,
) -> Path:
    """Tracking error z1 of each controller, per joint, on one axis (Figs. 3, 8, 10, 12).

    With ``window``, a second column zooms on the last ``window`` seconds.
    """
    first = next(iter(results.values()))
    ncol = 2 if window else 1
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            first.nv, ncol, figsize=(5.0 * ncol + 1, 1.9 + 1.6 * first.nv), squeeze=False
        )
        fig.suptitle(title)
        for j in range(first.nv):
            for i, (label, r) in enumerate(results.items()):
                kw = dict(color=_color(label, i), lw=0.8, label=_label(label))
                axes[j, 0].plot(r.t, r.z1[:, j], **kw)
                if window:
                    m = r.t >= r.duration - window
                    axes[j, 1].plot(r.t[m], r.z1[m, j], **kw)
            axes[j, 0].set_ylabel(f"z1, {_joint_name(first, j)} [rad]")
        if window:
            axes[0, 1].set_title(f"last {window:g} s", fontsize=9)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        _legend(fig, axes[0, 0])
        return _save(fig, path)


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
    ``window`` keeps only the last ``window`` seconds.
    """
    first = next(iter(results.values()))
    with plt.rc_context(STYLE):
        fig, axes = _joint_axes(first.nv, title)
        for j, ax in enumerate(axes):
            for i, (label, r) in enumerate(results.items()):
                m = r.t >= r.duration - window if window else slice(None)
                color = _color(label, i)
                if truth_per_run or i == 0:
                    ax.plot(
                        r.t[m],
                        r.lumped_true[m, j],
                        lw=1.4,
                        color=color if truth_per_run else "k",
                        label=f"true f + d, {label}" if truth_per_run else "true f + d",
                    )
                ax.plot(r.t[m], r.lumped_hat[m, j], color=color, lw=0.9, ls="--",
                        label=f"estimate, {_label(label)}")  # fmt: skip
            ax.set_ylabel(f"{_joint_name(first, j)} [rad/s²]")
        _legend(fig, axes[0], ncol=3 if truth_per_run else 4)
        axes[-1].set_xlabel("time [s]")
        return _save(fig, path)


def plot_inputs(results: Mapping[str, SimulationResult], path: str | Path,
                title: str = "Control inputs") -> Path:  # fmt: skip
    """Joint torques of each controller, per joint (Fig. 6)."""
    first = next(iter(results.values()))
    with plt.rc_context(STYLE):
        fig, axes = _joint_axes(first.nv, title)
        for j, ax in enumerate(axes):
            for i, (label, r) in enumerate(results.items()):
                ax.plot(r.t, r.tau[:, j], color=_color(label, i), lw=0.8, label=_label(label))
            ax.set_ylabel(f"τ, {_joint_name(first, j)} [N m]")
        _legend(fig, axes[0])
        axes[-1].set_xlabel("time [s]")
        return _save(fig, path)


def plot_learning(results: Mapping[str, SimulationResult], path: str | Path,
                  title: str = "Learning: weight norms and critic value") -> Path:  # fmt: skip
    """‖Wa‖, ‖Wc‖ and V_hat over time for the learning controllers."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
        fig.suptitle(title)
        for i, (label, r) in enumerate(results.items()):
            kw = dict(color=_color(label, i), lw=0.9, label=_label(label))
            axes[0].plot(r.t, r.wa_norm, **kw)
            axes[1].plot(r.t, r.wc_norm, **kw)
            axes[2].plot(r.t, r.value, **kw)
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
            ax.bar(x + (i - (n - 1) / 2) * width, values, width, color=_color(label, i),
                   label=_label(label))  # fmt: skip
        ax.set_xticks(x, [f"{p:g}" for p in payloads])
        ax.set_xlabel("payload mp [kg]")
        ax.set_ylabel("Mz [rad]")
        _legend(fig, ax)
        return _save(fig, path)


def standard_figures(
    results: Mapping[str, SimulationResult], out_dir: str | Path, window: float | None = None,
    prefix: str = "",
) -> list[Path]:  # fmt: skip
    """The usual set for a folder of runs: tracking (first learning run, else the first),
    errors of every run on one axis, compound estimates against the truth, control inputs,
    and weight norms and critic value of the learning runs."""
    out_dir = Path(out_dir)
    if not results:
        return []
    learning = {k: r for k, r in results.items() if np.any(r.wa_norm)} or dict(results)
    main = next(iter(learning.values()))
    return [
        plot_tracking(main, out_dir / f"{prefix}tracking.png"),
        plot_errors(results, out_dir / f"{prefix}errors.png", window=window),
        plot_estimates(results, out_dir / f"{prefix}estimate.png"),
        plot_inputs(results, out_dir / f"{prefix}inputs.png"),
        plot_learning(learning, out_dir / f"{prefix}learning.png"),
    ]

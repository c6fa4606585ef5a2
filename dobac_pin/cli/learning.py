"""``dobac-pin simulate``'s learning options: ``--episodes N``, ``--initial-state FILE``,
``--save-state FILE`` (:mod:`dobac_pin.studies.episodes`)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

from ..control.registry import REGISTRY, canonical_name
from ..model.arm import Arm
from ..reference.base import Reference
from ..sim.metrics import joint_units
from ..sim.result import SimulationResult
from ..studies.episodes import Learning, state_paths
from ..studies.learning_study import final_over_best
from ..studies.spec import RunSpec
from ..viz.learned_map import FIGURE as MAP
from ..viz.learned_map import plot_learned_map
from .arg_types import positive_int


def add_learning_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--episodes",
        type=positive_int("--episodes"),
        default=None,
        metavar="N",
        help="run the task N times per controller, each from the learned state the "
        "last left (the plant reset, the observers restarted); the metrics, "
        "files and figures are the last episode's, the learning curve "
        "goes to metrics.json, learning_curve.png and report.html "
        "(default 1)",
    )
    p.add_argument(
        "--initial-state",
        type=Path,
        action="append",
        default=[],
        metavar="FILE",
        help="start the controller this state is of (a file --save-state wrote) "
        "from its learned weights and actor normalisation; refused if it was "
        "trained on another arm, model, config or RBF layout (repeatable: one "
        "per controller)",
    )
    p.add_argument(
        "--save-state",
        type=Path,
        metavar="FILE",
        help="save each controller's learned state at the end (.npz: plain arrays "
        "and JSON); with several controllers, FILE with the controller's name "
        "before the suffix (learned.controller1.npz, ...)",
    )


def learning_from_args(
    args: argparse.Namespace,
    spec: RunSpec,
    arm: Arm,
    reference: Reference,
) -> Learning | None:
    """The run's :class:`Learning` from the flags (None without any), its states read and
    checked against the run and its files checked writable, new unless ``--force``
    (``simulate`` has kept them off its other outputs and inputs:
    :func:`~dobac_pin._validation.check_paths`), before anything runs."""
    episodes = getattr(args, "episodes", None)
    initial = getattr(args, "initial_state", None) or []
    save = getattr(args, "save_state", None)
    if episodes is None and not initial and save is None:
        return None
    paths = state_paths(save, list(spec.controllers)) if save is not None else {}
    learning = Learning(episodes or 1, {str(p): p for p in initial}, paths, args.force)
    learning.check(spec, arm, reference)
    return learning


def learners(results: Mapping[str, SimulationResult]) -> dict[str, SimulationResult]:
    """The runs of ``results`` (by name) whose controller's learned map can be drawn
    against the true f + d (its registry entry's ``draws_a_map``: an actor on f + d, not
    ILC's table of the task's time nor model-aware DOBAC's residual of the nominal model)
    and that did not diverge."""
    return {
        name: r
        for name, r in results.items()
        if REGISTRY[canonical_name(r.controller)].draws_a_map and not r.diverged
    }


def report_learning(
    curves: dict,
    learning: Learning,
    arm: Arm,
    out: Path,
    results: Mapping[str, SimulationResult] | None = None,
    window: float | None = None,
) -> list[Path]:
    """After the runs: the learning table and figure (for more than one episode), and the
    learned map of the last episode of each run of ``results`` whose controller learns
    (over the metric ``window``); returns the figures written."""
    written: list[Path] = []
    if learning.episodes > 1 and curves:
        from ..viz.learning import FIGURE, learning_table, plot_learning_curve

        print(f"\n{arm.name}: learning over {learning.episodes} episodes")
        print(learning_table(curves))
        units = sorted(set(joint_units(arm)))
        written.append(
            plot_learning_curve(
                curves,
                out / FIGURE,
                title=f"{arm.name}: learning over episodes",
                unit=" or ".join(units),
                ratios={name: final_over_best(records) for name, records in curves.items()},
            )
        )
    learned = learners(results or {})
    if learning.episodes > 1 and learned:
        written.append(
            plot_learned_map(
                {name: (r,) for name, r in learned.items()},
                out / MAP,
                window=window,
                title=f"{arm.name}: what the actor learned by episode {learning.episodes}",
                episodes={name: (learning.episodes,) for name in learned},
            )
        )
    return written

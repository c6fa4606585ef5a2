"""One constrained Optuna study per controller: the best worst-joint Mz whose torque is at
most ``budget`` times as rough as pd's in the same setting.

Each trial runs the controller at the gains the sampler asks for (its search space:
:mod:`.space`) on the tuning setting (the specification, its sensor's noise at the
tuning seed) and reports the worst joint's Mz over the metric window as the objective,
and ``roughness_ratio - budget`` as its constraint (<= 0 is feasible: Optuna's
``trial.set_constraint``, which the TPE sampler weighs). A trial whose run diverged or ended
non-finite is a failed trial (Optuna's FAIL state, its error kept), and the study goes on.

Trials are asked a batch at a time (Optuna's ask and tell), as many as there are
workers, and run side by side (:class:`~.evaluate.Judge`). Several processes may work on
one study at once (one storage, :mod:`.storage`): each asks until the study holds
``trials`` trials (finished, failed or running), so that together they run ``trials``.
A study that is stopped (Ctrl-C) marks the trials it had asked as failed and
``interrupted``; they do not count, and the next run asks for them again.
"""

from __future__ import annotations

import math
import os
import socket
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import optuna
from optuna.distributions import BaseDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState

from ...exceptions import ConfigError
from ..spec import RunSpec
from .evaluate import Judge
from .space import Dimension, apply, clipped, gains_of, search_space

RATIO = "roughness_ratio"  # a trial's user attribute: its worst roughness over pd's [1]
BUDGET = "roughness_budget"  # a trial's constraint: roughness_ratio - budget (<= 0: within)
INTERRUPTED = "interrupted"  # a trial's user attribute: asked, then the run was stopped
WORKER = "worker"  # a trial's user attribute: the host and process that ran it


def distributions(space: Sequence[Dimension]) -> dict[str, BaseDistribution]:
    """Optuna's distribution for each gain of a search space."""
    out: dict[str, BaseDistribution] = {}
    for d in space:
        if d.integer:
            out[d.name] = IntDistribution(int(d.low), int(d.high), log=d.log)
        else:
            out[d.name] = FloatDistribution(float(d.low), float(d.high), log=d.log)
    return out


def sampler(seed: int, space: Sequence[Dimension]) -> optuna.samplers.BaseSampler:
    """The TPE sampler of a study (multivariate over several gains; a constant liar for
    the trials asked together). It weighs each trial's constraint, which :meth:`StudyRun.tell`
    sets (``trial.set_constraint``: feasible where <= 0)."""
    return optuna.samplers.TPESampler(
        seed=seed,
        multivariate=len(space) > 1,
        constant_liar=True,
        n_startup_trials=min(10, max(len(space) * 2, 4)),
    )


def counted(study: optuna.Study) -> int:
    """The trials that count toward the study's total: finished, failed (not interrupted)
    and running (not those waiting in the queue)."""
    return sum(
        t.state in (TrialState.COMPLETE, TrialState.RUNNING)
        or (t.state == TrialState.FAIL and not t.user_attrs.get(INTERRUPTED))
        for t in study.get_trials(deepcopy=False)
    )


@dataclass
class StudyRun:
    """What one controller's study needs: the controller, its search space, the tuning
    setting, the episodes a learner is judged at, pd's worst roughness there [N m], the
    budget and the number of trials the study should hold."""

    controller: str
    spec: RunSpec
    episodes: int
    baseline_roughness: float
    budget: float
    trials: int

    @property
    def space(self) -> tuple[Dimension, ...]:
        return search_space(self.controller)

    def defaults(self) -> dict[str, float]:
        """The specification's own gains, in the space's ranges (the first trial)."""
        return clipped(self.controller, gains_of(self.spec, self.controller))

    def job(self, params: Mapping[str, float]):
        return (apply(self.spec, self.controller, params), self.controller, self.episodes)

    def tell(self, study: optuna.Study, trial: optuna.Trial, figures: Mapping) -> None:
        """Report a trial's figures (:func:`~.evaluate.trial_record`) to the study."""
        if "error" in figures:
            trial.set_user_attr("error", str(figures["error"])[:500])
            study.tell(trial, state=TrialState.FAIL)
            return
        ratio = figures["roughness"] / self.baseline_roughness
        trial.set_user_attr(RATIO, float(ratio))
        trial.set_constraint(BUDGET, float(ratio) - self.budget)
        trial.set_user_attr("roughness", float(figures["roughness"]))
        trial.set_user_attr("Mz_joints", figures["Mz_joints"])
        study.tell(trial, figures["Mz"])


def optimise(
    study: optuna.Study,
    job: StudyRun,
    judge: Judge,
    batch: int,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Run ``job``'s study until it holds ``job.trials`` trials, ``batch`` at a time; a
    new study starts from the specification's own gains."""
    dists = distributions(job.space)
    if not study.get_trials(deepcopy=False):
        study.enqueue_trial(job.defaults(), skip_if_exists=True)
    while True:
        done = counted(study)
        if progress is not None:
            progress(min(done, job.trials), job.trials)
        ask = min(batch, job.trials - done)
        if ask <= 0:
            return
        asked = [study.ask(dists) for _ in range(ask)]
        who = f"{socket.gethostname()}:{os.getpid()}"
        for t in asked:  # which process ran it (several may share the study)
            t.set_user_attr(WORKER, who)
        jobs, refused = [], {}
        for t in asked:  # gains their controller refuses (a check across gains) fail here
            try:
                jobs.append((t, job.job(t.params)))
            except ConfigError as exc:
                refused[t.number] = {"error": f"gains refused: {exc}"}
        try:
            results = judge([j for _, j in jobs])
        except BaseException:  # stopped (Ctrl-C) or a worker's failure: nothing left running
            for t, _ in jobs:
                t.set_user_attr(INTERRUPTED, True)
                study.tell(t, state=TrialState.FAIL)
            for t in asked:
                if t.number in refused:
                    job.tell(study, t, refused[t.number])
            raise
        figures_of = dict(refused)
        figures_of.update({t.number: r for (t, _), r in zip(jobs, results, strict=True)})
        for t in asked:
            job.tell(study, t, figures_of[t.number])


def trial_rows(study: optuna.Study, budget: float) -> list[dict]:
    """Every trial of a study as a plain record: number, state, gains, Mz [rad],
    roughness ratio, whether it is within the budget, and the error of a failed one."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state not in (TrialState.COMPLETE, TrialState.FAIL):
            continue
        ratio = t.user_attrs.get(RATIO)
        row = {
            "number": t.number,
            "state": t.state.name,
            "gains": dict(t.params),
            "Mz": t.value if t.state == TrialState.COMPLETE else None,
            "roughness_ratio": ratio,
            "feasible": t.state == TrialState.COMPLETE and ratio is not None and ratio <= budget,
        }
        if "error" in t.user_attrs:
            row["error"] = t.user_attrs["error"]
        if t.user_attrs.get(INTERRUPTED):
            row["interrupted"] = True
        if WORKER in t.user_attrs:
            row["worker"] = t.user_attrs[WORKER]
        rows.append(row)
    return rows


def best_row(rows: Sequence[Mapping]) -> dict | None:
    """The feasible trial of least Mz (the lower number on a tie), or None."""
    feasible = [r for r in rows if r["feasible"]]
    return dict(min(feasible, key=lambda r: (r["Mz"], r["number"]))) if feasible else None


def pareto(rows: Sequence[Mapping]) -> list[int]:
    """The numbers of the finished trials no other beats in both Mz and roughness ratio
    (lower is better in both), by increasing roughness ratio."""
    done = [r for r in rows if r["Mz"] is not None and r["roughness_ratio"] is not None]
    done.sort(key=lambda r: (r["roughness_ratio"], r["Mz"]))
    front, best = [], math.inf
    for r in done:
        if r["Mz"] < best:
            front.append(r["number"])
            best = r["Mz"]
    return front


def importances(study: optuna.Study) -> dict[str, float]:
    """Each gain's importance to the objective over the finished trials, normalised to sum
    to 1 (Optuna's PED-ANOVA, :func:`optuna.importance.get_param_importances`: how much
    each gain's distribution among the best trials differs from the rest; it needs no
    scikit-learn, which fANOVA does); a single gain has it all; none for a study without
    gains or with fewer than two distinct trials."""
    complete = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    names = sorted({k for t in complete for k in t.params})
    if not names:
        return {}
    if len(names) == 1:
        return {names[0]: 1.0}
    if len({tuple(sorted(t.params.items())) for t in complete}) < 2:
        return {}
    evaluator = optuna.importance.PedAnovaImportanceEvaluator()
    try:
        found = optuna.importance.get_param_importances(study, evaluator=evaluator)
    except (RuntimeError, ValueError, ZeroDivisionError) as exc:  # too few, or degenerate
        raise ConfigError("importances", study.study_name, str(exc)) from None
    return {k: float(v) for k, v in found.items()}


def check_budget(budget: float) -> float:
    if not (isinstance(budget, int | float) and math.isfinite(budget) and budget > 0):
        raise ConfigError(
            "budget", budget, "must be a finite number > 0 (the roughness ratio allowed)"
        )
    return float(budget)

"""Learning that lasts: a task run again and again from what the controller learned, and
what that buys.

An **episode** is one run of the task from its start (the plant on the reference at
t = 0); the next episode starts from the learned state the last one left (the actor's and
the critic's weights, or an ILC controller's table, which it learns from each episode's
measured error after the episode: ``learn_episode``; the controller's ``learned_state``),
its observers and estimators
restarted from the plant's state, as a repeated move of a rig starts from rest
(:func:`dobac_pin.sim.simulate` with ``keep="learned"``). :func:`run_episodes` runs them
and records, per episode (:func:`episode_record`): Mz, the compound estimate's error, the
actor's share of the compensation and the weights' norms, so that a learning curve shows
whether the episodes lower the tracking error.

:func:`transfer` runs another reference from a trained state and from zero.
:class:`Learning` is what :func:`dobac_pin.studies.run` (and the command line's
``--episodes``, ``--initial-state``, ``--save-state``) does with a specification's runs.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validation import check_allocation, check_paths, check_work, check_writable
from ..control.base import TrackingController
from ..control.registry import canonical_name
from ..control.state_file import ControllerState, read_header
from ..exceptions import ConfigError, shown
from ..model.arm import Arm
from ..reference.base import Reference
from ..sim.checks import ticks as run_ticks
from ..sim.loop import simulate
from ..sim.metrics import run_record, window_mask
from ..sim.result import SimulationResult
from .build import build_run
from .spec import RunSpec

Progress = Callable[[int, int], None]


class StateNotSavedWarning(UserWarning):
    """A controller's learned state was not saved where ``save`` asked: its run diverged
    (the rest of the run's output is written)."""


def _rms_norm(x: np.ndarray) -> float:
    """RMS over the samples of the Euclidean norm over the joints."""
    return float(np.sqrt(np.mean(np.sum(x**2, axis=1)))) if len(x) else 0.0


def actor_of_truth(result: SimulationResult, window: float) -> float:
    """RMS ||f_hat|| / RMS ||f + d|| over the last ``window`` s: the size of what the actor
    learned against the true lumped term it is meant to carry."""
    m = window_mask(result, window)
    truth = _rms_norm(result.lumped_true[m])
    return _rms_norm(result.f_hat[m]) / truth if truth > 0 else 0.0


def episode_record(result: SimulationResult, window: float, episode: int) -> dict:
    """What one episode leaves in a learning curve: ``episode`` (from 1), Mz per joint and
    its maximum over the joints ``Mz_max`` [rad or m], the compound estimate's relative RMS
    error per joint (:func:`~dobac_pin.sim.metrics.estimate_rel_rms`) and its maximum,
    :func:`~dobac_pin.sim.metrics.actor_share`, :func:`actor_of_truth`, over the last
    ``window`` s, and the norms of the actor's and the critic's weights at the episode's
    end; for an episode that diverged, the error instead of the indices."""
    record = run_record(result, window)
    if "error" in record:
        return {"episode": episode, "error": record["error"]}
    rel = record["estimate_rel_rms"]  # the run record's indices, over the same window
    return {
        "episode": episode,
        "Mz": record["Mz"],
        "Mz_max": float(max(record["Mz"])),
        "estimate_rel_rms": rel,
        "estimate_rel_rms_max": float(max(rel)),
        "actor_share": record["actor_share"],
        "actor_of_truth": actor_of_truth(result, window),
        "wa_norm": float(result.wa_norm[-1]),
        "wc_norm": float(result.wc_norm[-1]),
    }


@dataclass
class Episodes:
    """The episodes of a task: one record per episode (:func:`episode_record`), the last
    episode's result, the learned state after it, and every result when they were kept."""

    records: list[dict]
    result: SimulationResult
    state: ControllerState
    results: list[SimulationResult] = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        return self.result.diverged


#: One episode's own cost beside its ticks, in integrator steps: the plant and the
#: controller reset, the result built and its record made (measured: 1.4-1.7 ms an
#: episode on the paper arm, where a step costs 15-40 us; counted as 100 steps).
EPISODE_STEPS = 100
#: What one episode's record (:func:`episode_record`) holds in memory [bytes], beside
#: PER_JOINT_RECORD_BYTES for each joint (measured: about 1.3 kB for 2 joints).
RECORD_BYTES = 1000
PER_JOINT_RECORD_BYTES = 300


def check_episodes(episodes: int, ticks: int, runs: int, nv: int) -> None:
    """Refuse, before anything runs, ``episodes`` episodes of ``ticks`` integrator steps
    for each of ``runs`` controllers beyond the work limit
    (:func:`~dobac_pin._validation.check_work`: each episode counted as its ticks plus
    :data:`EPISODE_STEPS`, so that many short episodes cannot escape it) or whose records
    (one per episode, kept for the learning curve) exceed the memory budget
    (:func:`~dobac_pin._validation.check_allocation`)."""
    steps = float(ticks + EPISODE_STEPS) * episodes * runs
    check_work(
        "the episodes",
        steps,
        f"{episodes} episodes x {runs} controller(s) x ({ticks} steps + {EPISODE_STEPS} for "
        "the episode's own reset and record): fewer episodes, controllers or a shorter run",
    )
    check_allocation(
        f"the learning curve of {episodes} episodes x {runs} controller(s)",
        float(episodes) * runs * (RECORD_BYTES + PER_JOINT_RECORD_BYTES * nv),
        "fewer episodes",
    )


def run_episodes(
    plant,
    controller: TrackingController,
    reference: Reference,
    duration: float,
    episodes: int,
    window: float | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    max_velocity: float = 1e3,
    record_every: int = 1,
    progress: Progress | None = None,
    monitor: Callable | None = None,
    keep_results: bool = False,
    sensor=None,
) -> Episodes:
    """Run the task ``episodes`` times, each from the learned state the last one left,
    the plant reset to (q0, v0) (default: on the reference at t = 0), the controller's
    observers and estimators restarted. The first episode starts from the learned state
    the controller has: zero as built, or one loaded (:meth:`ControllerState.apply`).

    ``window`` [s] of the indices: the second half of an episode by default. A diverged
    episode ends the series (its record holds the error). ``progress(done, total)``
    counts ticks over all the episodes; ``keep_results`` keeps every episode's result
    (memory: one result per episode), else only the last.
    """
    if not (isinstance(episodes, int) and episodes >= 1):
        raise ConfigError("episodes", episodes, "must be an integer >= 1")
    window = duration / 2 if window is None else window
    if controller.episodic and record_every != 1:
        raise ConfigError(
            "record_every",
            record_every,
            f"must be 1 for {controller.name}: it learns from every tick of an episode",
        )
    n, _ = run_ticks(duration, controller.dt)
    check_episodes(episodes, n, 1, controller.nv)
    records: list[dict] = []
    results: list[SimulationResult] = []
    result = None
    for e in range(episodes):
        bar = None
        if progress is not None:  # the ticks over all the episodes
            bar = lambda done, total, e=e: progress(e * n + done, episodes * n)  # noqa: E731
        result = simulate(
            plant,
            controller,
            reference,
            duration,
            q0=q0,
            v0=v0,
            max_velocity=max_velocity,
            progress=bar,
            record_every=record_every,
            monitor=monitor,
            on_divergence="return",
            keep="learned",
            sensor=sensor,
            keep_measured=controller.episodic,
        )
        if not result.diverged:
            controller.learn_episode(result)  # ILC: the next episode's table
        result.meta["episode"] = e + 1
        records.append(episode_record(result, window, e + 1))
        if keep_results:
            results.append(result)
        if result.diverged:
            break
    assert result is not None
    end = None if result.diverged else result.start + result.duration
    state = ControllerState.of(controller, time=end, meta={"episodes": len(records)})
    return Episodes(records, result, state, results)


def state_paths(path: str | Path, names: list[str]) -> dict[str, Path]:
    """Where each controller's learned state is saved for ``--save-state PATH``: PATH for
    a single controller, else PATH with the controller's name before its suffix
    (``learned.npz`` -> ``learned.controller1.npz``, ...), by canonical name."""
    path = Path(path)
    canonical = [canonical_name(n) for n in names]
    if len(canonical) == 1:
        return {canonical[0]: path}
    suffix = path.suffix or ".npz"
    return {
        n: path.with_name(f"{path.stem if path.suffix else path.name}.{n}{suffix}")
        for n in canonical
    }


@dataclass(frozen=True)
class Learning:
    """What a specification's runs do beyond one run from zero: ``episodes`` of the task
    per controller, the learned state each controller starts from (``initial``, by
    controller name: a :class:`ControllerState` or a path, whose header is read at once
    and its arrays by :meth:`check`, held to the controller it is loaded into), and where
    each saves its learned state at the end (``save``, by name; see :func:`state_paths`:
    a file that exists is refused unless ``force``)."""

    episodes: int = 1
    initial: Mapping[str, ControllerState | str | Path] = field(default_factory=dict)
    save: Mapping[str, str | Path] = field(default_factory=dict)
    force: bool = False  # replace an existing file at a save path (as --force does)

    def __post_init__(self) -> None:
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ConfigError("episodes", self.episodes, "must be an integer >= 1")
        initial: dict[str, ControllerState | Path] = {}
        for value in self.initial.values():
            # a file's header only: its arrays are read by check(), once the controller
            # it is to be loaded into says what they must be
            if isinstance(value, ControllerState):
                name, source = value.controller, value.source
            else:
                name, source = str(read_header(value)["controller"]), str(value)
            if name in initial:
                raise ConfigError(
                    "initial state",
                    source,
                    f"is a second state for {name} (give one per controller)",
                )
            initial[name] = value if isinstance(value, ControllerState) else Path(value)
        object.__setattr__(self, "initial", initial)
        object.__setattr__(self, "save", {canonical_name(k): Path(v) for k, v in self.save.items()})

    def check(self, spec: RunSpec, arm: Arm, reference: Reference | None = None) -> None:
        """Before anything runs: every initial state is for a controller the
        specification runs, on this arm, with this config and layout
        (:meth:`ControllerState.check_fits`), every state to save is for one of them, its
        file can be written and the controller's fixed parameters can be saved (a NaN or
        an infinity other than an effort limit of +inf would be refused only after the
        run), and the episodes of every controller stay under the work limit and the
        memory budget (:func:`check_episodes`: 10^8 episodes are refused, not started,
        however short each is)."""
        ticks = run_ticks(spec.duration, spec.law.dt)[0] * spec.plant.substeps
        check_episodes(self.episodes, ticks, len(spec.controllers), arm.nv)

        names = {canonical_name(n) for n in spec.controllers}
        for what, keys in (("initial state", self.initial), ("--save-state", self.save)):
            for key in keys:
                if key not in names:
                    raise ConfigError(
                        what,
                        key,
                        f"is for a controller the run does not run "
                        f"(it runs {', '.join(sorted(names))})",
                    )
        for name in sorted(set(self.initial) | set(self.save)):
            _, controller, _ = build_run(spec, name, arm, reference)
            if name in self.initial:
                state = self.initial[name]
                if not isinstance(state, ControllerState):  # read now, held to the controller
                    state = ControllerState.load(state, like=controller)
                    self.initial[name] = state
                state.check_fits(controller)
            if name in self.save:
                check_writable("--save-state", self.save[name])
                if self.save[name].exists() and not self.force:
                    raise ConfigError(
                        "--save-state",
                        str(self.save[name]),
                        "exists (pass --force to replace it, or give another path)",
                    )
                problem = ControllerState.of(controller).problem()
                if problem is not None:
                    raise ConfigError(
                        "--save-state",
                        str(self.save[name]),
                        f"cannot hold the state of {name} as built: {problem}",
                    )

    def check_targets(self, writes: Mapping[str | Path, str]) -> None:
        """Before anything runs: no state is to be saved to a file the run also writes
        (``writes``: each such path and what it is), which would overwrite it or be
        overwritten, nor two states to one file (ConfigError, by
        :func:`~dobac_pin._validation.check_paths`)."""
        check_paths(
            [("out_dir", p, what) for p, what in writes.items()]
            + [("--save-state", p, f"the learned state of {n}") for n, p in self.save.items()]
        )

    def run(
        self,
        plant,
        controller: TrackingController,
        reference: Reference,
        spec: RunSpec,
        progress: Progress | None = None,
        monitor: Callable | None = None,
    ) -> tuple[SimulationResult, dict]:
        """One controller's part of a specification's runs: its initial state loaded, its
        episodes run, its final state saved. Returns the last episode's result and what
        the run's record adds (``episodes``: the learning curve; ``initial_state`` and
        ``state_file``: the files read and written)."""
        extra: dict = {}
        state = self.initial.get(controller.name)
        if state is not None and not isinstance(state, ControllerState):
            state = ControllerState.load(state, like=controller)
        if state is not None:
            state.apply(controller, part="learned")
            extra["initial_state"] = state.source
        done = run_episodes(
            plant,
            controller,
            reference,
            spec.duration,
            self.episodes,
            window=spec.metric_window,
            max_velocity=spec.max_velocity,
            record_every=spec.record_every,
            progress=progress,
            monitor=monitor,
            sensor=spec.sensor,
        )
        extra["episodes"] = done.records
        done.result.meta["episodes"] = self.episodes
        target = self.save.get(controller.name)
        if target is not None:
            problem = (
                str(done.result.divergence["message"]) if done.diverged else done.state.problem()
            )
            if problem is None:
                done.state.save(target)
                extra["state_file"] = str(target)
            else:
                message = f"the learned state of {controller.name} was not saved to {shown(target)}"
                warnings.warn(f"{message}: {problem}", StateNotSavedWarning, stacklevel=2)
        return done.result, extra


def transfer(
    spec: RunSpec,
    name: str,
    arm: Arm,
    test: Reference,
    state: ControllerState,
    episodes: int = 1,
) -> dict[str, list[dict]]:
    """Run controller ``name`` of ``spec`` on ``test`` (another reference than the one
    ``state`` was trained on) for ``episodes`` episodes, from the trained ``state`` and
    from zero: the learning curves ``{"from_trained", "from_zero"}``, each a list of
    :func:`episode_record`.

    Both run as the specification's own runs do: under its sensor model and its
    ``record_every``. From the trained state the controller keeps the training's actor
    normalisation (see :mod:`dobac_pin.control.state_file`); from zero it normalises on
    ``test``."""
    out = {}
    for key, start in (("from_trained", state), ("from_zero", None)):
        plant, controller, _ = build_run(spec, name, arm, test)
        if start is not None:
            start.apply(controller, part="learned")
        out[key] = run_episodes(
            plant,
            controller,
            test,
            spec.duration,
            episodes,
            window=spec.metric_window,
            max_velocity=spec.max_velocity,
            record_every=spec.record_every,
            sensor=spec.sensor,  # the specification's sensing, as its own runs have
        ).records
    return out

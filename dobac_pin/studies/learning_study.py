"""The learning study: what the episodes buy a learning controller, and whether what it
learned carries to motions it was not trained on.

For each learning controller (a registry entry with ``learns``) on one arm, at the
specification's gains (a ``tuned.toml`` from ``dobac-pin tune``, or the library's
defaults) and sensing:

1. **the learning curve**: ``episodes`` episodes of the training reference on the training
   noise seed (:func:`~dobac_pin.studies.episodes.run_episodes`), each from what the last
   learned, and its last episode's Mz over its best's (:func:`final_over_best`: the
   learning drifts when this grows above 1);
2. **transfer**: the trained state run once on each test reference, on held-out noise
   seeds, against the same controller from zero
   (:func:`~dobac_pin.studies.episodes.transfer`) and against non-learning peers given by
   name. Each test reference is classified against the **trained box**
   (:class:`TrainedBox`): *inside* when every sample of its (s, s') lies in the training
   reference's per-joint range of (s, s'), grown by ``tolerance`` of its width, *beyond*
   otherwise.

The indices are the worst joint's Mz (max |z1| over the metric window) [rad, or m].
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_work
from ..control.dobac_eso import BoxGuardWarning
from ..control.registry import REGISTRY, canonical_name
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..reference.base import Reference, reference_range, sample_table
from ..reference.minjerk import MinimumJerk
from ..reference.sine import RampedSine
from ..sim.checks import ticks as run_ticks
from ..sim.result import SimulationResult
from .build import build_run
from .episodes import EPISODE_STEPS, run_episodes, transfer
from .references import ReferenceSpec, check_reference_limits
from .spec import RunSpec

#: Where a reference may stray beyond the trained box and still be inside it: this
#: fraction of the box's width on each coordinate (the actor's normalisation grows the
#: box by its own margin, ``actor_margin``).
TOLERANCE = 0.01
SAMPLES = 4001  # the samples of a reference over the run (as the actor's normalisation)
#: The default test references' sizes against the training reference's box: (amplitude,
#: speed) factors of a sine and a minimum-jerk move inside it, and of a minimum-jerk
#: move beyond it (larger and faster).
INSIDE, BEYOND = 0.6, 1.5
SEGMENT_TIME = 2.0  # [s] of the small minimum-jerk move
MARGIN = 0.05  # [rad or m] kept from the joint limits by the larger move


def default_tests(box: TrainedBox, arm: Arm) -> dict[str, Reference]:
    """Three test references made from the trained box (per joint its centre c, half-width
    h and peak speed V): a sine about c of amplitude 0.6 h at 0.6 times the frequency (w =
    0.6 V / h: 0.36 times the peak speed), a cyclic minimum-jerk move c -> c + 0.6 h ->
    c -> c - 0.6 h in 2 s segments, both inside the box; and the same move of 1.5 h (kept
    0.05 inside the joint limits) with segments short enough for 1.5 times the peak speed
    on every joint (one segment time for all: more on the joints that need less), beyond
    it."""
    c, h = (box.s_lo + box.s_hi) / 2, (box.s_hi - box.s_lo) / 2
    speed = np.maximum(abs(box.v_lo), abs(box.v_hi))
    moving = (h > 0) & (speed > 0)
    omega = np.where(moving, INSIDE * speed / np.where(moving, h, 1.0), 1.0)
    lo, hi = arm.position_limits()
    home = arm.angles(arm.q_home)
    top = np.minimum(c + BEYOND * h, hi - home - MARGIN)
    bottom = np.maximum(c - BEYOND * h, lo - home + MARGIN)
    # the minimum-jerk profile's peak speed is 1.875 (step) / T
    steps = np.maximum(top - c, c - bottom)
    fast = BEYOND * speed
    segment = float(np.min(1.875 * steps[moving] / fast[moving])) if moving.any() else 1.0
    return {
        f"sine, {INSIDE:g}x amplitude and frequency": RampedSine(
            tuple(INSIDE * h), tuple(omega), (0.0,), tuple(c), nv=arm.nv
        ),
        f"minjerk, {INSIDE:g}x amplitude": MinimumJerk(
            tuple(map(tuple, (c, c + INSIDE * h, c, c - INSIDE * h))), SEGMENT_TIME
        ),
        f"minjerk, {BEYOND:g}x amplitude, >= {BEYOND:g}x speed": MinimumJerk(
            tuple(map(tuple, (c, top, c, bottom))), segment
        ),
    }


Progress = Callable[[str], None]


def final_over_best(records: Sequence[Mapping]) -> float:
    """A learning curve's last episode's ``Mz_max`` over its least: 1 when the last
    episode is the best; inf when an episode diverged (it ends the curve) or a value is
    missing."""
    if not records:
        raise ConfigError("learning curve", records, "has no episode")
    values = [r.get("Mz_max") for r in records]
    if any(not isinstance(v, int | float) or not np.isfinite(v) for v in values):
        return float("inf")
    best = min(values)
    return float(values[-1] / best) if best > 0 else (1.0 if values[-1] == 0 else float("inf"))


@dataclass(frozen=True)
class TrainedBox:
    """The trained box: per joint, the range of the training reference's ``s`` [rad or m]
    and ``s'`` [rad/s or m/s] over the run (``SAMPLES`` samples, as the actor's
    normalisation takes it: :func:`~dobac_pin.control.dobac.actor_normalisation`)."""

    s_lo: np.ndarray
    s_hi: np.ndarray
    v_lo: np.ndarray
    v_hi: np.ndarray

    @classmethod
    def of(cls, reference: Reference, duration: float) -> TrainedBox:
        (s_lo, s_hi), (v_lo, v_hi) = reference_range(reference, duration, SAMPLES)
        return cls(*(np.asarray(x, dtype=float) for x in (s_lo, s_hi, v_lo, v_hi)))

    def outside_fraction(
        self, reference: Reference, duration: float, tolerance: float = TOLERANCE
    ) -> float:
        """The fraction of ``reference``'s samples over [0, ``duration``] whose (s, s')
        leaves the box, grown on each coordinate by ``tolerance`` of its width."""
        if reference.nv != len(self.s_lo):
            raise ConfigError(
                "reference",
                reference.nv,
                f"has another number of joints than the box's {len(self.s_lo)}",
            )
        s, sd, _ = sample_table(reference, np.linspace(0.0, duration, SAMPLES))
        x = np.hstack((s, sd))
        lo = np.concatenate((self.s_lo, self.v_lo))
        hi = np.concatenate((self.s_hi, self.v_hi))
        grow = tolerance * (hi - lo) + 1e-12
        out = np.any((x < lo - grow) | (x > hi + grow), axis=1)
        return float(np.mean(out))

    def classify(self, reference: Reference, duration: float, tolerance: float = TOLERANCE) -> dict:
        """Where ``reference`` lies against the box: ``where`` ("inside": no sample
        leaves it, else "beyond"), ``outside_fraction``, and, against the trained
        reference, ``amplitude_ratio`` (the widest ratio, over the joints, of the range
        of s) and ``speed_ratio`` (the largest ratio of max |s'|)."""
        fraction = self.outside_fraction(reference, duration, tolerance)
        test = TrainedBox.of(reference, duration)
        width, width_test = self.s_hi - self.s_lo, test.s_hi - test.s_lo
        speed = np.maximum(abs(self.v_lo), abs(self.v_hi))
        speed_test = np.maximum(abs(test.v_lo), abs(test.v_hi))
        moving, fast = width > 0, speed > 0
        return {
            "where": "inside" if fraction == 0 else "beyond",
            "outside_fraction": fraction,
            "amplitude_ratio": float(np.max(width_test[moving] / width[moving]))
            if moving.any()
            else None,
            "speed_ratio": float(np.max(speed_test[fast] / speed[fast])) if fast.any() else None,
        }

    def record(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("s_lo", "s_hi", "v_lo", "v_hi")}


def learners_and_peers(controllers: Sequence[str], peers: Sequence[str]) -> tuple[list, list]:
    """The canonical names of the learning controllers and of the peers, each checked: a
    learner must learn (its registry entry's ``learns``), a peer must not."""
    learners = [canonical_name(n) for n in controllers]
    others = [canonical_name(n) for n in peers]
    for name in learners:
        if not REGISTRY[name].learns:
            raise ConfigError(
                "controllers", name, "learns nothing: give it as a peer to compare against"
            )
    for name in others:
        if REGISTRY[name].learns:
            raise ConfigError("peers", name, "learns: give it among the learning controllers")
    if not learners:
        raise ConfigError("controllers", list(controllers), "names no learning controller")
    return list(dict.fromkeys(learners)), list(dict.fromkeys(others))


def learning_controllers() -> list[str]:
    """Every learning controller of the registry, in its order."""
    return [name for name, entry in REGISTRY.items() if entry.learns]


def describe(reference) -> dict | str:
    """A test reference as plain data: a :class:`ReferenceSpec`'s kind and parameters, a
    sine's or a minimum-jerk move's fields, else its class's name."""
    if isinstance(reference, ReferenceSpec):
        return {"kind": reference.kind, "params": dict(reference.params)}
    if isinstance(reference, RampedSine | MinimumJerk):
        return {"kind": type(reference).__name__, **dataclasses.asdict(reference)}
    return type(reference).__name__


def build_tests(
    spec: RunSpec, arm: Arm, tests: Mapping[str, ReferenceSpec | Reference]
) -> dict[str, Reference]:
    """The test references built for ``arm`` over the run, each checked as a run's own
    reference is: refused if it has another number of joints or ends before the run (a
    CSV file), a ReferenceLimitWarning for each joint it takes outside its limits."""
    built = {}
    for label, test in tests.items():
        ref = test.build(arm, spec.duration) if isinstance(test, ReferenceSpec) else test
        if ref.nv != arm.nv:
            raise ConfigError(
                f"test reference {label!r}", ref.nv, f"has {ref.nv} joints, the arm has {arm.nv}"
            )
        check_reference_limits(arm, ref, spec.duration)
        built[label] = ref
    return built


def check_study(
    spec: RunSpec,
    learners: int,
    peers: int,
    tests: int,
    episodes: int,
    heldout: int,
    names: Sequence[str] = (),
) -> None:
    """Refuse, before anything runs, a study whose runs (each learner's episodes, then per
    test reference and seed two runs per learner and one per peer), each counted as its
    ticks plus :data:`~dobac_pin.studies.episodes.EPISODE_STEPS`, exceed the work limit
    (:func:`~dobac_pin._validation.check_work`), and one whose learners ``names`` include
    one that learns from every tick of an episode (ILC) with ``record_every`` > 1."""
    for name in names:
        if REGISTRY[canonical_name(name)].cls.episodic and spec.record_every != 1:
            raise ConfigError(
                "record_every",
                spec.record_every,
                f"must be 1 with {name}: it learns from every tick of an episode",
            )
    ticks = run_ticks(spec.duration, spec.law.dt)[0] * spec.plant.substeps
    seeds = heldout if spec.sensor is not None else 1
    runs = learners * episodes + tests * seeds * (2 * learners + peers)
    check_work(
        "the learning study",
        float(ticks + EPISODE_STEPS) * runs,
        f"{runs} runs of {ticks} steps: fewer episodes, test references, held-out seeds, "
        "controllers or a shorter run",
    )


def with_seed(spec: RunSpec, seed: int) -> RunSpec:
    """``spec`` with its sensor's noise drawn from ``seed`` (as it is without a sensor)."""
    return spec if spec.sensor is None else spec.replace(sensor=spec.sensor.replace(seed=seed))


@dataclass
class LearningStudy:
    """What :func:`learning_study` found: ``record`` (plain data, for JSON: see
    :func:`learning_study`) and, per learner, the training's first and last episode's
    results (``maps``: for :func:`~dobac_pin.viz.learned_map.plot_learned_map`)."""

    record: dict
    maps: dict[str, tuple[SimulationResult, SimulationResult]] = field(default_factory=dict)


def _train(spec: RunSpec, name: str, arm: Arm, reference: Reference, episodes: int):
    """The learning curve of ``name`` on ``reference``: its records, its first and last
    results and the learned state (the first episode run apart, to keep its result)."""
    plant, controller, _ = build_run(spec, name, arm, reference)
    kw = {
        "window": spec.metric_window,
        "max_velocity": spec.max_velocity,
        "record_every": spec.record_every,
        "sensor": spec.sensor,
    }
    first = run_episodes(plant, controller, reference, spec.duration, 1, **kw)
    if episodes == 1 or first.diverged:
        return first.records, (first.result, first.result), first.state
    rest = run_episodes(plant, controller, reference, spec.duration, episodes - 1, **kw)
    records = first.records + [{**r, "episode": r["episode"] + 1} for r in rest.records]
    return records, (first.result, rest.result), rest.state


def _mz(records: list[dict]) -> float | None:
    value = records[-1].get("Mz_max") if records else None
    return float(value) if isinstance(value, int | float) else None


def _mean(values: list) -> float | None:
    good = [v for v in values if v is not None]
    return float(np.mean(good)) if len(good) == len(values) and good else None


def learning_study(
    spec: RunSpec,
    arm: Arm,
    controllers: Sequence[str] | None = None,
    tests: Mapping[str, ReferenceSpec | Reference] | None = None,
    peers: Sequence[str] = (),
    episodes: int = 10,
    seed: int = 0,
    heldout: int = 3,
    tolerance: float = TOLERANCE,
    progress: Progress | None = None,
) -> LearningStudy:
    """Train each learning controller and run what it learned on other references.

    Args:
        spec: The runs' specification (gains, plant, sensing, duration, window); its
            reference is the training reference.
        arm: The arm it runs on.
        controllers: The learning controllers (default: every one the registry has).
        tests: The test references by label (default :func:`default_tests`).
        peers: Non-learning controllers run on each test reference from zero.
        episodes: The training's episodes (>= 1).
        seed: The training's noise seed; the held-out seeds are seed + 1 .. seed +
            heldout (under ideal sensing nothing is drawn: the tests run once).
        heldout: The held-out noise seeds (>= 1).
        tolerance: The box's tolerance (:meth:`TrainedBox.outside_fraction`).
        progress: Called with a line of what runs next.

    Returns:
        :class:`LearningStudy`, its ``record``: the settings, ``box`` (the trained box),
        ``learners: {name: {curve, final_over_best (None when an episode diverged),
        best_episode, diverged}}`` and ``tests:
        {label: {reference, box, learners: {name: {from_trained, from_zero: [Mz per
        seed], refused [per seed: the guard refused the state, the run was from zero],
        mean_trained, mean_zero, trained_over_zero}}, peers: {name: {Mz,
        mean}}, ahead: {learner: {other: other's mean Mz / the learner's trained}}}}``.
    """
    names, others = learners_and_peers(controllers or learning_controllers(), peers)
    if not (isinstance(episodes, int) and episodes >= 1):
        raise ConfigError("episodes", episodes, "must be an integer >= 1")
    if not (isinstance(heldout, int) and heldout >= 1):
        raise ConfigError("heldout", heldout, "must be an integer >= 1")
    if not (isinstance(seed, int) and seed >= 0):
        raise ConfigError("seed", seed, "must be an integer >= 0")
    say = progress or (lambda line: None)
    train_spec = with_seed(spec, seed)
    reference = spec.build_reference(arm)
    box = TrainedBox.of(reference, spec.duration)
    tests = dict(default_tests(box, arm) if tests is None else tests)
    built = build_tests(spec, arm, tests)
    check_study(spec, len(names), len(others), len(built), episodes, heldout, names)
    seeds = [seed + k for k in range(1, heldout + 1)] if spec.sensor is not None else [None]
    record: dict = {
        "robot": arm.name,
        "duration_s": spec.duration,
        "window_s": spec.metric_window,
        "episodes": episodes,
        "sensor": spec.sensor and spec.sensor.record(),
        "train_seed": seed if spec.sensor is not None else None,
        "heldout_seeds": seeds,
        "tolerance": tolerance,
        "box": box.record(),
        "learners": {},
        "tests": {},
    }
    study = LearningStudy(record)
    states = {}
    for name in names:
        say(f"{name}: {episodes} episode(s) of the training reference")
        records, (first, last), state = _train(train_spec, name, arm, reference, episodes)
        values = [r.get("Mz_max", np.inf) for r in records]
        record["learners"][name] = {
            "curve": records,
            "final_over_best": ratio if np.isfinite(ratio := final_over_best(records)) else None,
            "best_episode": int(np.argmin(values)) + 1,
            "diverged": last.diverged,
        }
        if REGISTRY[canonical_name(name)].draws_a_map:  # an actor on f + d: drawn
            study.maps[name] = (first, last)
        states[name] = None if last.diverged else state
    for label, test in built.items():
        entry: dict = {
            "reference": describe(tests[label]),
            "box": box.classify(test, spec.duration, tolerance),
            "learners": {},
            "peers": {},
        }
        for name in names:
            if states[name] is None:
                entry["learners"][name] = {"error": "its training diverged"}
                continue
            say(f"{name} on {label!r}: trained and from zero, {len(seeds)} seed(s)")
            trained, zero, refused = [], [], []
            for s in seeds:
                run_spec = spec if s is None else with_seed(spec, s)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", BoxGuardWarning)
                    out = transfer(run_spec, name, arm, test, states[name])
                guard = [w for w in caught if issubclass(w.category, BoxGuardWarning)]
                for w in caught:  # every other warning as it was
                    if w not in guard:
                        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                refused.append(bool(guard))  # the guard refused the state: from zero
                trained.append(_mz(out["from_trained"]))
                zero.append(_mz(out["from_zero"]))
            mean_t, mean_z = _mean(trained), _mean(zero)
            entry["learners"][name] = {
                "from_trained": trained,
                "refused": refused,
                "from_zero": zero,
                "mean_trained": mean_t,
                "mean_zero": mean_z,
                "trained_over_zero": mean_t / mean_z if mean_t is not None and mean_z else None,
            }
        for peer in others:
            say(f"{peer} on {label!r}: {len(seeds)} seed(s)")
            mz = []
            for s in seeds:
                run_spec = spec if s is None else with_seed(spec, s)
                plant, controller, _ = build_run(run_spec, peer, arm, test)
                done = run_episodes(
                    plant,
                    controller,
                    test,
                    spec.duration,
                    1,
                    window=spec.metric_window,
                    max_velocity=spec.max_velocity,
                    record_every=spec.record_every,
                    sensor=run_spec.sensor,
                )
                mz.append(_mz(done.records))
            entry["peers"][peer] = {"Mz": mz, "mean": _mean(mz)}
        entry["ahead"] = _ahead(entry)
        record["tests"][label] = entry
    return study


def _ahead(entry: dict) -> dict:
    """Per learner, every other learner's trained mean Mz and every peer's mean Mz over
    its own trained mean (above 1: the learner is ahead by that factor)."""
    means = {n: rec.get("mean_trained") for n, rec in entry["learners"].items()}
    means.update({f"{n} (peer)": rec["mean"] for n, rec in entry["peers"].items()})
    out = {}
    for name, rec in entry["learners"].items():
        own = rec.get("mean_trained")
        if own:
            out[name] = {
                other: (m / own if m is not None else None)
                for other, m in means.items()
                if other != name
            }
    return out

"""``dobac_pin.tune``: every controller at its best under one stated roughness budget.

    spec = dp.defaults_for(arm, source).with_duration(5.0).replace(sensor=SensorConfig.realistic())
    record = dp.tune(spec, ["pd", "dob", "adrc", "dobac"], out="out/tune", budget=3.0, trials=60)

The rule (docs/tuning.md): every controller keeps the arm's feedback gains (k1, k2) and
is tuned for the least worst-joint Mz over the metric window, with the torque's roughness
(:func:`dobac_pin.sim.metrics.roughness`, worst joint) at most ``budget`` times pd's in
the same setting; a learning controller is judged at its ``episodes``-th episode. One
constrained Optuna study per controller (:mod:`.study`), persisted in ``out`` or at
``storage`` (:mod:`.storage`), so that the same call again continues it; then each
controller's best and its defaults on held-out noise seeds and a second reference
(:mod:`.validate`). Writes ``out/tuning.json`` and ``out/tuned.toml``; returns the record.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import optuna

from ...control.registry import canonical_name
from ...exceptions import ConfigError
from ...io import write_atomic, write_json
from ...model.arm import Arm
from ...progress import ProgressBar
from ..arena import fingerprint
from ..spec import RunSpec
from .evaluate import Judge
from .space import (
    BASELINE,
    apply,
    gains_of,
    learns,
    search_space,
    tunable_controllers,
    with_defaults,
)
from .storage import describe, open_storage, open_study, study_name
from .study import (
    StudyRun,
    best_row,
    check_budget,
    importances,
    optimise,
    pareto,
    sampler,
    trial_rows,
)
from .toml_out import tuned_toml
from .validate import held_out_seeds, validate, with_seed

TUNING = "tuning.json"
TUNED = "tuned.toml"
HELDOUT_SEEDS = 3  # the noise seeds the validation runs, after the tuning's own


def controller_list(controllers: str | Sequence[str] | None) -> list[str]:
    """The controllers to tune, by registry name, each once (``"all"`` or None: every
    registered controller but the oracle); an unknown name raises ControllerNotFound
    with did-you-mean, the oracle ConfigError."""
    if controllers is None or controllers == "all" or list(controllers) == ["all"]:
        return list(tunable_controllers())
    if isinstance(controllers, str):
        controllers = [controllers]
    names: list[str] = []
    for given in controllers:
        name = canonical_name(given)
        search_space(name)  # the oracle is refused here
        if name in names:
            raise ConfigError("controllers", list(controllers), f"names {name!r} twice")
        names.append(name)
    if not names:
        raise ConfigError("controllers", list(controllers), "names none")
    return names


def _count(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(name, value, f"must be an integer >= {minimum}")
    return value


def _settings(spec: RunSpec, arm: Arm, name: str, budget, episodes, seed) -> dict:
    """What a study was started under (a resumed one must match)."""
    space = [
        {"name": d.name, "low": d.low, "high": d.high, "log": d.log, "integer": d.integer}
        for d in search_space(name)
    ]
    return {
        "robot": spec.arm.robot if spec.arm is not None else arm.name,
        "controller": name,
        "budget": budget,
        "duration": spec.duration,
        "window": spec.metric_window,
        "dt": spec.law.dt,
        "episodes": episodes if learns(name) else 1,
        "seed": seed,
        "sensor": None if spec.sensor is None else spec.sensor.record(),
        "space": space,
        # the rest of the setting (plant, reference, law, this controller's defaults)
        "spec": fingerprint(spec.replace(controllers=(name,), gains={name: spec.gains[name]}), {}),
    }


def tune(
    spec: RunSpec,
    controllers: str | Sequence[str] | None = "all",
    arm: Arm | None = None,
    out: str | Path = "out/tune",
    budget: float = 3.0,
    trials: int = 60,
    episodes: int = 1,
    seed: int = 0,
    heldout: int = HELDOUT_SEEDS,
    workers: int | None = None,
    storage: str | None = None,
    executor=None,
    progress: bool = False,
) -> dict:
    """Tune ``controllers`` on ``spec``'s setting (its arm, plant, reference, duration and
    sensor: the noise drawn from ``seed``) and validate the best of each.

    Args:
        spec: the tuning setting; its gains are each controller's defaults (the first
            trial of a new study).
        controllers: registry names or aliases, or ``"all"`` (every one but the oracle).
        arm: the arm (default: the one ``spec`` names).
        out: the folder of tuning.json, tuned.toml and (without ``storage``) the studies'
            journal, ``study.journal``.
        budget: the roughness ratio allowed, worst joint over pd's (> 0).
        trials: how many trials each study holds when done (a resumed study runs the
            rest; pd and ctc, with nothing to tune, one).
        episodes: a learning controller is judged at its ``episodes``-th episode.
        seed: the tuning's noise seed and the sampler's; the validation runs the seeds
            ``seed + 1 .. seed + heldout``.
        heldout: the number of held-out noise seeds (>= 1).
        workers: trials run side by side (None: the cores).
        storage: an Optuna RDB URL (``sqlite:///...``, ``postgresql://...``) instead of
            the journal in ``out``: processes on several machines share its studies.
        executor: runs the trials instead of forked workers (``map``: a Dask client's
            ``get_executor()``).
        progress: a progress bar per study.

    Returns:
        The record written to ``out/tuning.json``: ``controllers: {name: {learns, space,
        best: {gains, Mz, roughness_ratio, number}, defaults, heldout, second_reference,
        trials, pareto, importances}}`` and the settings (docs/tuning.md).
    """
    budget = check_budget(budget)
    _count("trials", trials)
    _count("episodes", episodes)
    _count("heldout", heldout)
    _count("seed", seed, minimum=0)
    names = controller_list(controllers)
    arm = arm if arm is not None else spec.load_arm()
    spec.check_size(arm)
    out = Path(out)
    tuning = with_defaults(with_seed(spec, seed), [*names, BASELINE], arm)
    store = open_storage(out, storage)
    where = describe(storage, out)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    studies = {}  # every study opened (its settings checked) before anything runs
    for name in names:
        settings = _settings(tuning, arm, name, budget, episodes, seed)
        space = search_space(name)
        studies[name] = open_study(
            store, study_name(arm.name, name), settings, sampler(seed, space), where
        )
    judge = Judge(arm, workers, executor)
    (base,) = judge([(tuning, BASELINE, 1)])
    if "error" in base or not base["roughness"] > 0:
        reason = base.get("error", "its torque does not change from tick to tick")
        raise ConfigError(
            "spec", arm.name, f"pd gives no roughness to compare with in this setting: {reason}"
        )
    batch = workers if workers is not None else judge.workers
    for name in names:
        k = episodes if learns(name) else 1
        job = StudyRun(
            name, tuning, k, base["roughness"], budget, trials if search_space(name) else 1
        )
        bar = ProgressBar(f"{arm.name}: tune {name}", enabled=progress)
        optimise(studies[name], job, judge, max(1, batch), progress=bar)
    record = _record(tuning, arm, names, studies, budget, episodes, seed, where, base)
    seeds = held_out_seeds(tuning, [seed + 1 + i for i in range(heldout)])
    plan = {
        name: (
            entry["episodes"],
            None if entry["best"] is None else entry["best"]["gains"],
            entry["defaults"]["gains"],
        )
        for name, entry in record["controllers"].items()
    }
    held = validate(judge, tuning, plan, seeds)
    for name, entry in record["controllers"].items():
        tuned = held[name].get("tuned")
        entry["heldout"] = tuned["heldout"] if tuned else None
        entry["second_reference"] = tuned["second_reference"] if tuned else None
        entry["defaults"]["heldout"] = held[name]["defaults"]["heldout"]
        entry["defaults"]["second_reference"] = held[name]["defaults"]["second_reference"]
    record["heldout_seeds"] = seeds
    _write(out, tuning, record)
    return record


def _record(spec, arm, names, studies, budget, episodes, seed, where, base) -> dict:
    controllers = {}
    for name in names:
        rows = trial_rows(studies[name], budget)
        best = best_row(rows)
        default_gains = gains_of(spec, name)
        first = next((r for r in rows if r["number"] == 0), None)
        try:
            shares = importances(studies[name])
        except ConfigError:
            shares = {}
        controllers[name] = {
            "learns": learns(name),
            "episodes": episodes if learns(name) else 1,
            "space": [
                {"name": d.name, "unit": d.unit, "meaning": d.meaning, "low": d.low, "high": d.high}
                for d in search_space(name)
            ],
            "best": None
            if best is None
            else {k: best[k] for k in ("gains", "Mz", "roughness_ratio", "number")},
            "defaults": {
                "gains": default_gains,
                "Mz": None if first is None else first["Mz"],
                "roughness_ratio": None if first is None else first["roughness_ratio"],
            },
            "trials": rows,
            "pareto": pareto(rows),
            "importances": shares,
        }
    return {
        "robot": spec.arm.robot if spec.arm is not None else arm.name,
        "arm": arm.name,
        "budget": budget,
        "rule": "least worst-joint Mz over the metric window, with the worst joint's "
        "roughness at most budget x pd's in the same setting; k1, k2 the arm's for all",
        "duration": spec.duration,
        "window": spec.metric_window,
        "episodes": episodes,
        "seed": seed,
        "sensor": None if spec.sensor is None else spec.sensor.record(),
        "storage": where,
        "baseline": {"controller": BASELINE, "Mz": base["Mz"], "roughness": base["roughness"]},
        "units": {"Mz": "rad", "roughness": "N m", "roughness_ratio": "1"},
        "controllers": controllers,
    }


def _write(out: Path, spec: RunSpec, record: dict) -> None:
    chosen = spec
    for name, e in record["controllers"].items():
        if e["best"] is not None:
            chosen = apply(chosen, name, e["best"]["gains"])
    missed = [n for n, e in record["controllers"].items() if e["best"] is None and e["space"]]
    header = (
        f"Tuned by dobac-pin tune on {record['arm']}: least worst-joint Mz with the torque's "
        f"roughness\nat most {record['budget']:g} x pd's, {record['duration']:g} s runs, "
        f"the noise seed {record['seed']}."
        + (f"\nNo trial met the budget for {', '.join(missed)}: the defaults." if missed else "")
    )
    text = tuned_toml(chosen, list(record["controllers"]), header)
    write_json(out / TUNING, _finite(record))
    write_atomic(out / TUNED, lambda f: f.write(text), mode="w")


def _finite(value):
    """The record with every non-finite float as None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def load_tuning(path: str | Path) -> dict:
    """A tuning.json as a record (ConfigError for a file that is not one)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError("tuning", str(path), f"cannot be read as tuning.json ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("controllers"), dict):
        raise ConfigError("tuning", str(path), "is not a tuning.json (no controllers)")
    return data

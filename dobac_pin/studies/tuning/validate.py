"""The tuned gains judged where the tuning never looked: held-out noise seeds and a second
reference.

For each setting (the tuning's reference at each held-out seed, then a second reference,
the minimum-jerk move or the sine if the tuning ran the minimum-jerk, at the same seeds)
pd runs once, and each controller at its default gains and at its best: Mz and the
roughness ratio to pd of that same setting, per setting, with their mean and spread.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from ..references import ReferenceSpec
from ..spec import RunSpec
from .evaluate import Judge
from .space import BASELINE, apply


def with_seed(spec: RunSpec, seed: int) -> RunSpec:
    """``spec`` with its sensor noise drawn from ``seed`` (as it is without a sensor)."""
    return spec if spec.sensor is None else spec.replace(sensor=spec.sensor.replace(seed=seed))


def second_reference(spec: RunSpec) -> ReferenceSpec:
    """The validation's other reference: the minimum-jerk move, or the sine where the
    tuning ran the minimum-jerk one."""
    kind = spec.reference.kind if isinstance(spec.reference, ReferenceSpec) else None
    return ReferenceSpec("sine" if kind == "minjerk" else "minjerk")


def held_out_seeds(spec: RunSpec, seeds: Sequence[int]) -> list[int]:
    """The seeds the validation runs at: ``seeds``, or only the first where nothing in the
    run is drawn from a seed (no sensor model: every seed would repeat one run, and its
    spread of 0 would look like a validation)."""
    return list(seeds) if spec.sensor is not None else list(seeds[:1])


def settings(spec: RunSpec, seeds: Sequence[int]) -> list[tuple[str, int, RunSpec]]:
    """(reference, seed, specification) of every held-out run."""
    seeds = held_out_seeds(spec, seeds)
    other = second_reference(spec)
    kind = spec.reference.kind if isinstance(spec.reference, ReferenceSpec) else "sine"
    out = [(kind, s, with_seed(spec, s)) for s in seeds]
    out += [(other.kind, s, with_seed(spec.replace(reference=other), s)) for s in seeds]
    return out


def spread(values: Sequence[float | None]) -> dict:
    """Mean, standard deviation, min and max of the finite values, and how many diverged."""
    good = [v for v in values if v is not None and math.isfinite(v)]
    if not good:
        return {"mean": None, "std": None, "min": None, "max": None, "diverged": len(values)}
    mean = sum(good) / len(good)
    std = math.sqrt(sum((v - mean) ** 2 for v in good) / len(good))
    return {
        "mean": mean,
        "std": std,
        "min": min(good),
        "max": max(good),
        "diverged": len(values) - len(good),
    }


def _series(figures: Sequence[Mapping], bases: Sequence[Mapping], seeds) -> dict:
    mz = [f.get("Mz") for f in figures]
    ratio = [
        f["roughness"] / b["roughness"] if "roughness" in f and "roughness" in b else None
        for f, b in zip(figures, bases, strict=True)
    ]
    errors = [f.get("error") for f in figures]
    out = {"seeds": list(seeds), "Mz": mz, "roughness_ratio": ratio}
    out["Mz_stats"], out["roughness_ratio_stats"] = spread(mz), spread(ratio)
    if any(errors):
        out["errors"] = errors
    return out


def validate(
    judge: Judge,
    spec: RunSpec,
    controllers: Mapping[str, tuple[int, Mapping | None, Mapping]],
    seeds: Sequence[int],
) -> dict[str, dict]:
    """Held-out runs of each controller (``controllers``: name -> (episodes, best gains or
    None, default gains)) at its defaults and its best, with pd's beside; by name,
    ``{"tuned": {"heldout", "second_reference"}, "defaults": {...}}``, each a series of
    Mz [rad] and roughness ratios over ``seeds`` (:func:`_series`)."""
    seeds = held_out_seeds(spec, seeds)
    runs = settings(spec, seeds)
    jobs, keys = [], []
    for i, (_, _, s) in enumerate(runs):
        jobs.append((s, BASELINE, 1))
        keys.append((BASELINE, "defaults", i))
        for name, (episodes, best, default) in controllers.items():
            for label, gains in (("defaults", default), ("tuned", best)):
                if gains is not None and name != BASELINE:
                    jobs.append((apply(s, name, gains), name, episodes))
                    keys.append((name, label, i))
    done = dict(zip(keys, judge(jobs), strict=True))
    base = [done[(BASELINE, "defaults", i)] for i in range(len(runs))]
    n = len(seeds)
    out: dict[str, dict] = {}
    for name, (_, best, _) in controllers.items():
        out[name] = {}
        for label in ("defaults", "tuned"):
            source = BASELINE if name == BASELINE else name
            if label == "tuned" and best is None:
                continue
            if name == BASELINE:  # pd has no gains: its tuned runs are its default runs
                figures = base
            else:
                figures = [done[(source, label, i)] for i in range(len(runs))]
            out[name][label] = {
                "heldout": _series(figures[:n], base[:n], seeds),
                "second_reference": {
                    "reference": runs[n][0],
                    **_series(figures[n:], base[n:], seeds),
                },
            }
    return out

"""What a tuning searches, and how a point of the search becomes a run specification.

The one place the tuner meets the controllers' gains, read from each controller's own
declaration (:func:`dobac_pin.control.gains.gain_specs` of its registry entry's gains
class): :func:`search_space` lists the gains a search explores, each a
:class:`Dimension` (its dotted name, unit, meaning, range, log scale, integer), from the
records that carry a numeric search range; :func:`gains_of` reads a specification's
values of them; :func:`apply` returns the specification with a point's values set
(:meth:`~dobac_pin.studies.RunSpec.with_gains`).

The law's feedback gains (k1, k2) are not searched: they are the law's, shared by every
controller (:class:`~dobac_pin.control.config.LawConfig`), so that the controllers are
compared at one feedback and differ only by what they estimate (docs/tuning.md). A
controller without a searchable gain (pd, ctc) has a study of one trial.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ...control.gains import gain_specs, gain_values
from ...control.registry import CONTROLLERS, REGISTRY, canonical_name
from ...exceptions import ConfigError, GainNotFound
from ...model.arm import Arm
from ..spec import RunSpec


@dataclass(frozen=True)
class Dimension:
    """One gain a search explores: ``low`` .. ``high`` [``unit``], on a log scale if
    ``log``, whole numbers if ``integer``."""

    name: str
    unit: str
    meaning: str
    low: float
    high: float
    log: bool = False
    integer: bool = False


BASELINE = "pd"  # the roughness every ratio is taken against


def tunable_controllers() -> tuple[str, ...]:
    """What ``--controllers all`` means: every registered controller but those that read
    the true plant (the oracle: nothing a user could tune on an arm)."""
    return tuple(c for c in CONTROLLERS if not _reads_truth(c))


def _reads_truth(name: str) -> bool:
    return name == "oracle"


def learns(controller: str) -> bool:
    """Whether ``controller`` learns (its registry entry says): judged at its K-th episode."""
    return bool(REGISTRY[canonical_name(controller)].learns)


def search_space(controller: str) -> tuple[Dimension, ...]:
    """The gains of ``controller`` (any registry name or alias) a search explores: each
    of its gains with a numeric search range (one value for every joint)."""
    name = canonical_name(controller)
    if _reads_truth(name):
        raise ConfigError(
            "controllers", controller, "is the oracle (it reads the true plant): not tunable"
        )
    return tuple(
        Dimension(s.name, s.unit, s.meaning, s.low, s.high, s.log, s.integer)
        for s in gain_specs(REGISTRY[name].gains)
        if s.low is not None
        and s.high is not None
        and not s.per_joint
        and s.name not in REGISTRY[name].unused
    )


def gains_of(spec: RunSpec, controller: str, arm: Arm | None = None) -> dict[str, float]:
    """The values the specification gives the gains of ``controller``'s search space
    (its defaults on ``arm`` where it gives none: :func:`with_defaults`)."""
    values = gain_values(spec.gains_for(controller, arm))
    return {d.name: values[d.name] for d in search_space(controller)}


def apply(spec: RunSpec, controller: str, params: Mapping[str, float]) -> RunSpec:
    """``spec`` with the gains ``params`` (dotted names of ``controller``'s search space)
    set, validated (GainNotFound for a name the space does not have, with did-you-mean)."""
    name = canonical_name(controller)
    valid = {d.name: d for d in search_space(name)}
    changes = {}
    for key, value in params.items():
        if key not in valid:
            raise GainNotFound(f"{name}.{key}", [f"{name}.{v}" for v in valid])
        changes[f"{name}.{key}"] = int(value) if valid[key].integer else float(value)
    return spec.with_gains(changes) if changes else spec


def clipped(controller: str, gains: Mapping[str, float]) -> dict[str, float]:
    """``gains`` brought into the search space's ranges (a default outside a range is the
    nearest end of it), for the default point a study starts from."""
    out = {}
    for d in search_space(controller):
        value = min(max(float(gains[d.name]), d.low), d.high)
        out[d.name] = int(round(value)) if d.integer else value
    return out


def with_defaults(spec: RunSpec, controllers, arm: Arm) -> RunSpec:
    """``spec`` with every controller of ``controllers`` given its gains explicitly (its
    own, or its defaults on ``arm``), so that setting a trial's gains loads no arm."""
    gains = dict(spec.gains)
    for name in controllers:
        gains[canonical_name(name)] = spec.gains_for(name, arm)
    return spec.replace(gains=gains)

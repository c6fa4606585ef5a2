"""What a tuning searches, and how a point of the search becomes a run specification.

The one place the tuner meets the controllers' gains: :func:`search_space` lists, for a
controller, each gain a search explores with its range (a :class:`Dimension`: name,
unit, low, high, log scale, integer), :func:`gains_of` reads a specification's current
values of them, and :func:`apply` returns the specification with a point's values set.
Names are dotted where a gain sits in a nested layer (``actor_rbf.width``).

The law's feedback gains (k1, k2) are not searched: every controller keeps the arm's,
so that the controllers are compared at one feedback and differ only by what they
estimate (docs/tuning.md). pd and ctc have nothing else, so their study is one trial.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

from ...control.config import DobacConfig, RbfConfig
from ...control.dobac import DobacController
from ...control.registry import CONTROLLERS, REGISTRY, canonical_name
from ...exceptions import ConfigError, NameNotFound
from ..spec import RunSpec


class UnknownGain(NameNotFound):
    """A gain the controller's search space does not have."""

    kind = "gain"


@dataclass(frozen=True)
class Dimension:
    """One gain a search explores: ``low`` .. ``high`` [``unit``], on a log scale if
    ``log``, whole numbers if ``integer``."""

    name: str
    unit: str
    meaning: str
    low: float
    high: float
    log: bool = True
    integer: bool = False

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


# The gains of each controller a search explores, by the controller's registry name.
_OBSERVER = Dimension("a", "1/s", "the observer's bandwidth", 1.0, 1000.0)
_ACTOR = (
    Dimension("ka1", "1", "the actor's rate on the critic term, Eq. (22)", 1e-3, 100.0),
    Dimension("ka2", "1", "the actor's leakage, Eq. (22)", 1e-3, 10.0),
    Dimension("ka3", "1", "the actor's rate on the estimator error, Eq. (22)", 0.1, 1000.0),
    Dimension("beta", "1/s", "the serial-parallel estimator's gain, Eq. (20)", 10.0, 1000.0),
    Dimension("actor_rbf.width", "1", "the actor's RBF width b (normalised units)", 0.3, 5.0),
    Dimension("actor_rbf.n_nodes", "1", "the actor's RBF nodes", 5, 50, log=False, integer=True),
)
SPACES: dict[str, tuple[Dimension, ...]] = {
    "controller1": (_OBSERVER, *_ACTOR),
    "dobac_model": (_OBSERVER, *_ACTOR),
    "controller2": _ACTOR,
    "dob": (_OBSERVER,),
    "mob": (dataclasses.replace(_OBSERVER, meaning="the momentum observer's gain K_O"),),
    "adrc": (
        dataclasses.replace(
            _OBSERVER, meaning="the extended state observer's bandwidth", low=10.0, high=3000.0
        ),
    ),
    "pd": (),
    "ctc": (),
    "oracle": (),
}
BASELINE = "pd"  # the roughness every ratio is taken against
EXCLUDED = ("oracle",)  # reads the true plant: not a controller one can tune on an arm


def tunable_controllers() -> tuple[str, ...]:
    """What ``--controllers all`` means: every registered controller but the oracle."""
    return tuple(c for c in CONTROLLERS if c not in EXCLUDED)


def learns(controller: str) -> bool:
    """Whether ``controller`` learns (an actor-critic): judged at its K-th episode."""
    return REGISTRY[canonical_name(controller)].cls is DobacController


def search_space(controller: str) -> tuple[Dimension, ...]:
    """The gains of ``controller`` (any registry name or alias) a search explores."""
    name = canonical_name(controller)
    if name in EXCLUDED:
        raise ConfigError(
            "controllers", controller, "is the oracle (it reads the true plant): not tunable"
        )
    return SPACES[name]


def _get(config: DobacConfig, name: str):
    value = config
    for part in name.split("."):
        value = getattr(value, part)
    return value


def gains_of(spec: RunSpec, controller: str) -> dict[str, float]:
    """The values the specification gives the gains of ``controller``'s search space."""
    return {d.name: _get(spec.controller, d.name) for d in search_space(controller)}


def apply(spec: RunSpec, controller: str, params: Mapping[str, float]) -> RunSpec:
    """``spec`` with the gains ``params`` (dotted names of ``controller``'s search space)
    set, validated (:class:`UnknownGain` for a name the space does
    not have, with the valid ones)."""
    valid = {d.name: d for d in search_space(controller)}
    top: dict[str, object] = {}
    nested: dict[str, dict[str, object]] = {}
    for name, value in params.items():
        if name not in valid:
            raise UnknownGain(name, list(valid))
        value = int(value) if valid[name].integer else float(value)
        head, _, rest = name.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    config = spec.controller
    for head, changes in nested.items():
        layer: RbfConfig = getattr(config, head)
        top[head] = dataclasses.replace(layer, **changes)
    return spec.replace(controller=config.replace(**top)) if top else spec


def clipped(controller: str, gains: Mapping[str, float]) -> dict[str, float]:
    """``gains`` brought into the search space's ranges (a default outside a range is the
    nearest end of it), for the default point a study starts from."""
    out = {}
    for d in search_space(controller):
        value = min(max(float(gains[d.name]), d.low), d.high)
        out[d.name] = int(round(value)) if d.integer else value
    return out


def finite(value: float) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)

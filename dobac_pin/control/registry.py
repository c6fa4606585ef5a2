"""Every controller by name: what the command line, TOML files and sweeps select from.

A new controller is one module (its class with a compiled ``kernel``) plus its entry in
:data:`REGISTRY` and its branch in :func:`controller_step`, the compiled dispatch through
which simulations and batches call every controller's kernel (numba cannot call a
function chosen at run time; a branch on the entry's code is free).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numba import njit

from ..exceptions import ConfigError, ControllerNotFound
from ..model.arm import Arm
from ..reference.base import Reference
from . import dobac, oracle, pd
from .base import TrackingController
from .config import DobacConfig
from .dobac import DobacController, actor_normalisation
from .oracle import OracleController
from .pd import PdController


def _dobac(observer: bool):
    def build(arm, config, reference, duration, plant):
        # The actor's input is [q - q_home; v]; the reference is already about q_home.
        offset, scale = actor_normalisation(config, reference, duration)
        return DobacController(arm, config, offset, scale, observer=observer)

    return build


def _oracle(arm, config, reference, duration, plant):
    if plant is None:
        raise ConfigError("plant", None, "the oracle controller needs the true plant")
    return OracleController(arm, config, plant)


# The codes of the compiled dispatch (one per controller class).
CODE_DOBAC, CODE_PD, CODE_ORACLE = range(3)


@njit(cache=True)
def controller_step(code, P, X, q, v, s, s_dot, s_ddot, M):
    """The kernel of the controller class with this code (see ControllerEntry.code)."""
    if code == CODE_DOBAC:
        dobac.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_PD:
        pd.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_ORACLE:
        oracle.step(P, X, q, v, s, s_dot, s_ddot, M)
    else:
        raise ValueError("no controller kernel has this code")


@dataclass(frozen=True)
class ControllerEntry:
    """A controller the registry builds: ``build(arm, config, reference, duration, plant)``
    returns an instance of ``cls``, whose kernel :func:`controller_step` runs for ``code``."""

    name: str
    cls: type[TrackingController]
    code: int
    build: Callable[[Arm, DobacConfig, Reference, float, object], TrackingController]
    summary: str
    aliases: tuple[str, ...] = ()


REGISTRY: dict[str, ControllerEntry] = {e.name: e for e in (
    ControllerEntry("controller1", DobacController, CODE_DOBAC, _dobac(True),
                    "DOBAC: actor-critic learning with the disturbance observer", ("dobac",)),
    ControllerEntry("controller2", DobacController, CODE_DOBAC, _dobac(False),
                    "actor-critic learning without the observer", ("ac",)),
    ControllerEntry("pd", PdController, CODE_PD,
                    lambda arm, config, reference, duration, plant: PdController(arm, config),
                    "the feedback law alone (no compensation)"),
    ControllerEntry("oracle", OracleController, CODE_ORACLE, _oracle,
                    "the law fed the true f + d (the best it can do)"),
)}  # fmt: skip
_CODES = {e.cls: e.code for e in REGISTRY.values()}
ALIASES = {alias: e.name for e in REGISTRY.values() for alias in e.aliases}
CONTROLLERS = tuple(REGISTRY)


def canonical_name(name: str) -> str:
    """The registry name of ``name`` (an alias resolves to its controller)."""
    name = ALIASES.get(name, name)
    if name not in REGISTRY:
        raise ControllerNotFound(name, [*REGISTRY, *ALIASES])
    return name


def make_controller(
    name: str,
    arm: Arm,
    config: DobacConfig,
    reference: Reference,
    duration: float,
    plant=None,
) -> TrackingController:
    """Build a controller by name (see :data:`REGISTRY`); ``plant`` is read by the
    oracle only (its true model and unknown torques)."""
    entry = REGISTRY[canonical_name(name)]
    if getattr(reference, "nv", None) != arm.nv:
        raise ConfigError("reference", getattr(reference, "nv", reference),
                          f"must have the arm's {arm.nv} joints")  # fmt: skip
    return entry.build(arm, config, reference, duration, plant)


def kernel_code(controller: TrackingController) -> int | None:
    """The code of ``controller``'s kernel in :func:`controller_step`, or None for a
    controller class the dispatch does not know (a subclass with its own kernel: it
    runs through its ``kernel`` instead)."""
    kernel = type(controller).kernel
    return next((c for cls, c in _CODES.items() if cls.kernel is kernel), None)

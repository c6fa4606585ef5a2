"""Every controller by name: what the command line, TOML files and sweeps select from.

A new controller is one module (its class with a compiled ``kernel``) plus its entry in
:data:`REGISTRY`, its class in :data:`KERNEL_CLASSES` (which gives its kernel its code)
and its branch in :func:`controller_step`, the compiled dispatch through which batches
call every controller's kernel (numba cannot call a function chosen at run time; a
branch on the entry's code is free, but the dispatch compiles every branch on its first
call). A single run calls its controller's own kernel, or a copy of the tick's compiled
parts specialised to it (:func:`dobac_pin._jit.specialise`), so that it compiles only
that kernel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numba import njit

from ..exceptions import ConfigError, ControllerNotFound
from ..model.arm import Arm
from ..reference.base import Reference
from . import adrc, ctc, dob, dobac, mob, oracle, pd
from .adrc import AdrcController
from .base import TrackingController
from .config import DobacConfig
from .ctc import ComputedTorqueController
from .dob import DobController
from .dobac import DobacController, actor_normalisation
from .mob import MomentumObserverController
from .oracle import OracleController
from .pd import PdController


def _dobac(observer: bool, feedforward: bool = False):
    def build(arm, config, reference, duration, plant):
        # The actor's input is [q - q_home; v]; the reference is already about q_home.
        offset, scale = actor_normalisation(config, reference, duration)
        return DobacController(arm, config, offset, scale, observer, feedforward)

    return build


def _from_config(cls: type[TrackingController]):
    """The build of a controller made from the arm and the config alone."""

    def build(arm, config, reference, duration, plant):
        return cls(arm, config)

    return build


def _oracle(arm, config, reference, duration, plant):
    if plant is None:
        raise ConfigError("plant", None, "the oracle controller needs the true plant")
    return OracleController(arm, config, plant)


# The controller classes with a kernel of their own; a class's code in the compiled
# dispatch is its place here (the entries' codes below, and kernel_code, come from it).
KERNEL_CLASSES: tuple[type[TrackingController], ...] = (
    DobacController,
    PdController,
    OracleController,
    ComputedTorqueController,
    MomentumObserverController,
    AdrcController,
    DobController,
)
CODE_DOBAC, CODE_PD, CODE_ORACLE, CODE_CTC, CODE_MOB, CODE_ADRC, CODE_DOB = range(
    len(KERNEL_CLASSES)
)
KERNELS = tuple(cls.kernel for cls in KERNEL_CLASSES)  # the kernel of each code


@njit(cache=True)
def controller_step(code, P, X, q, v, s, s_dot, s_ddot, M):
    """The kernel of the controller class with this code (KERNEL_CLASSES[code]); every
    branch compiles on the first call (a batch's dispatch; a single run calls its own)."""
    if code == CODE_DOBAC:
        dobac.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_PD:
        pd.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_ORACLE:
        oracle.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_CTC:
        ctc.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_MOB:
        mob.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_ADRC:
        adrc.step(P, X, q, v, s, s_dot, s_ddot, M)
    elif code == CODE_DOB:
        dob.step(P, X, q, v, s, s_dot, s_ddot, M)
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


# In listing order: DOBAC and its variants, then the baselines, the oracle last.
REGISTRY: dict[str, ControllerEntry] = {
    e.name: e
    for e in (
        ControllerEntry(
            "controller1",
            DobacController,
            CODE_DOBAC,
            _dobac(True),
            "DOBAC: actor-critic learning with the disturbance observer",
            ("dobac",),
        ),
        ControllerEntry(
            "dobac_model",
            DobacController,
            CODE_DOBAC,
            _dobac(True, True),
            "model-aware DOBAC: Controller 1 with the nominal C v + G as feed-forward",
        ),
        ControllerEntry(
            "controller2",
            DobacController,
            CODE_DOBAC,
            _dobac(False),
            "actor-critic learning without the observer",
            ("ac",),
        ),
        ControllerEntry(
            "dob",
            DobController,
            CODE_DOB,
            _from_config(DobController),
            "DOBAC's disturbance observer alone (no actor, no critic)",
        ),
        ControllerEntry(
            "pd",
            PdController,
            CODE_PD,
            _from_config(PdController),
            "the feedback law alone (no compensation)",
        ),
        ControllerEntry(
            "ctc",
            ComputedTorqueController,
            CODE_CTC,
            _from_config(ComputedTorqueController),
            "computed torque with the nominal model (M w + C v + G)",
        ),
        ControllerEntry(
            "mob",
            MomentumObserverController,
            CODE_MOB,
            _from_config(MomentumObserverController),
            "computed torque plus the generalised-momentum observer (K_O = a)",
        ),
        ControllerEntry(
            "adrc",
            AdrcController,
            CODE_ADRC,
            _from_config(AdrcController),
            "linear ADRC: a per-joint extended state observer (bandwidth a)",
        ),
        ControllerEntry(
            "oracle",
            OracleController,
            CODE_ORACLE,
            _oracle,
            "the law fed the true f + d (the best it can do)",
        ),
    )
}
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
        raise ConfigError(
            "reference", getattr(reference, "nv", reference), f"must have the arm's {arm.nv} joints"
        )
    return entry.build(arm, config, reference, duration, plant)


def kernel_code(controller: TrackingController) -> int | None:
    """The code of ``controller``'s kernel (its place in :data:`KERNELS`), or None for a
    controller class whose kernel the dispatch does not know (a subclass with its own
    kernel: it runs through its ``kernel`` instead)."""
    kernel = type(controller).kernel
    return next((code for code, k in enumerate(KERNELS) if k is kernel), None)

"""Every controller by name: what the command line, TOML files and sweeps select from.

An entry carries what every front end needs of a controller: its class, its gains class
(:mod:`.gains`: what ``--gain NAME.GAIN=VALUE``, ``[gains.NAME]`` and sweep grids reach),
its label and colour in figures, whether it learns and whether it enters the arena.
A new controller is one module (its class with a compiled ``kernel`` and its gains class)
plus its entry in :data:`REGISTRY`, its class in :data:`KERNEL_CLASSES` (which gives its
kernel its code) and its branch in :func:`controller_step`, the compiled dispatch through
which batches call every controller's kernel (numba cannot call a function chosen at run
time; a branch on the entry's code is free, but the dispatch compiles every branch on its
first call). A single run calls its controller's own kernel, or a copy of the tick's
compiled parts specialised to it (:func:`dobac_pin._jit.specialise`), so that it compiles
only that kernel.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from numba import njit

from ..exceptions import ConfigError, ControllerNotFound, GainNotFound
from ..model.arm import Arm
from ..reference.base import Reference
from . import adrc, ctc, dob, dobac, dobac_eso, eso_actor, mob, oracle, pd
from .adrc import AdrcController, AdrcGains
from .base import TrackingController
from .config import DobacGains, LawConfig
from .ctc import ComputedTorqueController, CtcGains
from .dob import DobController, DobGains
from .dobac import DobacController, actor_normalisation
from .dobac_eso import DobacEsoController, DobacEsoGains
from .gains import Gains, gain_specs, gains_markdown, set_gains
from .ilc import IlcController, IlcGains, IlcPdController, IlcPdGains
from .mob import MobGains, MomentumObserverController
from .oracle import OracleController, OracleGains
from .pd import PdController, PdGains


def _dobac(observer: bool, feedforward: bool = False):
    def build(arm, law, gains, reference, duration, plant):
        # The actor's input is [q - q_home; v]; the reference is already about q_home.
        offset, scale = actor_normalisation(gains, reference, duration)
        return DobacController(arm, law, gains, offset, scale, observer, feedforward)

    return build


def _dobac_eso(arm, law, gains, reference, duration, plant):
    return dobac_eso.build(arm, law, gains, reference, duration)


def _from_gains(cls: type[TrackingController]):
    """The build of a controller made from the arm, the law and its gains alone."""

    def build(arm, law, gains, reference, duration, plant):
        return cls(arm, law, gains)

    return build


def _over_task(cls: type[TrackingController]):
    """The build of a controller that learns a table over the task's duration (ILC)."""

    def build(arm, law, gains, reference, duration, plant):
        return cls(arm, law, duration, gains)

    return build


def _oracle(arm, law, gains, reference, duration, plant):
    if plant is None:
        raise ConfigError("plant", None, "the oracle controller needs the true plant")
    return OracleController(arm, law, plant, gains)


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
    DobacEsoController,
)
CODE_DOBAC, CODE_PD, CODE_ORACLE, CODE_CTC, CODE_MOB, CODE_ADRC, CODE_DOB, CODE_DOBAC_ESO = range(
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
    elif code == CODE_DOBAC_ESO:
        eso_actor.step(P, X, q, v, s, s_dot, s_ddot, M)
    else:
        raise ValueError("no controller kernel has this code")


@dataclass(frozen=True)
class ControllerEntry:
    """A controller the registry builds: ``build(arm, law, gains, reference, duration,
    plant)`` returns an instance of ``cls``, whose kernel :func:`controller_step` runs for
    ``code``. ``gains`` is its gains class (``gains.for_arm(arm, law)`` its defaults),
    ``label`` and ``color`` how figures show it, ``learns`` whether it keeps learned
    weights from one run to the next, ``arena`` whether the controller arena runs it
    (under ``short``, the name the arena's table shows); ``unused`` the gains of its class
    it never reads (Controller 2 has no observer), which a search skips and setting
    refuses."""

    name: str
    cls: type[TrackingController]
    code: int
    build: Callable[[Arm, LawConfig, Gains, Reference, float, object], TrackingController]
    summary: str
    gains: type[Gains]
    label: str
    color: str  # a matplotlib colour, "#rrggbb"
    learns: bool = False
    arena: bool = True
    aliases: tuple[str, ...] = ()
    unused: tuple[str, ...] = ()
    # Whether its actor's f_hat estimates the logged f + d (model-aware DOBAC's carries
    # f + d + M^-1 (C v + G), what the nominal model leaves, which no run logs).
    actor_on_lumped: bool = True

    @property
    def learns_a_map(self) -> bool:
        """Whether what it learns maps the state (an actor's ``f_hat``, the learned-map
        figure's and the actor panels' subject), not the task's time (ILC's table)."""
        return self.learns and not self.cls.episodic

    @property
    def draws_a_map(self) -> bool:
        """Whether the learned-map figure can hold its actor's f_hat against the logged
        true f + d (:attr:`learns_a_map` and :attr:`actor_on_lumped`)."""
        return self.learns_a_map and self.actor_on_lumped

    @property
    def short(self) -> str:
        """The name a table shows: the first alias, or the name."""
        return self.aliases[0] if self.aliases else self.name

    def default_gains(self, arm: Arm, law: LawConfig) -> Gains:
        """The controller's gains on ``arm`` under ``law`` (its gains class's rule)."""
        return self.gains.for_arm(arm, law)


# In listing order, which is the arena's: the law alone, computed torque, the momentum
# observer, linear ADRC, DOBAC's observer alone, DOBAC, model-aware DOBAC, Controller 2
# (not in the arena), and the law fed the true f + d (the best the feedback can do).
REGISTRY: dict[str, ControllerEntry] = {
    e.name: e
    for e in (
        ControllerEntry(
            "pd",
            PdController,
            CODE_PD,
            _from_gains(PdController),
            "the feedback law alone (no compensation)",
            PdGains,
            "PD (no compensation)",
            "#7f7f7f",
        ),
        ControllerEntry(
            "ctc",
            ComputedTorqueController,
            CODE_CTC,
            _from_gains(ComputedTorqueController),
            "computed torque with the nominal model (M w + C v + G)",
            CtcGains,
            "computed torque",
            "#8c564b",
        ),
        ControllerEntry(
            "mob",
            MomentumObserverController,
            CODE_MOB,
            _from_gains(MomentumObserverController),
            "computed torque plus the generalised-momentum observer (K_O)",
            MobGains,
            "momentum observer",
            "#e377c2",
        ),
        ControllerEntry(
            "adrc",
            AdrcController,
            CODE_ADRC,
            _from_gains(AdrcController),
            "linear ADRC: a per-joint extended state observer (its bandwidth)",
            AdrcGains,
            "linear ADRC (ESO)",
            "#ff7f0e",
        ),
        ControllerEntry(
            "dob",
            DobController,
            CODE_DOB,
            _from_gains(DobController),
            "DOBAC's disturbance observer alone (no actor, no critic)",
            DobGains,
            "DOB (observer alone)",
            "#9467bd",
        ),
        ControllerEntry(
            "controller1",
            DobacController,
            CODE_DOBAC,
            _dobac(True),
            "DOBAC: actor-critic learning with the disturbance observer",
            DobacGains,
            "Controller 1 (DOBAC)",
            "#1f77b4",
            learns=True,
            aliases=("dobac",),
        ),
        ControllerEntry(
            "dobac_model",
            DobacController,
            CODE_DOBAC,
            _dobac(True, True),
            "model-aware DOBAC: Controller 1 with the nominal C v + G as feed-forward",
            DobacGains,
            "model-aware DOBAC",
            "#17becf",
            learns=True,
            actor_on_lumped=False,
        ),
        ControllerEntry(
            "controller2",
            DobacController,
            CODE_DOBAC,
            _dobac(False),
            "actor-critic learning without the observer",
            DobacGains,
            "Controller 2 (AC, no observer)",
            "#d62728",
            learns=True,
            arena=False,
            aliases=("ac",),
            unused=("observer_bandwidth",),
        ),
        ControllerEntry(
            "dobac_eso",
            DobacEsoController,
            CODE_DOBAC_ESO,
            _dobac_eso,
            "DOBAC's actor on ADRC's ESO, guarded and held against drift",
            DobacEsoGains,
            "DOBAC actor on an ESO",
            "#393b79",
            learns=True,
            arena=False,
        ),
        ControllerEntry(
            "ilc",
            IlcController,
            CODE_ADRC,
            _over_task(IlcController),
            "iterative learning control through the reference, on linear ADRC "
            "(learns over episodes)",
            IlcGains,
            "ILC on ADRC (reference)",
            "#bcbd22",
            learns=True,
            arena=False,
        ),
        ControllerEntry(
            "ilc_pd",
            IlcPdController,
            CODE_PD,
            _over_task(IlcPdController),
            "iterative learning control of a feed-forward torque, on the law alone "
            "(learns over episodes)",
            IlcPdGains,
            "torque ILC on PD",
            "#8c6d31",
            learns=True,
            arena=False,
        ),
        ControllerEntry(
            "oracle",
            OracleController,
            CODE_ORACLE,
            _oracle,
            "the law fed the true f + d (the best it can do)",
            OracleGains,
            "oracle (true f + d)",
            "#2ca02c",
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
    law: LawConfig,
    reference: Reference,
    duration: float,
    plant=None,
    gains: Gains | Mapping[str, Gains] | None = None,
) -> TrackingController:
    """Build a controller by name (see :data:`REGISTRY`) under the law ``law``; ``plant``
    is read by the oracle only (its true model and unknown torques).

    Args:
        name: The controller's name or alias (``dobac``, ``controller1``, ``ac``,
            ``pd``, ``oracle``, ``ctc``, ...: :data:`REGISTRY`).
        arm: The controller's nominal arm (its model is what the controller knows).
        law: The tracking law's k1, k2, dt and torque limits
            (:class:`~dobac_pin.control.LawConfig`), shared by every controller.
        reference: The reference the controller tracks; its range over ``duration``
            places and scales the actor's RBF nodes.
        duration: The run's duration [s], over which the reference's range is taken.
        plant: The true plant, for the oracle (None for every other controller).
        gains: The controller's gains (an instance of its entry's ``gains`` class), a
            mapping of controller names to gains (a run specification's ``gains``: the
            controller's own entry, if it has one), or None: its defaults on ``arm``.

    Returns:
        The :class:`~dobac_pin.control.TrackingController`, ready for
        :func:`~dobac_pin.simulate`.

    Raises:
        ConfigError: an unknown name, or settings the controller refuses."""
    canonical = canonical_name(name)
    entry = REGISTRY[canonical]
    if getattr(reference, "nv", None) != arm.nv:
        raise ConfigError(
            "reference", getattr(reference, "nv", reference), f"must have the arm's {arm.nv} joints"
        )
    if isinstance(gains, Mapping):
        gains = gains.get(canonical)
    if gains is None:
        gains = entry.default_gains(arm, law)
    check_gains(canonical, gains)
    return entry.build(arm, law, gains, reference, duration, plant)


def check_gains(name: str, gains) -> Gains:
    """Refuse gains that are not an instance of controller ``name``'s gains class."""
    cls = REGISTRY[canonical_name(name)].gains
    if type(gains) is not cls:
        raise ConfigError(
            f"gains.{name}", gains, f"must be a {cls.__name__} ({name}'s gains class)"
        )
    return gains


def split_gain_name(dotted: str) -> tuple[str, str]:
    """``"adrc.bandwidth"`` -> ("adrc", "bandwidth"), the controller's canonical name
    (an alias resolves; an unknown one raises ControllerNotFound, did-you-mean) and the
    gain's (dotted) name; a name without a controller raises GainNotFound."""
    head, sep, rest = dotted.partition(".")
    if not sep or not head or not rest:
        every = [f"{n}.{g}" for n, e in REGISTRY.items() for g in _names(e.gains)]
        raise GainNotFound(dotted, every)
    return canonical_name(head), rest


def _names(cls: type[Gains]) -> tuple[str, ...]:
    return tuple(s.name for s in gain_specs(cls))


def with_gain_changes(
    gains: Mapping[str, Gains], changes: Mapping[str, object], default
) -> dict[str, Gains]:
    """``gains`` (controller name -> gains) with the dotted ``changes``
    (``{"adrc.bandwidth": 320.0}``) applied; ``default(name)`` gives the gains of a
    controller ``gains`` has no entry for. Unknown names raise ControllerNotFound or
    GainNotFound (did-you-mean), bad values ConfigError naming ``gains.NAME.GAIN``."""
    out = dict(gains)
    grouped: dict[str, dict[str, object]] = {}
    for dotted, value in changes.items():
        name, gain = split_gain_name(dotted)
        grouped.setdefault(name, {})[gain] = value
    for name, sub in grouped.items():
        unused = sorted(set(sub) & set(REGISTRY[name].unused))
        if unused:
            raise ConfigError(
                f"gains.{name}.{unused[0]}",
                sub[unused[0]],
                f"does nothing: {name} ({REGISTRY[name].summary}) never reads it",
            )
        base = out[name] if name in out else default(name)
        out[name] = set_gains(base, sub, name)
    return out


def kernel_code(controller: TrackingController) -> int | None:
    """The code of ``controller``'s kernel (its place in :data:`KERNELS`), or None for a
    controller class whose kernel the dispatch does not know (a subclass with its own
    kernel: it runs through its ``kernel`` instead)."""
    kernel = type(controller).kernel
    return next((code for code, k in enumerate(KERNELS) if k is kernel), None)


def gains_tables() -> str:
    """docs/controllers.md's tables of every controller's gains, generated from the
    registry (one per gains class, headed by the controllers that share it)."""
    groups: dict[type[Gains], list[str]] = {}
    for entry in REGISTRY.values():
        alias = f" (`{'`, `'.join(entry.aliases)}`)" if entry.aliases else ""
        groups.setdefault(entry.gains, []).append(f"`{entry.name}`{alias}")
    return gains_markdown([(", ".join(names), cls) for cls, names in groups.items()])

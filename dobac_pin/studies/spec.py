"""What to run, as one type: :class:`RunSpec` (and :class:`ArmSource`, how to load the arm).

A run specification holds everything a run needs besides the arm itself: the law's
settings and each controller's gains, the plant's unknowns, the reference, the timing and which
controllers to run. The paper's studies are named specifications
(:mod:`dobac_pin.studies.presets`); any arm gets one derived from its model
(:func:`dobac_pin.studies.defaults.defaults_for`); a TOML file overrides any field
(:mod:`dobac_pin.studies.toml`). Specifications are plain frozen dataclasses, so they
travel to sweep workers as they are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

from .._validation import as_vector, broadcast, check_count, check_positive, check_work
from ..control.config import LawConfig
from ..control.gains import Gains, gain_specs
from ..control.layout import OutLayout
from ..control.registry import REGISTRY, canonical_name, check_gains, with_gain_changes
from ..exceptions import ConfigError, shown
from ..model.arm import Arm
from ..model.loader import load_arm
from ..model.perturb import NominalError
from ..plant.config import PlantConfig
from ..plant.engines import check_engine, check_mujoco_model, make_plant
from ..plant.sensors import SensorConfig
from ..reference.base import Reference
from ..sim.checks import check_run_size, ticks, whole_ticks
from .bound import BoundSpec, bind
from .references import ReferenceSpec, sine_for_arm


@dataclass(frozen=True)
class ArmSource:
    """How to load an arm: a URDF path, a shipped arm or an example-robot-data name, the
    joints locked at home and the folders that resolve ``package://`` meshes."""

    robot: str
    """A URDF file, a shipped arm or an example-robot-data name."""
    lock: tuple[str, ...] = ()
    """Joints locked at their home position (removed from the model)."""
    package_dirs: tuple[str, ...] = ()
    """Extra folders that resolve ``package://`` mesh paths."""
    # The home configuration: None (the model's, see load_arm), "mid" or one value per joint.
    q_home: str | tuple[float, ...] | None = None
    """The home configuration: None (the model's, see ``load_arm``), "mid" (the middle of the joint
    limits) or one value per joint."""
    # Drive the gripper's finger joints too (load_arm locks them by default).
    unlock: bool = False
    """Drive the gripper's finger joints too (``load_arm`` locks them by default)."""

    def __post_init__(self) -> None:
        if not isinstance(self.unlock, bool):
            raise ConfigError("unlock", self.unlock, "must be true or false")
        if not isinstance(self.robot, str) or not self.robot:
            raise ConfigError("robot", self.robot, "must name a URDF file or a robot")
        for name in ("lock", "package_dirs"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(x, str) and x for x in value):
                raise ConfigError(name, value, "must be a list of non-empty names")
            object.__setattr__(self, name, tuple(value))
        if len(set(self.lock)) != len(self.lock):
            raise ConfigError("lock", self.lock, "names a joint twice")
        if self.q_home is not None and not (isinstance(self.q_home, str) and self.q_home == "mid"):
            object.__setattr__(self, "q_home", as_vector("q_home", self.q_home, positive=False))

    def load(self) -> Arm:
        return load_arm(
            self.robot,
            lock=self.lock,
            package_dirs=self.package_dirs,
            q_home=self.q_home,
            unlock=self.unlock,
        )


def check_controller_names(field: str, names) -> None:
    """Refuse a controller named twice in ``names``, under one spelling or two (an alias
    and its name): the one check of it, for a specification and the arena's flag."""
    seen: dict[str, str] = {}  # canonical name -> the spelling first given
    for name in names:
        canonical = canonical_name(name)
        if canonical in seen:
            how = (
                ""
                if seen[canonical] == name
                else f" ({shown(seen[canonical])} and {shown(name)}, both {shown(canonical)})"
            )
            raise ConfigError(
                field,
                ",".join(names) if field.startswith("--") else tuple(names),
                f"names {shown(name)} twice{how}: give each once",
            )
        seen[canonical] = name


@dataclass(frozen=True)
class RunSpec:
    """Everything a run needs besides the arm: law, gains, plant, reference, timing,
    controllers.

    ``law``: the tracking law's k1, k2, dt and torque limits, shared by every controller.
    ``gains``: controller name -> its gains (an instance of its registry entry's
    ``gains`` class, each controller its own); a controller absent from it runs at its
    defaults on the arm (``REGISTRY[name].gains.for_arm(arm, law)``). Aliases are
    accepted and stored under the canonical name; :meth:`with_gains` sets gains by
    dotted names (``{"adrc.bandwidth": 320.0}``).

    ``reference`` is a :class:`ReferenceSpec` (built for the arm) or a ready reference;
    None means the library's sine for the arm. ``window`` None means the second half of
    the run. ``study`` names the paper study this reproduces (with the paper's numbers in
    ``paper``), ``arm`` the arm it is for, if it names one.

    ``sensor``: the sensors and drives between plant and controller (None: the controller
    reads the true state, as in the paper); ``model_error``: the controller's nominal arm
    off the true one (None: the URDF's inertias, as in the paper). Neither is batched: a
    sweep runs such points one by one.

    Attributes:
        law: The tracking law's k1, k2, dt and torque limits, shared by every controller.
        gains: Controller name -> its gains; a controller absent runs at its defaults.
        plant: What the true plant adds to the URDF: friction, disturbance, payloads.
        reference: The target: a ReferenceSpec, a ready Reference, or None (the sine).
        duration: The simulated time of each run [s].
        window: The last seconds the indices are computed over [s]; None: half the run.
        controllers: The controllers to run, by name or alias, each once.
        max_velocity: The speed beyond which a run has diverged [rad/s or m/s].
        record_every: Keep every k-th control tick in the results (and the metrics).
        arm: The arm the specification is for (None: given to run()).
        study: The paper study it reproduces, if any.
        paper: The paper's numbers for that study.
        sensor: The sensors and drives (None: the true state, the command applied).
        model_error: The controller's nominal arm off the true one (None: the URDF's).
        engine: The true plant's physics engine, ``"pinocchio"`` or ``"mujoco"``.
        mujoco_integrator: MuJoCo's integrator by its MJCF name (engine "mujoco").
        mujoco_model: An MJCF file to build the MuJoCo plant from instead of the URDF.
    """

    law: LawConfig = field(default_factory=LawConfig)
    gains: Mapping[str, Gains] = field(default_factory=dict)
    plant: PlantConfig = field(default_factory=PlantConfig)
    reference: ReferenceSpec | Reference | None = None
    duration: float = 20.0  # [s]
    window: float | None = None  # [s]
    controllers: tuple[str, ...] = ("dobac", "ac", "pd", "oracle")
    max_velocity: float = 1e3  # [rad/s or m/s] beyond which a run has diverged
    record_every: int = 1  # keep every k-th tick in the results
    arm: ArmSource | None = None
    study: str | None = None
    paper: dict = field(default_factory=dict)
    sensor: SensorConfig | None = None
    model_error: NominalError | None = None
    # The true plant's physics engine, "pinocchio" or "mujoco", and MuJoCo's integrator
    # ("RK4", "Euler", "implicit", "implicitfast"): docs/engines.md.
    engine: str = "pinocchio"
    mujoco_integrator: str = "RK4"
    # An MJCF file to build the MuJoCo plant from instead of the arm's URDF (engine "mujoco").
    mujoco_model: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", check_positive("duration", self.duration))
        check_positive("max_velocity", self.max_velocity)
        object.__setattr__(self, "record_every", check_count("record_every", self.record_every))
        if not isinstance(self.law, LawConfig):
            raise ConfigError("law", self.law, "must be a LawConfig")
        if not isinstance(self.gains, Mapping):
            raise ConfigError("gains", self.gains, "must map controller names to their gains")
        gains: dict[str, Gains] = {}
        for name, value in self.gains.items():
            canonical = canonical_name(name)
            if canonical in gains:
                raise ConfigError("gains", name, f"gives {canonical!r}'s gains twice")
            gains[canonical] = check_gains(canonical, value)
        object.__setattr__(self, "gains", gains)
        if not isinstance(self.plant, PlantConfig):
            raise ConfigError("plant", self.plant, "must be a PlantConfig")
        check_engine(self.engine, self.mujoco_integrator, self.plant)
        object.__setattr__(self, "mujoco_model", check_mujoco_model(self.mujoco_model, self.engine))
        if isinstance(self.controllers, str) or not all(
            isinstance(c, str) for c in self.controllers
        ):
            raise ConfigError("controllers", self.controllers, "must be a list of names")
        object.__setattr__(self, "controllers", tuple(self.controllers))
        if not self.controllers:
            raise ConfigError("controllers", self.controllers, "must name at least one controller")
        check_controller_names("controllers", self.controllers)
        if (
            self.reference is not None
            and not isinstance(self.reference, ReferenceSpec)
            and not (
                hasattr(self.reference, "nv") and callable(getattr(self.reference, "sample", None))
            )
        ):
            raise ConfigError(
                "reference",
                self.reference,
                "must be a ReferenceSpec or a reference (nv and sample(t))",
            )
        if self.sensor is not None:
            if not isinstance(self.sensor, SensorConfig):
                raise ConfigError("sensor", self.sensor, "must be a SensorConfig (or None)")
            self.sensor.check_period(self.law.dt, "sensor.velocity_cutoff")
        if self.model_error is not None and not isinstance(self.model_error, NominalError):
            raise ConfigError("model_error", self.model_error, "must be a NominalError (or None)")
        if self.arm is not None and not isinstance(self.arm, ArmSource):
            raise ConfigError("arm", self.arm, "must be an ArmSource (or None)")
        if self.window is not None:
            check_positive("window", self.window)
            if self.window > self.duration:
                raise ConfigError(
                    "window", self.window, f"is longer than the run ({self.duration:g} s)"
                )
        whole_ticks(self.duration, self.law.dt)
        sample = self.law.dt * self.record_every  # [s] between recorded samples
        if self.metric_window < sample:
            raise ConfigError(
                "window", self.metric_window, f"is shorter than one recorded sample ({sample:g} s)"
            )

    @property
    def metric_window(self) -> float:
        """The window of the metrics [s]: ``window``, or the second half of the run."""
        return self.window if self.window is not None else self.duration / 2

    def build_reference(self, arm: Arm) -> Reference:
        if self.reference is None:
            reference = sine_for_arm(arm)
        elif isinstance(self.reference, ReferenceSpec):
            reference = self.reference.build(arm, self.duration)
        else:
            reference = self.reference
        if reference.nv != arm.nv:
            raise ConfigError(
                "reference", reference.nv, f"has {reference.nv} joints, the arm has {arm.nv}"
            )
        return reference

    def build_plant(self, arm: Arm):
        """The true plant of ``arm`` on this specification's engine (which refuses an arm
        it cannot build: call it before anything runs)."""
        return make_plant(arm, self.plant, self.engine, self.mujoco_integrator, self.mujoco_model)

    def bind(self, arm: Arm) -> BoundSpec:
        """This specification checked on ``arm``, once: a
        :class:`~dobac_pin.studies.bound.BoundSpec` (:func:`dobac_pin.studies.bound.bind`)."""
        return bind(self, arm)

    def load_arm(self) -> Arm:
        if self.arm is None:
            raise ConfigError("arm", None, "the run specification names no arm: pass one")
        return self.arm.load()

    def check_joint_vectors(self, arm: Arm) -> None:
        """Refuse a per-joint setting (a per-joint gain of any controller's gains: DOBAC's Q, R,
        K_V; the plant's friction, disturbance) whose length is
        neither 1 (every joint) nor the arm's nv, before anything runs."""
        plant = self.plant
        for name, gains in self.gains.items():  # every controller's given gains, run or not
            for spec in gain_specs(gains):
                if spec.per_joint:
                    broadcast(getattr(gains, spec.name), arm.nv, f"gains.{name}.{spec.name}")
        groups = (
            ("plant.friction", plant.friction, ("viscous", "coulomb")),
            ("plant.disturbance", plant.disturbance, ("amplitude", "omega", "phase", "offset")),
        )
        for section, obj, names in groups:
            for name in names if obj is not None else ():
                broadcast(getattr(obj, name), arm.nv, f"{section}.{name}")

    def check_size(self, arm: Arm, runs: int = 1) -> None:
        """Refuse, before anything is allocated, a run of this specification on ``arm``
        (``runs`` at once, a batch) whose controllers, time and reference tables, logs
        and results exceed the memory budget
        (:func:`dobac_pin._validation.memory_budget`); the message says how to get under
        it (``record_every``, a shorter run, a larger dt, fewer RBF nodes). Then refuse
        more integrator steps (ticks x substeps) than the work limit
        (:func:`dobac_pin._validation.check_work`)."""
        extra = max(self.gains_for(name, arm).check_size(arm.nv, runs) for name in self.controllers)
        kept = len(self.controllers) if runs == 1 else 1  # a spec's results are kept together
        check_run_size(
            f"{kept * runs} run(s) of {self.duration:g} s on {arm.name}",
            self.duration,
            self.law.dt,
            self.record_every,
            arm.nq,
            arm.nv,
            OutLayout(arm.nv).size,
            runs=runs,
            kept=kept,
            extra=extra,
        )
        n, _ = ticks(self.duration, self.law.dt)
        check_work(
            "the run",
            float(n) * self.plant.substeps * runs,
            f"{n:.4g} ticks x {self.plant.substeps} substeps: fewer substeps, a shorter "
            "run or a larger dt",
        )

    def replace(self, **changes) -> RunSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def gains_for(self, name: str, arm: Arm) -> Gains:
        """Controller ``name``'s gains: its entry in ``gains``, else its defaults on
        ``arm`` under this specification's law."""
        canonical = canonical_name(name)
        given = self.gains.get(canonical)
        return given if given is not None else REGISTRY[canonical].default_gains(arm, self.law)

    def with_gains(self, changes: Mapping[str, object]) -> RunSpec:
        """A copy with gains set by dotted names, ``{"adrc.bandwidth": 320.0,
        "dobac.ka3": 500.0, "dobac.actor_rbf.width": 3.0}`` (canonical or alias controller
        names), validated: an unknown controller raises ControllerNotFound, an unknown
        gain GainNotFound (both with did-you-mean), a bad value ConfigError. A controller
        without gains here starts from its defaults on the specification's arm (loaded
        for it), or its class defaults if the specification names no arm."""
        arm: list[Arm] = []

        def default(name: str) -> Gains:
            if self.arm is None:
                return REGISTRY[name].gains()
            if not arm:
                arm.append(self.load_arm())
            return REGISTRY[name].default_gains(arm[0], self.law)

        return self.replace(gains=with_gain_changes(self.gains, changes, default))

    def with_duration(self, duration: float, window: float | None = None) -> RunSpec:
        """The run made ``duration`` long. The metric window is ``window`` if given; else
        a window of the second half stays the second half, and a fixed window (the paper's
        last 20 s) is kept where it fits in the second half, else becomes it. The one
        rule the command line, TOML files, sweeps and the scenarios apply."""
        return self.replace(**self.duration_changes(duration, window))

    def duration_changes(self, duration: float, window: float | None = None) -> dict:
        """The fields :meth:`with_duration` changes, to apply with other changes in one
        :meth:`replace` (so that, e.g., a new ``dt`` is checked against the new duration,
        not the old one)."""
        if window is None and self.window is not None:
            window = self.window if self.window <= duration / 2 else None
        return {"duration": duration, "window": window}

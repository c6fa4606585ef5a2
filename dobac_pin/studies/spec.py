"""What to run, as one type: :class:`RunSpec` (and :class:`ArmSource`, how to load the arm).

A run specification holds everything a run needs besides the arm itself: the
controllers' settings, the plant's unknowns, the reference, the timing and which
controllers to run. The paper's studies are named specifications
(:mod:`dobac_pin.studies.presets`); any arm gets one derived from its model
(:func:`dobac_pin.studies.defaults.defaults_for`); a TOML file overrides any field
(:mod:`dobac_pin.studies.toml`). Specifications are plain frozen dataclasses, so they
travel to sweep workers as they are.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from .._validation import as_vector, broadcast, check_count, check_positive, check_work
from ..control.config import DobacConfig
from ..control.layout import OutLayout
from ..control.registry import canonical_name
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..model.loader import load_arm
from ..model.perturb import NominalError
from ..plant.config import PlantConfig
from ..plant.engines import check_engine, check_mujoco_model, make_plant
from ..plant.sensors import SensorConfig
from ..reference.base import Reference
from ..sim.loop import check_run_size
from .references import ReferenceSpec, sine_for_arm


@dataclass(frozen=True)
class ArmSource:
    """How to load an arm: a URDF path, a shipped arm or an example-robot-data name, the
    joints locked at home and the folders that resolve ``package://`` meshes."""

    robot: str
    lock: tuple[str, ...] = ()
    package_dirs: tuple[str, ...] = ()
    # The home configuration: None (the model's, see load_arm), "mid" or one value per joint.
    q_home: str | tuple[float, ...] | None = None
    # Drive the gripper's finger joints too (load_arm locks them by default).
    unlock: bool = False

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


@dataclass(frozen=True)
class RunSpec:
    """Everything a run needs besides the arm: gains, plant, reference, timing, controllers.

    ``reference`` is a :class:`ReferenceSpec` (built for the arm) or a ready reference;
    None means the library's sine for the arm. ``window`` None means the second half of
    the run. ``study`` names the paper study this reproduces (with the paper's numbers in
    ``paper``), ``arm`` the arm it is for, if it names one.

    ``sensor``: the sensors and drives between plant and controller (None: the controller
    reads the true state, as in the paper); ``model_error``: the controller's nominal arm
    off the true one (None: the URDF's inertias, as in the paper). Neither is batched: a
    sweep runs such points one by one.
    """

    controller: DobacConfig = field(default_factory=DobacConfig)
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
        if not isinstance(self.controller, DobacConfig):
            raise ConfigError("controller", self.controller, "must be a DobacConfig")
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
        seen: dict[str, str] = {}  # canonical name -> the spelling first given
        for name in self.controllers:
            canonical = canonical_name(name)
            if canonical in seen:
                same = (
                    f"{seen[canonical]!r} twice"
                    if seen[canonical] == name
                    else f"{seen[canonical]!r} and {name!r}, both {canonical!r}"
                )
                raise ConfigError(
                    "controllers",
                    self.controllers,
                    f"names a controller twice ({same}): give each once",
                )
            seen[canonical] = name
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
            self.sensor.check_period(self.controller.dt, "sensor.velocity_cutoff")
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
        if self.duration < self.controller.dt:
            raise ConfigError(
                "duration", self.duration, f"is shorter than dt ({self.controller.dt} s)"
            )
        dt = self.controller.dt
        n = round(self.duration / dt)
        if n < 2:
            raise ConfigError(
                "duration",
                self.duration,
                f"is one control period (dt = {dt:g} s): a closed loop needs >= 2 ticks",
            )
        if abs(n * dt - self.duration) > 1e-6 * dt + 1e-12 * self.duration:
            raise ConfigError(
                "duration",
                self.duration,
                f"is not a whole number of control "
                f"periods (dt = {dt:g} s): the run would last {n * dt:.6g} s; "
                "give a multiple of dt",
            )
        sample = self.controller.dt * self.record_every  # [s] between recorded samples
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

    def load_arm(self) -> Arm:
        if self.arm is None:
            raise ConfigError("arm", None, "the run specification names no arm: pass one")
        return self.arm.load()

    def check_joint_vectors(self, arm: Arm) -> None:
        """Refuse a per-joint setting (Q, R, K_V, friction, disturbance) whose length is
        neither 1 (every joint) nor the arm's nv, before anything runs."""
        plant = self.plant
        groups = (
            ("controller", self.controller, ("Q", "R", "K_V")),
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
        extra = self.controller.check_size(arm.nv, runs)
        kept = len(self.controllers) if runs == 1 else 1  # a spec's results are kept together
        check_run_size(
            f"{kept * runs} run(s) of {self.duration:g} s on {arm.name}",
            self.duration,
            self.controller.dt,
            self.record_every,
            arm.nq,
            arm.nv,
            OutLayout(arm.nv).size,
            runs=runs,
            kept=kept,
            extra=extra,
        )
        n = round(self.duration / self.controller.dt)
        check_work(
            "the run",
            float(n) * self.plant.substeps * runs,
            f"{n:.4g} ticks x {self.plant.substeps} substeps: fewer substeps, a shorter "
            "run or a larger dt",
        )

    def replace(self, **changes) -> RunSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_duration(self, duration: float, window: float | None = None) -> RunSpec:
        """The run made ``duration`` long. The metric window is ``window`` if given; else
        a window of the second half stays the second half, and a fixed window (the paper's
        last 20 s) is kept where it fits in the second half, else becomes it. The one
        rule the command line, TOML files, sweeps and the scenarios apply."""
        if window is None and self.window is not None:
            window = self.window if self.window <= duration / 2 else None
        return self.replace(duration=duration, window=window)

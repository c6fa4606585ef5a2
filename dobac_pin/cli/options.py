"""The options every command that simulates shares (simulate, sweep), and what they make:
the arm and its run specification."""

from __future__ import annotations

import argparse
import math
import sys
import weakref
from dataclasses import replace
from pathlib import Path

from ..control.registry import REGISTRY
from ..exceptions import ConfigError, shown
from ..model.perturb import NominalError
from ..plant.config import Payload
from ..plant.engines import ENGINES, MUJOCO_INTEGRATORS, check_mujoco_model
from ..plant.sensors import SensorConfig
from ..sim.loop import ticks
from ..studies.bound import BoundSpec
from ..studies.defaults import spec_for
from ..studies.presets import STUDIES
from ..studies.references import held
from ..studies.spec import ArmSource, RunSpec
from ..studies.toml import apply_toml, check_arm_table, load_toml
from .gain_options import add_gain_option, gain_changes
from .reference_options import (
    PATH_FLAGS,
    add_reference_options,
    case_insensitive,
    reference_from_flags,
)


class StoreOnce(argparse.Action):
    """argparse's ``store``, refusing an option given twice (``--lock a --lock b`` would
    silently lock b only, ``--duration 1 --duration 5`` run 5 s): a usage error. What was
    given is tracked per namespace, outside it (the namespace holds only the options)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._given: weakref.WeakValueDictionary = weakref.WeakValueDictionary()

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if self._given.get(id(namespace)) is namespace:
            name = option_string or self.dest
            parser.error(
                f"{name} is given twice ({_shown(getattr(namespace, self.dest))}, "
                f"then {_shown(values)}): give it once"
            )
        self._given[id(namespace)] = namespace
        setattr(namespace, self.dest, values)


def _shown(value) -> str:
    if isinstance(value, list | tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def refuse_repeats(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make every single-value option ``parser`` is given from now on (action ``store``,
    the default; its argument groups share the registry) a :class:`StoreOnce`."""
    parser.register("action", None, StoreOnce)
    parser.register("action", "store", StoreOnce)
    return parser


def positive_float(name: str, allow_inf: bool = False):
    """An argparse type: a number > 0 (finite unless ``allow_inf``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a number, got {shown(text)}"
            ) from None
        if not value > 0 or (value == float("inf") and not allow_inf):
            limit = "> 0 (inf: no waiting)" if allow_inf else "finite and > 0"
            raise argparse.ArgumentTypeError(f"{name} must be {limit}, got {shown(text)}")
        return value

    return parse


def positive_int(name: str):
    """An argparse type: an integer >= 1."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1, got {shown(text)}")
        return value

    return parse


def number(name: str, integer: bool = False):
    """An argparse type: a finite number (an integer if ``integer``); its range is the
    setting's own check (a ConfigError naming the flag, see :func:`sensor_setting`)."""

    def parse(text: str) -> float | int:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{name} must be {kind}, got {shown(text)}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {shown(text)}")
        return value

    return parse


def names(text: str) -> list[str]:
    """An argparse type: comma-separated names."""
    return [x.strip() for x in text.split(",") if x.strip()]


def q_home(text: str) -> str | tuple[float, ...]:
    """An argparse type: ``mid`` or comma-separated finite numbers."""
    if text.strip().lower() == "mid":
        return "mid"
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(x) for x in values):
        raise argparse.ArgumentTypeError(
            "--q-home takes mid or comma-separated finite numbers (one per joint), got "
            f"{shown(text)}"
        )
    return values


def folder(name: str):
    """An argparse type: the path of an existing folder (a typo is refused, not ignored;
    ``name`` says what the folder is for)."""

    def parse(text: str) -> str:
        if not Path(text).is_dir():
            what = "is a file" if Path(text).exists() else "does not exist"
            raise argparse.ArgumentTypeError(
                f"{shown(text)} {what}: give an existing {name} folder"
            )
        return text

    return parse


def payload(text: str) -> Payload:
    mass, sep, frame = text.partition("@")
    try:
        m = float(mass)
    except ValueError:
        m = float("nan")
    if not sep or not frame or not (m >= 0 and m < float("inf")):
        raise argparse.ArgumentTypeError(
            f"--payload takes KG@FRAME (e.g. 1.5@tool0), got {shown(text)}"
        )
    return Payload(m, frame)


def add_run_options(p: argparse.ArgumentParser) -> None:
    """The options shared by every command that simulates (simulate, sweep)."""
    p.add_argument(
        "--robot",
        required=True,
        help="a URDF file, a shipped arm (two_link_planar, single_link: the paper's "
        "studies) or an example-robot-data name (see `dobac-pin robots`)",
    )
    p.add_argument(
        "--study",
        choices=sorted(STUDIES),
        help="run a paper study on its shipped arm (what --robot two_link_planar or "
        "single_link run by default)",
    )
    p.add_argument(
        "--controllers",
        type=names,
        default=None,
        help=f"comma-separated, of: {controller_names()} (default: dobac, ac, pd, "
        "oracle, the paper's four; docs/controllers.md)",
    )
    p.add_argument(
        "--duration",
        type=positive_float("--duration"),
        help="[s] (default 20; the paper's studies 40)",
    )
    p.add_argument("--dt", type=positive_float("--dt"), help="control period [s] (default 5e-4)")
    add_gain_option(p)
    p.add_argument(
        "--window",
        type=positive_float("--window"),
        help="metrics over the last WINDOW s (default: second half of the run)",
    )
    add_reference_options(p, positive_float)
    p.add_argument(
        "--hold-reference",
        action="store_true",
        help="a CSV reference shorter than the run holds its last row (with a warning) "
        "instead of being refused",
    )
    p.add_argument(
        "--payload",
        type=payload,
        action="append",
        default=[],
        help="KG@FRAME: a point payload on the true plant (repeatable)",
    )
    p.add_argument(
        "--lock",
        type=names,
        action="extend",
        default=[],
        help="JOINT,...: joints locked at home (repeatable: --lock a --lock b is --lock a,b)",
    )
    p.add_argument(
        "--unlock",
        action="store_true",
        help="drive the gripper's finger joints too (locked at home by default)",
    )
    p.add_argument(
        "--q-home",
        type=q_home,
        default=None,
        metavar="VALUES|mid",
        help="home pose: one value per joint in tangent order, comma-separated "
        "(an angle for a continuous joint), or mid for the middle of the "
        "joint limits (default: the model's; zero, or mid where zero is "
        "outside a joint's limits)",
    )
    p.add_argument(
        "--package-dir",
        type=folder("mesh"),
        action="append",
        default=[],
        help="extra folder to resolve package:// mesh paths (repeatable)",
    )
    p.add_argument("--config", type=Path, help="a TOML file overriding the defaults")
    p.add_argument(
        "--no-torque-limits",
        action="store_true",
        help="no torque saturation at the URDF's effort limits: neither the "
        "plant's actuators nor the controller's own clipping",
    )
    add_engine_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_sensor_options(p)


def controller_names() -> str:
    """Every controller the registry has, each with its aliases: what --controllers takes."""
    return ", ".join(
        e.name + (f" ({' or '.join(e.aliases)})" if e.aliases else "") for e in REGISTRY.values()
    )


def add_engine_options(p: argparse.ArgumentParser) -> None:
    """--engine and --mujoco-integrator: the true plant's physics engine (simulate, sweep,
    arena)."""
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default=None,
        help="the true plant's physics engine (default pinocchio; mujoco: the same "
        "arm in MuJoCo, see docs/engines.md)",
    )
    p.add_argument(
        "--mujoco-integrator",
        choices=MUJOCO_INTEGRATORS,
        default=None,
        help="MuJoCo's integrator with --engine mujoco (default RK4)",
    )
    p.add_argument(
        "--mjcf",
        metavar="FILE",
        default=None,
        help="an MJCF file of the arm to build the MuJoCo plant from instead of "
        "its URDF (implies --engine mujoco; docs/engines.md)",
    )


def engine_changes(args) -> dict:
    """The RunSpec changes --engine, --mujoco-integrator and --mjcf ask for (none when not
    given; --mjcf implies --engine mujoco and is refused with another engine)."""
    changes = {
        key: getattr(args, key)
        for key in ("engine", "mujoco_integrator")
        if getattr(args, key, None) is not None
    }
    mjcf = getattr(args, "mjcf", None)
    if mjcf is not None:
        engine = changes.setdefault("engine", "mujoco")
        try:
            changes["mujoco_model"] = check_mujoco_model(mjcf, engine)
        except ConfigError as exc:  # named as the option that gave it
            if exc.field != "mujoco_model":  # (the budget's own message names the file)
                raise
            raise ConfigError("--mjcf", exc.value, exc.requirement) from None
    return changes


# The sensor model's flags, by the SensorConfig field each sets.
SENSOR_FLAGS = {
    "counts": "--encoder-counts",
    "noise": "--sensor-noise",
    "velocity_cutoff": "--velocity-cutoff",
    "delay": "--delay",
    "actuator_lag": "--actuator-lag",
    "seed": "--sensor-seed",
}
MODEL_ERROR_FLAGS = {"relative": "--model-error", "seed": "--model-error-seed"}


def add_sensor_options(p: argparse.ArgumentParser) -> None:
    """The sensor model's and the model error's flags (docs/sensors.md)."""
    g = p.add_argument_group(
        "sensors and model error",
        "what the controller reads and believes (default: the true state and the URDF's model)",
    )
    g.add_argument(
        "--sensor",
        choices=("ideal", "realistic"),
        help="ideal: the true state (the default); realistic: "
        "SensorConfig.realistic(), a mid-range servo drive (the flags below "
        "override its fields)",
    )
    for dest, flag, integer, text in (
        ("counts", "--encoder-counts", True, "N: encoder counts per revolution (>= 2)"),
        (
            "noise",
            "--sensor-noise",
            False,
            "STD: Gaussian noise on each joint coordinate [rad or m]",
        ),
        (
            "velocity_cutoff",
            "--velocity-cutoff",
            False,
            "HZ: the velocity filter's cut-off (below 1 / (2 dt))",
        ),
        ("delay", "--delay", True, "TICKS: computation delay of the measurement (0-1000)"),
        ("actuator_lag", "--actuator-lag", False, "S: the drives' first-order torque lag"),
        ("seed", "--sensor-seed", True, "N: the sensor noise's seed"),
    ):
        g.add_argument(
            flag,
            dest=f"sensor_{dest}",
            type=number(flag, integer),
            default=None,
            help=f"{text}; any of these implies a sensor model (on "
            "SensorConfig() unless --sensor realistic or a TOML [sensor])",
        )
    g.add_argument(
        "--model-error",
        dest="model_error_relative",
        type=number("--model-error"),
        default=None,
        metavar="REL",
        help="the controller's nominal masses, centres of mass and inertias off "
        "by up to REL (0 to 0.9; 0.2 is +-20 %%), seeded",
    )
    g.add_argument(
        "--model-error-seed",
        dest="model_error_seed",
        type=number("--model-error-seed", integer=True),
        default=None,
        metavar="N",
        help="the model error's draw (implies --model-error 0.2 unless given)",
    )


def flagged(build, flags: dict[str, str]):
    """``build()``, a ConfigError it raises about a field named by its flag in ``flags``."""
    try:
        return build()
    except ConfigError as exc:
        field = exc.field.rpartition(".")[2]
        if field not in flags:
            raise
        raise ConfigError(flags[field], exc.value, exc.requirement) from None


def sensor_setting(
    args: argparse.Namespace, current: SensorConfig | None, dt: float
) -> SensorConfig | None:
    """The sensor model from the flags over ``current`` (the study's or the TOML file's):
    ``--sensor ideal`` none, ``--sensor realistic`` the preset; each field flag sets
    its field (on SensorConfig() where there is no sensor model yet); its cut-off is
    checked at dt with the specification (``RunSpec``), named by its flag if given."""
    given = {f: getattr(args, f"sensor_{f}", None) for f in SENSOR_FLAGS}
    given = {f: value for f, value in given.items() if value is not None}
    kind = getattr(args, "sensor", None)
    if kind == "ideal" and given:
        flags = ", ".join(SENSOR_FLAGS[f] for f in given)
        raise ConfigError(
            "--sensor",
            "ideal",
            f"means no sensor model, so {flags} has "
            "nothing to set: leave out --sensor ideal, or give --sensor "
            "realistic to start from the preset",
        )
    if kind == "ideal":
        current = None
    elif kind == "realistic":
        current = SensorConfig.realistic()
    if given:
        base = current if current is not None else SensorConfig()
        current = flagged(lambda: base.replace(**given), SENSOR_FLAGS)
    return current


def model_error_setting(
    args: argparse.Namespace, current: NominalError | None
) -> NominalError | None:
    """The model error from the flags over ``current``: ``--model-error REL``,
    ``--model-error-seed N`` (either implies one)."""
    given = {f: getattr(args, f"model_error_{f}", None) for f in MODEL_ERROR_FLAGS}
    given = {f: value for f, value in given.items() if value is not None}
    if not given:
        return current
    base = current if current is not None else NominalError()
    return flagged(lambda: base.replace(**given), MODEL_ERROR_FLAGS)


def add_record_option(p: argparse.ArgumentParser) -> None:
    """``--record-every N``: the samples a run's .npz file keeps (the metrics use all)."""
    p.add_argument(
        "--record-every",
        type=positive_int("--record-every"),
        default=None,
        metavar="N",
        help="keep every N-th control tick in the .npz files (1: every "
        "tick, full resolution; default: the most that keeps samples <= 5 ms apart, "
        "10 at dt = 5e-4; at most the run's ticks); the metrics always use every "
        "tick",
    )


def check_record_every(every: int | None, spec: RunSpec) -> None:
    """Refuse a ``--record-every`` beyond the run's recorded ticks (its file would keep
    one sample) before anything runs."""
    n, rows = ticks(spec.duration, spec.law.dt, spec.record_every)
    if every is not None and every > rows:
        what = f"{n} control ticks" + ("" if rows == n else f", {rows} of them recorded")
        raise ConfigError(
            "--record-every",
            every,
            f"is more than the run has ({what}: "
            f"{spec.duration:g} s at dt = {spec.law.dt:g} s); give "
            f"N <= {rows} (1: every tick)",
        )


def arm_source(args: argparse.Namespace, toml: dict | None = None) -> ArmSource:
    """How to load the arm: the flags, over a TOML file's ``[arm]`` table."""
    table = dict((toml or {}).get("arm", {}))
    q = getattr(args, "q_home", None)
    return ArmSource(
        str(args.robot),
        tuple(args.lock),
        tuple(args.package_dir),
        q_home=q if q is not None else table.get("q_home"),
        unlock=bool(getattr(args, "unlock", False)),
    )


def prepare_run(args: argparse.Namespace) -> BoundSpec:
    """The arm, its run specification (the study or defaults, the TOML file, then the
    flags) and the reference, checked once, before anything runs: the specification
    when it is made and when it is bound to the arm (:meth:`RunSpec.bind`); here the
    flags are mapped to fields, and the one check of a flag itself (--record-every
    against the run's ticks)."""
    toml = load_toml(args.config) if args.config is not None else None
    if toml is not None:
        check_arm_table(toml.get("arm", {}))
    source = arm_source(args, toml)
    arm = source.load()
    if arm.locked_grippers:
        names = ", ".join(arm.locked_grippers)
        print(
            f"dobac-pin: locked the gripper joints {names} at home (--unlock drives them)",
            file=sys.stderr,
        )
    spec = spec_for(source, arm, getattr(args, "study", None))
    if toml is not None:
        spec = apply_toml(spec, toml)
    changes: dict = {}
    if args.duration is not None:
        spec = spec.with_duration(args.duration, args.window)
    elif args.window is not None:
        changes["window"] = args.window
    if args.controllers is not None:
        changes["controllers"] = tuple(case_insensitive(args.controllers))
    if args.dt is not None:
        changes["law"] = spec.law.replace(dt=args.dt)
    plant = spec.plant
    if args.payload:
        plant = replace(plant, payloads=plant.payloads + tuple(args.payload))
    law = changes.get("law", spec.law)
    if args.no_torque_limits:
        plant = replace(plant, torque_limits=False)
        law = law.replace(torque_limits=False)
    changes["plant"], changes["law"] = plant, law
    changes["sensor"] = sensor_setting(args, spec.sensor, law.dt)
    changes["model_error"] = model_error_setting(args, spec.model_error)
    if args.reference is not None or any(getattr(args, f, None) is not None for f in PATH_FLAGS):
        changes["reference"] = reference_from_flags(args, spec.reference)
    if args.hold_reference:
        changes["reference"] = held(changes.get("reference", spec.reference))
    changes.update(engine_changes(args))
    # The cut-off, checked at dt with the specification, is named by its flag if given.
    cutoff = getattr(args, "sensor_velocity_cutoff", None) is not None
    flags = {"velocity_cutoff": "--velocity-cutoff"} if cutoff else {}
    spec = flagged(lambda: spec.replace(**changes), flags)
    if getattr(args, "gain", None):
        spec = spec.with_gains(gain_changes(spec, arm, args.gain))
    bound = spec.bind(arm)
    check_record_every(getattr(args, "record_every", None), spec)
    return bound

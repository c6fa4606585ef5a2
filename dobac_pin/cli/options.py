"""The options every command that simulates shares (simulate, sweep), and what they make:
the arm and its run specification."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from ..control.registry import REGISTRY
from ..exceptions import ConfigError
from ..model.perturb import NominalError
from ..plant.engines import ENGINES, MUJOCO_INTEGRATORS, check_mujoco_model
from ..plant.sensors import SensorConfig
from ..sim.loop import ticks
from ..studies.bound import BoundSpec
from ..studies.defaults import spec_for
from ..studies.presets import STUDIES
from ..studies.references import held
from ..studies.spec import ArmSource, RunSpec
from ..studies.toml import apply_toml, check_arm_table, load_toml
from .arg_types import (
    case_insensitive,
    folder,
    names,
    number,
    payload,
    positive_float,
    positive_int,
    q_home,
)
from .gain_options import add_gain_option, gain_changes
from .reference_options import PATH_FLAGS, add_reference_options, reference_from_flags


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
        spec = apply_toml(spec, toml, args.duration, args.window)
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

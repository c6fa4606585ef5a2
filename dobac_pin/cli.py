"""The ``dobac-pin`` command line.

    dobac-pin simulate --robot NAME_OR_PATH [options]   run controllers on an arm
    dobac-pin robots                                    list the usable example-robot-data arms
    dobac-pin play RESULT.npz [--html FILE | --meshcat] play a saved run in the browser
    dobac-pin sweep --robot R --grid payload=0,1 ...    a resumable grid of runs

Bad input prints one line saying what is wrong and exits with status 2; never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from .exceptions import ConfigError, DobacError
from .playback_cli import (
    add_play_parser,
    add_playback_options,
    after_simulate,
    arm_meta,
    live_session,
)

PROG = "dobac-pin"


class UsageError(DobacError):
    """A command-line argument has a bad value."""


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (and exit status 2)."""

    def error(self, message: str):  # noqa: D401
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def _positive_float(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (value > 0 and value < float("inf")):
            raise argparse.ArgumentTypeError(f"{name} must be finite and > 0, got {text!r}")
        return value

    return parse


def _payload(text: str):
    from .plant import Payload

    mass, sep, frame = text.partition("@")
    try:
        m = float(mass)
    except ValueError:
        m = float("nan")
    if not sep or not frame or not (m >= 0 and m < float("inf")):
        raise argparse.ArgumentTypeError(f"--payload takes KG@FRAME (e.g. 1.5@tool0), got {text!r}")
    return Payload(m, frame)


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def add_run_options(p: argparse.ArgumentParser) -> None:
    """The options shared by every command that simulates (simulate, sweep)."""
    p.add_argument("--robot", required=True,
                   help="a URDF file, a shipped arm (two_link_planar, single_link) or an "
                        "example-robot-data name (see `dobac-pin robots`)")  # fmt: skip
    p.add_argument("--controllers", type=_names, default=None,
                   help="comma-separated: dobac (Controller 1), ac (Controller 2), pd, oracle "
                        "(default: all four)")  # fmt: skip
    p.add_argument("--duration", type=_positive_float("--duration"), help="[s] (default 20)")
    p.add_argument("--dt", type=_positive_float("--dt"), help="control period [s] (default 5e-4)")
    p.add_argument(
        "--window",
        type=_positive_float("--window"),
        help="metrics over the last WINDOW s (default: second half of the run)",
    )
    p.add_argument("--reference", help="sine (default), minjerk, or a CSV file of t, q_1..q_n rows")
    p.add_argument(
        "--payload",
        type=_payload,
        action="append",
        default=[],
        help="KG@FRAME: a point payload on the true plant (repeatable)",
    )
    p.add_argument("--lock", type=_names, default=[], help="JOINT,...: joints locked at home")
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="extra folder to resolve package:// mesh paths (repeatable)",
    )
    p.add_argument("--config", type=Path, help="a TOML file overriding the defaults")
    p.add_argument(
        "--no-torque-limits",
        action="store_true",
        help="do not saturate torques at the URDF effort limits",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def build_parser() -> Parser:
    parser = Parser(prog=PROG, description="DOBAC learning control on any URDF arm (Pinocchio).")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    sim = sub.add_parser("simulate", help="run controllers on an arm and write metrics and results",
                         description="Run each controller on the arm, print Mz/mu/sigma per joint, "
                                     "write DIR/metrics.json and one .npz per run.")  # fmt: skip
    add_run_options(sim)
    sim.add_argument("--out", type=Path, help="output folder (default out/ROBOT)")
    sim.add_argument("--force", action="store_true", help="write into a non-empty --out folder")
    add_playback_options(sim)
    sim.set_defaults(func=cmd_simulate)
    rob = sub.add_parser("robots", help="list the example-robot-data arms that load as fixed-base arms",
                         description="List the example-robot-data models that load as usable "
                                     "fixed-base arms, with their joint counts.")  # fmt: skip
    rob.add_argument("--refresh", action="store_true", help="rebuild the cached list")
    rob.set_defaults(func=cmd_robots)
    add_play_parser(sub)
    from .sweep_cli import add_sweep_parser

    add_sweep_parser(sub, add_run_options)
    return parser


def prepare_run(args):
    """Arm, settings and reference from the shared run options."""
    from .plant import PlantConfig  # noqa: F401
    from .robots import load_arm
    from .settings import ReferenceSpec, apply_toml, defaults_for, load_toml

    arm = load_arm(args.robot, lock=tuple(args.lock), package_dirs=tuple(args.package_dir))
    settings = defaults_for(arm)
    if args.config is not None:
        settings = apply_toml(settings, load_toml(args.config))
    changes: dict = {}
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.window is not None:
        changes["window"] = args.window
    elif args.duration is not None:
        changes["window"] = None  # second half of the new duration
    if args.controllers is not None:
        changes["controllers"] = tuple(args.controllers)
    if args.dt is not None:
        changes["controller"] = settings.controller.replace(dt=args.dt)
    plant = settings.plant
    if args.payload:
        plant = plant.__class__(
            **{**plant.__dict__, "payloads": plant.payloads + tuple(args.payload)}
        )
    if args.no_torque_limits:
        plant = plant.__class__(**{**plant.__dict__, "torque_limits": False})
    changes["plant"] = plant
    if args.reference is not None:
        kind = args.reference
        spec = (
            ReferenceSpec(kind)
            if kind in ("sine", "minjerk")
            else ReferenceSpec("csv", {"file": kind})
        )
        changes["reference"] = spec
    settings = settings.replace(**changes)
    from .controllers import canonical_name

    for name in settings.controllers:
        canonical_name(name)
    for payload in settings.plant.payloads:
        arm.frame_id(payload.frame)
    reference = settings.build_reference(arm)
    if reference.nv != arm.nv:
        raise ConfigError("reference", reference.nv, f"has {reference.nv} joints, the arm {arm.nv}")
    return arm, settings, reference


def check_out_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", str(out), "is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(
            "--out", str(out), "exists and is not empty (pass --force to write into it)"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".dobac-pin-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError("--out", str(out), f"is not writable ({exc.strerror})") from None


def cmd_simulate(args) -> int:
    from .defaults import check_reference_limits
    from .io import write_json
    from .report import metrics_table
    from .runner import run_settings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        arm, settings, reference = prepare_run(args)
        check_reference_limits(arm, reference, settings.duration)
    for w in caught:
        print(f"{PROG}: warning: {w.message}", file=sys.stderr)
    out = args.out or Path("out") / Path(arm.name).name
    check_out_dir(out, args.force)
    window = settings.metric_window
    with live_session(args, arm) as live:  # a Meshcat server on 127.0.0.1 with --meshcat
        results, runs = run_settings(
            arm, settings, reference, out, progress=not args.quiet, meta=arm_meta(args),
            plant_hook=lambda plant: live.stream(plant, reference),
        )  # fmt: skip
    failed = [f"{name}: {rec['error']}" for name, rec in runs.items() if "error" in rec]
    write_json(out / "metrics.json", {"robot": arm.name, "window_s": window,
                                      "duration_s": settings.duration, "dt_s": settings.controller.dt,
                                      "runs": runs})  # fmt: skip
    good = {k: v for k, v in runs.items() if "Mz" in v}
    if good:
        print(f"\n{arm.name}: indices of |z1| over the last {window:g} s")
        print(metrics_table(good, joints=arm.joint_names))
    for name, rec in good.items():
        if rec["saturated_fraction"] > 0:
            print(f"{PROG}: warning: {name} saturated the torque on {rec['saturated_fraction']:.1%} "
                  "of the ticks (effort limits of the URDF)", file=sys.stderr)  # fmt: skip
    for line in failed:
        print(f"{PROG}: {line}", file=sys.stderr)
    if results:
        from .plots import standard_figures

        standard_figures(results, out, window=window)
    after_simulate(args, arm, results, out)  # --html playback files and report.html
    print(f"wrote {out}/metrics.json and {len(runs)} .npz files")
    return 1 if failed else 0


def cmd_robots(args) -> int:
    from .robots import list_fixed_base_arms

    arms = list_fixed_base_arms(refresh=args.refresh)
    print(f"{'robot':<28} {'joints':>6} {'nq':>4} {'nv':>4}")
    for a in arms:
        print(f"{a['name']:<28} {a['joints']:>6} {a['nq']:>4} {a['nv']:>4}")
    print(f"{len(arms)} fixed-base arms (load any with --robot NAME)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        return args.func(args)
    except DobacError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

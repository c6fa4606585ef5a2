"""Command-line pieces for browser playback: ``dobac-pin play`` and ``simulate --html/--meshcat``.

    dobac-pin play RESULT.npz [RESULT.npz ...] [--html FILE | --meshcat] [--fps N]
                   [--speed X] [--zmq-url URL] [--robot NAME_OR_PATH] [--lock J,...]
                   [--package-dir DIR]

Without ``--html`` or ``--meshcat``, ``play`` writes RESULT.html beside the result (for
several results, one page that switches between them: playback.html beside the first).
Bad input raises :class:`dobac_pin.exceptions.DobacError` subclasses, which the command
line prints as one line (exit status 2).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .._validation import check_paths, check_writable
from ..exceptions import ConfigError, DobacError, shown
from ..model.loader import load_arm
from ..sim.result import SimulationResult
from ..viz.outputs import PLAYBACK, write_playback, write_run_outputs
from ..viz.report import write_report
from .arg_types import folder, names, positive_float


def _add_view_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--fps",
        type=positive_float("--fps"),
        default=30.0,
        help="frames per simulated second of the playback (default 30)",
    )
    p.add_argument(
        "--speed",
        type=positive_float("--speed", allow_inf=True),
        default=1.0,
        help="live playback speed: 1 = real time (default), 0.5 = half, inf = no waiting",
    )
    p.add_argument(
        "--zmq-url",
        metavar="URL",
        help="use the Meshcat server already running there (e.g. tcp://127.0.0.1:6000) "
        "instead of starting one",
    )


def add_play_parser(subparsers) -> argparse.ArgumentParser:
    """The ``play`` command: a saved result to an HTML file or a live browser tab."""
    p = subparsers.add_parser(
        "play",
        help="play a saved result in a browser (an offline HTML file, or live Meshcat)",
        description="Turn results (.npz) into one self-contained HTML file that plays them as "
        "a Meshcat animation, the meshes stored once and a list switching between the runs "
        "(default: RESULT.html beside a single result, playback.html beside the first of "
        "several), or replay one live with --meshcat (a server on 127.0.0.1 only, stopped "
        "at the end).",
    )
    p.add_argument(
        "result",
        type=Path,
        nargs="+",
        metavar="RESULT.npz",
        help="results written by simulate (several: runs of one arm, played in one page)",
    )
    how = p.add_mutually_exclusive_group()
    how.add_argument("--html", type=Path, metavar="FILE", help="write the playback to FILE")
    how.add_argument(
        "--meshcat",
        action="store_true",
        help="replay live in a browser tab (prints the URL; Ctrl-C stops)",
    )
    _add_view_options(p)
    p.add_argument(
        "--robot",
        help="the arm the run used, if the result does not say or it moved: "
        "a URDF file, a shipped arm or an example-robot-data name",
    )
    p.add_argument(
        "--lock",
        type=names,
        action="extend",
        default=None,
        help="JOINT,...: joints the run locked (repeatable)",
    )
    p.add_argument(
        "--package-dir",
        type=folder("mesh"),
        action="append",
        default=None,
        help="extra folder to resolve package:// mesh paths (repeatable)",
    )
    p.set_defaults(func=cmd_play)
    return p


def add_playback_options(parser: argparse.ArgumentParser) -> None:
    """``--html FILE``, ``--meshcat``, ``--zmq-url`` (and ``--fps``, ``--speed``) for simulate."""
    parser.add_argument(
        "--html",
        type=Path,
        metavar="FILE",
        help="write the playback HTML file, one page for every run (a folder: "
        "DIR/<run>.html for one run, DIR/playback.html for several)",
    )
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="watch the runs live in a browser tab (a server on 127.0.0.1 only)",
    )
    _add_view_options(parser)


# --------------------------------------------------------------------------- the arm


class ResultArmError(DobacError):
    """The arm a result was run on cannot be reloaded as it was (name unknown, nq differs)."""

    def __init__(self, source: str, reason: str) -> None:
        self.source = source
        self.reason = reason
        super().__init__(
            f"cannot play the result on {shown(source)}: {reason}; pass --robot (and "
            "--lock, --package-dir) as the run had them"
        )


def arm_meta(args) -> dict:
    """What a result needs to reload its arm later: store it in ``result.meta``."""
    source = str(args.robot)
    if Path(source).is_file():
        source = str(Path(source).resolve())
    return {
        "robot_source": source,
        "lock": list(getattr(args, "lock", None) or []),
        "package_dirs": [
            str(Path(d).resolve()) for d in (getattr(args, "package_dir", None) or [])
        ],
    }


def resolve_arm(result: SimulationResult, robot: str | None = None, lock=None, package_dirs=None):
    """The arm a result was run on: ``robot`` if given, else what its metadata records."""
    meta = result.meta or {}
    given = robot is not None
    source = robot or meta.get("robot_source") or meta.get("robot") or result.robot
    if not source:
        raise ResultArmError("", "the result does not name its arm")
    lock = meta.get("lock", []) if lock is None else lock
    package_dirs = meta.get("package_dirs", []) if package_dirs is None else package_dirs
    try:
        arm = load_arm(source, lock=tuple(lock), package_dirs=tuple(package_dirs))
    except DobacError as exc:
        if given:
            raise
        raise ResultArmError(source, f"it does not load ({exc})") from None
    nq = result.q.shape[1] if result.q.ndim == 2 else None
    if nq != arm.nq:
        raise ResultArmError(source, f"the arm has nq = {arm.nq}, the result nq = {nq}")
    return arm


# --------------------------------------------------------------------------- commands


def _load_result(path: Path) -> SimulationResult:
    if not path.is_file():
        raise ConfigError("RESULT", str(path), "is not a file (give a .npz written by simulate)")
    return SimulationResult.load(path)


def _mb(path: Path) -> str:
    return f"{path.stat().st_size / 1e6:.1f} MB"


def _run_names(paths: list[Path], results: list[SimulationResult]) -> list[str]:
    """Each result's name in the page: its controller, else its file's stem (the stem
    for every run when two controllers coincide)."""
    names = [r.controller or p.stem for p, r in zip(paths, results, strict=True)]
    if len(set(names)) < len(names):
        names = [p.stem for p in paths]
    if len(set(names)) < len(names):
        raise ConfigError("RESULT", " ".join(map(str, paths)), "names one run twice")
    return names


def cmd_play(args) -> int:
    live = bool(args.meshcat or args.zmq_url)
    if args.html is not None and args.zmq_url:
        raise ConfigError("--zmq-url", args.zmq_url, "is for live playback (--meshcat), not --html")
    if live and len(args.result) > 1:
        raise ConfigError(
            "RESULT", " ".join(map(str, args.result)), "is one result at a time with --meshcat"
        )
    results = [_load_result(p) for p in args.result]
    first = args.result[0]
    if args.html is not None:
        path = args.html
    elif len(results) == 1:
        path = first.with_suffix(".html")
    else:
        path = first.parent / PLAYBACK
    names = _run_names(args.result, results)
    if not live:
        check_writable("--html", path)
    arm = resolve_arm(results[0], args.robot, args.lock, args.package_dir)
    for p, r in zip(args.result[1:], results[1:], strict=True):
        if (r.robot or None) != (results[0].robot or None) or r.q.shape[1:] != (arm.nq,):
            raise ConfigError(
                "RESULT",
                str(p),
                f"is a run of {r.robot or 'another arm'}, {first} of {arm.name}: "
                "one page plays runs of one arm",
            )
    if not live:
        outputs = [("--html", path, "the playback")]
        if (path.parent / "report.html").is_file():  # play updates the folder's report
            outputs.append(("--html", path.parent / "report.html", "the folder's report.html"))
        inputs = [("RESULT", p, "a result") for p in args.result]
        check_paths(outputs, [*inputs, ("--robot", arm.urdf, "the arm's URDF")])
    from ..viz.animation import check_playback
    from ..viz.live import play

    for r in results:
        page = not live and r.dt > 0
        check_playback(arm, r.duration, args.fps, 1.0 / r.dt if page else None)
    if live:
        play(results[0], arm, speed=args.speed, zmq_url=args.zmq_url, fps=args.fps, wait=math.inf)
        print("playback done; the server is stopped (the tab keeps the last frame)")
        return 0
    out = write_playback(dict(zip(names, results, strict=True)), arm, path, args.fps)
    runs = f", {len(names)} runs: {', '.join(names)}" if len(names) > 1 else ""
    print(f"wrote {out} ({_mb(out)}{runs}; open it in any browser, offline)")
    if (out.parent / "report.html").is_file():  # the folder's report now links it too
        write_report(out.parent)
    return 0


class _NoLive:
    """What :func:`live_session` returns without --meshcat: draws nothing."""

    def monitor(self, reference=None):
        return None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def live_session(args, arm):
    """A :class:`dobac_pin.viz.live.LiveViewer` for ``simulate --meshcat`` (or ``--zmq-url``),
    else an object whose ``monitor(reference)`` is None (no drawing)."""
    if not (getattr(args, "meshcat", False) or getattr(args, "zmq_url", None)):
        return _NoLive()
    from ..viz.live import LiveViewer  # (meshcat's server: only for a live session)

    return LiveViewer(arm, zmq_url=args.zmq_url, speed=args.speed, fps=args.fps)


def check_simulate_outputs(args, arm, spec) -> None:
    """Before ``simulate`` runs anything: the ``--html`` page it will write can be
    written, and the playbacks fit the run's sample rate and the memory budget."""
    check_playback_files(
        getattr(args, "html", None), list(spec.controllers), arm, spec, getattr(args, "fps", 30.0)
    )


def check_playback_files(target, runs: list[str], arm, spec, fps: float = 30.0) -> None:
    """Before anything runs: the one playback page of ``runs`` that ``--html TARGET``
    names (:func:`dobac_pin.viz.playback.playback_path`) can be written, and a playback of
    a run of ``spec`` fits its sample rate and the memory budget (nothing without a
    target)."""
    if target is None:
        return
    from ..viz.animation import check_playback
    from ..viz.playback import playback_path

    check_writable("--html", playback_path(Path(target), runs))
    rate = 1.0 / (spec.law.dt * spec.record_every)  # [samples/s]
    check_playback(arm, spec.duration, fps, rate)


def write_outputs(
    args, arm, results: dict[str, SimulationResult], out_dir, metrics=None, figures=None
) -> Path | None:
    """A command's outputs in ``out_dir`` (whose results carry what ``play`` needs to
    reload the arm, :func:`arm_meta`), through
    :func:`~dobac_pin.viz.outputs.write_run_outputs`: ``metrics`` (if given), the
    ``figures``, the one playback page of every run (with --html) and
    ``out_dir/report.html``; the playback and the report said on stdout. Returns the
    playback page (None without --html)."""
    written = write_run_outputs(
        out_dir,
        results,
        arm,
        metrics=metrics,
        figures=figures,
        playback=getattr(args, "html", None),
        fps=getattr(args, "fps", 30.0),
    )
    if written.playback is not None:
        runs = ", ".join(written.played)
        print(f"wrote {written.playback} ({_mb(written.playback)}, playback of {runs})")
    print(f"wrote {written.report}")
    return written.playback


def after_simulate(args, arm, results: dict[str, SimulationResult], out_dir) -> Path | None:
    """The playback page (with --html) and ``out_dir/report.html`` of runs whose
    metrics are written (:func:`write_outputs` without metrics or figures)."""
    return write_outputs(args, arm, results, out_dir)

"""The cost of the sensor model and the model error per closed-loop tick, and the proof
that the default (ideal) path did not slow down: JSON on standard output.

    python benchmarks/sensors.py [--quick] [--json FILE] [--against TREE]

tick_us     us per closed-loop tick (controller, sensors, plant, log; the fused tick) of
            dobac, pd and oracle on the paper's 2-DOF arm and on UR5, under three
            conditions: ideal (no sensor model, the URDF's model), realistic
            (SensorConfig.realistic()) and realistic + a 20 % model error; the best of
            ``repeats`` rounds that run every case in turn, after a first round that
            compiles and fills the caches.
against     with ``--against TREE`` (another checkout of dobac_pin, e.g. main before the
            sensor model): the ideal tick of both trees, measured in fresh processes
            taking turns, round after round (the machine's speed drifts; turns share the
            drift), and the median ratio this tree / TREE per case.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
ARMS = ("two_link_planar", "ur5")
CONTROLLERS = ("dobac", "pd", "oracle")
CONDITIONS = ("ideal", "realistic", "realistic+error")


def run_case(arm_name: str, controller: str, condition: str):
    """A function that runs the case once and returns its us per tick."""
    import dobac_pin as dp
    from dobac_pin.studies import defaults_for
    from dobac_pin.studies.runner import build_run

    arm = dp.load_arm(arm_name)
    spec = dp.paper_simulation() if arm_name == "two_link_planar" else defaults_for(arm)
    extra = {}
    if condition != "ideal":
        from dobac_pin.model.perturb import NominalError
        from dobac_pin.plant.sensors import SensorConfig

        changes = {"sensor": SensorConfig.realistic()}
        if condition == "realistic+error":
            changes["model_error"] = NominalError(0.2)
        spec = spec.replace(**changes)
        extra = {"sensor": spec.sensor}

    def once(duration: float) -> float:
        plant, ctrl, reference = build_run(spec, controller, arm)
        start = time.perf_counter()
        result = dp.simulate(plant, ctrl, reference, duration, **extra)
        return (time.perf_counter() - start) / result.meta["ticks"] * 1e6

    return once


def measure(conditions, duration: float, repeats: int) -> dict:
    """The best us per tick of each case over ``repeats`` rounds that run every case in
    turn (the machine's load comes and goes: each case gets its quiet moments), after a
    first round that compiles and warms the caches."""
    cases = {
        f"{arm}/{c}/{cond}": run_case(arm, c, cond)
        for arm in ARMS
        for c in CONTROLLERS
        for cond in conditions
    }
    for once in cases.values():
        once(min(duration, 0.2))
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(repeats):
        for key, once in cases.items():
            best[key] = min(best[key], once(duration))
    return best


def in_tree(tree: Path, duration: float, repeats: int) -> dict:
    """The ideal ticks measured by a fresh process importing dobac_pin from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [
        sys.executable,
        str(HERE),
        "--ideal-only",
        "--duration",
        str(duration),
        "--repeats",
        str(repeats),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(proc.stdout)["tick_us"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="short runs, few repeats")
    p.add_argument("--json", type=Path, help="also write the JSON here")
    p.add_argument(
        "--against", type=Path, help="another dobac_pin tree to compare the ideal tick with"
    )
    p.add_argument("--rounds", type=int, default=5, help="turns of each tree with --against")
    p.add_argument("--ideal-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--duration", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--repeats", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    duration = args.duration or (0.5 if args.quick else 4.0)  # [s] simulated per run
    repeats = args.repeats or (1 if args.quick else 5)
    conditions = ("ideal",) if args.ideal_only else CONDITIONS
    out: dict = {
        "duration_s": duration,
        "repeats": repeats,
        "tick_us": measure(conditions, duration, repeats),
    }
    if args.against is not None:
        rounds = {"this": [], "against": []}
        for _ in range(max(1, args.rounds)):
            rounds["against"].append(in_tree(args.against.resolve(), duration, repeats))
            rounds["this"].append(in_tree(ROOT, duration, repeats))
        keys = rounds["this"][0]
        out["against"] = {
            "tree": str(args.against.resolve()),
            "rounds": len(rounds["this"]),
            "this_us": {k: statistics.median(r[k] for r in rounds["this"]) for k in keys},
            "against_us": {k: statistics.median(r[k] for r in rounds["against"]) for k in keys},
            "ratio": {
                k: statistics.median(
                    a[k] / b[k] for a, b in zip(rounds["this"], rounds["against"], strict=True)
                )
                for k in keys
            },
        }
    text = json.dumps(out, indent=2)
    if args.json is not None:
        args.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""DOBAC on arms the paper never saw: UR5, and Panda with its fingers locked.

Each arm is loaded from example-robot-data, given the library's defaults (the paper's
Sec. 4.1 gains with the input weight normalised by the arm's inertia, a generalised sine
reference inside the joint limits, friction and a disturbance torque scaled from the
arm's inertia and gravity, torques saturated at the URDF's effort limits) and run under
DOBAC (Controller 1) and `pd`. Gravity is unknown to both controllers, as the friction and
the disturbance are.
Prints Mz per joint over the second half of the run and the ratio DOBAC / pd, and writes
metrics.json and the .npz files into --out.

    python scenarios/any_arm.py --out out/any_arm
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import dobac_pin as dp
from dobac_pin.cli.scenario import parse_scenario_args, scenario_parser
from dobac_pin.io import write_json
from dobac_pin.studies import defaults_for

ARMS = {"ur5": (), "panda": ("panda_finger_joint1", "panda_finger_joint2")}
CONTROLLERS = ("dobac", "pd")


def run_arm(robot: str, lock: tuple[str, ...], duration: float, out: Path, progress: bool) -> dict:
    arm = dp.load_arm(robot, lock=lock)  # 1. the arm, reduced if joints are locked
    spec = defaults_for(arm).replace(  # 2. defaults derived from the model, among them
        duration=duration,
        window=None,
        controllers=CONTROLLERS,  # a sine inside the limits
    )
    runs = dp.run(spec, arm=arm, out_dir=out, prefix=f"{robot}_", progress=progress).records
    return {"robot": robot, "locked": list(lock), "joints": arm.joint_names, "runs": runs}


def main(argv: list[str] | None = None) -> int:
    parser = scenario_parser(__doc__, "out/any_arm", 20.0, html=False)
    args = parse_scenario_args(parser, argv)

    report = {}
    for robot, lock in ARMS.items():
        report[robot] = rec = run_arm(robot, lock, args.duration, args.out, not args.quiet)
        d, p = (np.array(rec["runs"][c]["Mz"]) for c in CONTROLLERS)
        print(f"\n{robot}: Mz over the last {args.duration / 2:g} s [rad]")
        print(f"{'joint':<22}{'dobac':>12}{'pd':>12}{'dobac/pd':>10}")
        for j, name in enumerate(rec["joints"]):
            print(f"{name:<22}{d[j]:>12.4g}{p[j]:>12.4g}{d[j] / p[j]:>10.3f}")
        rec["ratio"] = (d / p).tolist()
        sat = max(r["saturated_fraction"] for r in rec["runs"].values())
        print(f"worst ratio {max(rec['ratio']):.3f}; saturated ticks {sat:.2%}")
    write_json(
        args.out / "metrics.json",
        {"scenario": "any_arm", "window_s": args.duration / 2, "arms": report},
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A circle drawn by the tool: a task-space reference through pink, tracked by DOBAC.

The tool frame of two arms is asked to draw a circle of 0.1 m radius in the horizontal
plane through its home position (``--reference circle --radius 0.1``): UR5 (6 joints,
the tool's orientation held), from a bent-elbow home pose (UR5's own home, every joint
at zero, stretches the arm straight: a singular pose, from which the circle is refused
as too fast for the wrist), and Panda (7 joints, its fingers locked: the redundancy is
resolved by pink's posture task towards home). The joint reference comes from
differential IK on the nominal model (:class:`dobac_pin.reference.TaskSpace`); each arm
runs under DOBAC (Controller 1) with the library's defaults otherwise.

From the logged joint angles, by Pinocchio's forward kinematics, the scenario measures
the circle the tool actually drew over the second half of the run: its mean radius,
the RMS and largest radial errors and the largest distance out of the plane; and the
same of the reference itself (the IK's own error). Writes metrics.json into --out.

    python scenarios/task_space_circle.py --out out/task_space_circle
"""

from __future__ import annotations

import sys

import numpy as np

import dobac_pin as dp
from dobac_pin.cli.scenario import parse_scenario_args, scenario_parser
from dobac_pin.io import write_json
from dobac_pin.reference.paths import PLANES
from dobac_pin.reference.task_space import frame_positions, home_position
from dobac_pin.studies import ReferenceSpec, defaults_for

RADIUS = 0.1  # [m]
PLANE = "xy"
# arm: (locked joints, home pose or None for the model's own)
ARMS = {
    "ur5": ((), (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)),
    "panda": (("panda_finger_joint1", "panda_finger_joint2"), None),
}


def circle_errors(positions: np.ndarray, start: np.ndarray) -> dict:
    """The circle drawn by ``positions`` (n, 3) [m] against the asked one through
    ``start``: mean radius, RMS and largest radial error, largest out-of-plane error."""
    a, b = PLANES[PLANE]
    normal = 3 - a - b
    centre = start.copy()
    centre[a] -= RADIUS
    radius = np.hypot(positions[:, a] - centre[a], positions[:, b] - centre[b])
    return {
        "mean_radius_m": float(radius.mean()),
        "radial_rms_m": float(np.sqrt(np.mean((radius - RADIUS) ** 2))),
        "radial_max_m": float(np.abs(radius - RADIUS).max()),
        "out_of_plane_max_m": float(np.abs(positions[:, normal] - start[normal]).max()),
    }


def run_arm(robot: str, lock, q_home, duration: float, out, progress: bool) -> dict:
    arm = dp.load_arm(robot, lock=lock, q_home=q_home)
    reference = ReferenceSpec("circle", {"radius": RADIUS, "plane": PLANE})
    spec = defaults_for(arm).replace(
        duration=duration, window=None, controllers=("dobac",), reference=reference
    )
    outcome = dp.run(spec, arm=arm, out_dir=out, prefix=f"{robot}_circle_", progress=progress)
    result = outcome.results["dobac"]
    start = home_position(arm)
    late = result.t >= duration / 2
    drawn = frame_positions(arm, result.q[late])
    asked = frame_positions(arm, result.q_ref[late])
    return {
        "robot": robot,
        "frame": arm.tool_frame,
        "joints": arm.nv,
        "drawn": circle_errors(drawn, start),
        "reference": circle_errors(asked, start),
        "Mz_rad": outcome.records["dobac"]["Mz"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = scenario_parser(__doc__, "out/task_space_circle", 12.0, html=False)
    args = parse_scenario_args(parser, argv)
    report = {}
    print(
        f"a circle of {RADIUS} m in the {PLANE} plane, measured over the last "
        f"{args.duration / 2:g} s by forward kinematics of the logged angles"
    )
    print(
        f"{'arm':<8}{'path of':<10}{'radius [m]':>12}{'radial RMS [m]':>16}"
        f"{'radial max [m]':>16}{'out of plane [m]':>18}"
    )
    for robot, (lock, q_home) in ARMS.items():
        report[robot] = rec = run_arm(robot, lock, q_home, args.duration, args.out, not args.quiet)
        for what in ("drawn", "reference"):
            e = rec[what]
            print(
                f"{robot:<8}{what:<10}{e['mean_radius_m']:>12.6f}{e['radial_rms_m']:>16.3e}"
                f"{e['radial_max_m']:>16.3e}{e['out_of_plane_max_m']:>18.3e}"
            )
    write_json(args.out / "metrics.json", {"scenario": "task_space_circle", "arms": report})
    return 0


if __name__ == "__main__":
    sys.exit(main())

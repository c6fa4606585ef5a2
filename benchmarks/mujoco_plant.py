"""The MuJoCo plant against the Pinocchio plant: the cost per tick, and the Mz both give.

    python benchmarks/mujoco_plant.py [--quick] [--json FILE] [--no-agreement]

Prints JSON:
  plant_step_us   one control period of the plant alone (load the state, advance it under
                  a held torque), UR5 with its default unknowns at 0.5 ms: Pinocchio's RK4
                  stepper, MuJoCo with RK4, implicitfast and Euler (median of interleaved
                  rounds; ``ratio``: each over Pinocchio's RK4);
  tick_us         a whole closed-loop tick of DOBAC on UR5 (controller, plant, log), as
                  dt / real-time factor: Pinocchio's fused compiled tick, Pinocchio's
                  stepper tick (fused=False, the tick a MuJoCo plant runs in), MuJoCo with
                  RK4 and implicitfast (median of runs; ``ratio`` over the fused tick);
  agreement       Mz per joint [rad] on each engine, and each MuJoCo run's largest
                  relative difference to Pinocchio's: the paper's simulation (40 s, last
                  20 s; Controllers 1 and 2, pd, oracle) and UR5 and Panda under DOBAC with
                  their defaults (20 s); with --quick, 4 s and 2 s;
  machine         CPU, cores, the versions (MuJoCo's too).
The first calls (numba compilation, caches) are not timed.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import emit, interleaved_us, machine  # noqa: E402 - the suite's timing, machine, output

import dobac_pin as dp  # noqa: E402
from dobac_pin.plant.mujoco_plant import MujocoPlant  # noqa: E402
from dobac_pin.studies import defaults_for, run  # noqa: E402

DT = 5e-4  # [s]
ENGINES = {
    "pinocchio": {},
    "mujoco_rk4": {"engine": "mujoco"},
    "mujoco_implicitfast": {"engine": "mujoco", "mujoco_integrator": "implicitfast"},
}
ARMS = {"ur5": (), "panda": ("panda_finger_joint1", "panda_finger_joint2")}


def ur5():
    arm = dp.load_arm("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return arm, defaults_for(arm)


def plant_steps(calls: int) -> dict:
    """us per control period of each plant alone, UR5 (see the module's docstring)."""
    arm, settings = ur5()
    s0 = settings.build_reference(arm).sample(0.7)
    q, v = arm.configuration(s0.s), s0.s_dot
    tau = dp.Plant(arm, settings.plant).inverse_dynamics(0.7, q, v, s0.s_ddot)
    steppers = {"pinocchio_rk4": dp.Plant(arm, settings.plant).stepper(DT)}
    for integrator in ("RK4", "implicitfast", "Euler"):
        plant = MujocoPlant(arm, settings.plant, integrator)
        steppers[f"mujoco_{integrator.lower()}"] = plant.stepper(DT)

    def period(stepper):
        def call():
            stepper.load(q, v)
            stepper.advance(0.7, tau)

        return call

    samples = interleaved_us([period(s) for s in steppers.values()], calls)
    us = dict(zip(steppers, np.median(samples, axis=0).tolist(), strict=True))
    ratio = {k: float(np.median(samples[:, i] / samples[:, 0])) for i, k in enumerate(steppers)}
    return {"us": us, "ratio": ratio}


def ticks(duration: float, repeats: int) -> dict:
    """us per closed-loop tick of DOBAC on UR5, by plant (see the module's docstring)."""
    arm, settings = ur5()
    reference = settings.build_reference(arm)
    runs = {
        "pinocchio_fused": (dp.Plant, {}, True),
        "pinocchio_stepper": (dp.Plant, {}, False),
        "mujoco_rk4": (MujocoPlant, {}, True),
        "mujoco_implicitfast": (MujocoPlant, {"integrator": "implicitfast"}, True),
    }
    rates: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(repeats):  # interleaved: a drifting machine slows every kind alike
        for name, (cls, kwargs, fused) in runs.items():
            plant = cls(arm, settings.plant, **kwargs)
            ctrl = dp.make_controller(
                "dobac", arm, settings.law, reference, duration, plant=plant, gains=settings.gains
            )
            dp.simulate(plant, ctrl, reference, 0.01, fused=fused)  # compile, warm up
            t0 = time.perf_counter()
            dp.simulate(plant, ctrl, reference, duration, fused=fused)
            rates[name].append((time.perf_counter() - t0) / round(duration / DT) * 1e6)
    us = {k: float(np.median(v)) for k, v in rates.items()}
    return {
        "us": us,
        "ratio": {k: v / us["pinocchio_fused"] for k, v in us.items()},
        "duration_s": duration,
    }


def compare(spec, arm) -> dict:
    """Mz per controller on each engine, and each MuJoCo run's largest relative
    difference to the Pinocchio plant's."""
    mz = {}
    for engine, changes in ENGINES.items():
        outcome = run(spec.replace(**changes), arm=arm, workers=1)
        mz[engine] = {name: record["Mz"] for name, record in outcome.records.items()}
    out = {
        "duration_s": spec.duration,
        "window_s": spec.metric_window,
        "Mz": mz,
        "max_relative_difference": {},
    }
    for engine in list(ENGINES)[1:]:
        out["max_relative_difference"][engine] = {
            name: float(np.max(np.abs(np.divide(mz[engine][name], mz["pinocchio"][name]) - 1)))
            for name in spec.controllers
        }
    return out


def agreement(quick: bool) -> dict:
    paper = dp.paper_simulation()
    if quick:
        paper = paper.with_duration(4.0)
    out = {"paper_simulation": compare(paper, paper.load_arm())}
    for name, lock in ARMS.items():
        arm = dp.load_arm(name, lock=lock)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            spec = defaults_for(arm).replace(controllers=("dobac",))
        out[name] = compare(spec.with_duration(2.0 if quick else 20.0), arm)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls, short runs")
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    parser.add_argument("--no-agreement", action="store_true", help="the costs only")
    args = parser.parse_args(argv)
    out = {
        "machine": {**machine(), "mujoco": mujoco.__version__},
        "quick": args.quick,
        "plant_step_us": plant_steps(200 if args.quick else 3000),
        "tick_us": ticks(0.2 if args.quick else 5.0, 1 if args.quick else 3),
    }
    if not args.no_agreement:
        out["agreement"] = agreement(args.quick)
    return emit(out, args.json)


if __name__ == "__main__":
    sys.exit(main())

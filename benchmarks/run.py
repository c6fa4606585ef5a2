"""Speed benchmarks of dobac_pin: one run, one table, optional JSON.

    python benchmarks/run.py [--quick] [--json FILE]

Measures, in the same process and run:
  controller_step_us  median cost of one Controller 1 step (measured state -> torque,
                      with the observer, estimator, critic and actor updates), per arm;
  reference_us        the median of one pin.aba and one pin.computeMinverse call on the
                      same arm, so every controller figure is also a ratio
                      (ratio_to_aba: the median of step / aba over rounds that time
                      the step and the calls in turn);
  rtf                 real-time factor (simulated s per wall s) of a closed-loop run with
                      RK4 at 0.5 ms, per arm (median of 3 runs), and of the paper
                      simulation (2-DOF, 40 s, Controller 1);
  tick_us             the whole cost of one closed-loop tick (controller, plant, log) of
                      every registered controller on the paper's 2-DOF arm;
  step_over_aba       {arm: {controller: ratio}} on UR5 and Panda: every registered
                      controller's step (crba, its model terms, its kernel) along its own
                      closed-loop run, over one pin.aba at the same states, each the
                      fastest of ~0.1 ms chunks of the replayed run (step_us holds both
                      costs; benchmarks/controllers.py's step_over_aba), with
                      step_targets, the ratio each controller is held to (1.0, or 2.0
                      for those that need the nominal model's terms beyond M); the step
                      is timed as a run makes it (the compiled loop where runs take
                      it), the yardstick pin.aba from Python; step_over_aba_in_loop
                      the same over one aba as the compiled loop calls it (from C++);
  tick_over_pinocchio the paper run's closed-loop tick (Controller 1) over the Pinocchio
                      calls it makes (one crba, four aba), timed in the same rounds:
                      ``ratio`` against the calls made from Python (pin.crba,
                      pin.aba), ``ratio_in_loop`` against the same calls made from
                      C++ as the compiled loop makes them (``path`` "compiled");
  reference_sample_us one reference.sample(t) (the paper's ramped sine, a minimum-jerk
                      move): what a user's own control loop adds per tick;
  scaling             controller and simulation step against the number of joints (a
                      serial chain of 1 to 30 revolute joints built as URDF, and the
                      29-joint Unitree G1 with its base locked) and against the number
                      of RBF nodes (10 to 200);
  batch               throughput of batched rollouts of the paper simulation (1, 16, 256
                      and 1024 runs differing in disturbance amplitude), as simulated
                      run-seconds per wall second, and the time 1024 runs of 40 s take
                      at that rate;
  targets             each speed target of the project (step / aba <= 2 on UR5 and Panda,
                      paper RTF >= 50, 1024 x 40 s batched in <= 300 s, the paper
                      run's tick over its Pinocchio calls <= 1.5, and every
                      controller's step_over_aba against its step_targets entry) with
                      its measured value, ratio and whether it is met;
  machine             CPU model, core count, numpy / pin / numba versions.
Medians over interleaved rounds; the first calls (numba compile, caches) are not timed.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import replace
from itertools import pairwise
from pathlib import Path

import numpy as np
import pinocchio as pin

import dobac_pin as dp
from dobac_pin.model import load_arm
from dobac_pin.reference import ReferenceSample
from dobac_pin.sim import native, simulate_batch
from dobac_pin.studies import defaults_for

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import emit, interleaved_us, machine  # noqa: E402  (benchmarks/common.py)
from controllers import step_over_aba  # noqa: E402  (every controller's step over aba)

# The step / aba each controller is held to (issue 22): 1.0, or 2.0 for the controllers
# that need the nominal model's terms beyond M (computed once per tick).
STEP_TARGETS = {
    "pd": 1.0,
    "dob": 1.0,
    "controller1": 1.0,
    "controller2": 1.0,
    "adrc": 1.0,
    "ctc": 2.0,
    "mob": 2.0,
    "dobac_model": 2.0,
}
TICK_TARGET = 1.5  # the paper run's closed-loop tick over its Pinocchio calls, at most

ARMS = {
    "single_link": (),
    "two_link_planar": (),
    "ur5": (),
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
}


def chain_urdf(n: int) -> str:
    """A serial chain of n revolute joints (alternating axes), 0.2 m links of 1 kg."""
    links = ['<link name="l0"/>']
    joints = []
    for i in range(1, n + 1):
        axis = "0 0 1" if i % 2 else "0 1 0"
        links.append(
            f'<link name="l{i}"><inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>'
            '<inertia ixx="0.001" iyy="0.004" izz="0.004" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>"
        )
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="{0.2 if i > 1 else 0} 0 0"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="1000" velocity="10"/></joint>'
        )
    return f'<robot name="chain{n}">{"".join(links)}{"".join(joints)}</robot>'


def controller_and_plant(arm, settings=None, n_nodes=None):
    settings = settings or defaults_for(arm)
    cfg = settings.gains["controller1"]
    if n_nodes is not None:
        cfg = cfg.replace(
            actor_rbf=cfg.actor_rbf.__class__(n_nodes, 1.0, "random"),
            critic_rbf=cfg.critic_rbf.__class__(n_nodes, 1.0, "diagonal"),
        )
    reference = settings.build_reference(arm)
    plant = dp.Plant(arm, settings.plant)
    ctrl = dp.make_controller("dobac", arm, settings.law, reference, 10.0, plant=plant, gains=cfg)
    return ctrl, plant, reference


def step_costs(arm, calls, n_nodes=None):
    """(controller step, pin.aba, pin.computeMinverse, one plant RK4 step) in us, and the
    median over rounds of step / aba."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ctrl, plant, reference = controller_and_plant(arm, n_nodes=n_nodes)
    rng = np.random.default_rng(0)
    s0 = reference.sample(0.7)
    q = arm.configuration(s0.s + 0.01 * rng.normal(size=arm.nv))
    v = s0.s_dot + 0.01 * rng.normal(size=arm.nv)
    ctrl.reset(0.0, q, v)
    ref = ReferenceSample(s0.s.copy(), s0.s_dot.copy(), s0.s_ddot.copy())
    tau = ctrl.compute(0.7, q, v, ref)
    m, d = plant.model, plant.data
    stepper = plant.stepper(5e-4)

    def rk4_step():
        stepper.load(q, v)
        stepper.advance(0.7, tau)

    samples = interleaved_us(
        [
            lambda: ctrl.compute(0.7, q, v, ref),
            lambda: pin.aba(m, d, q, v, tau),
            lambda: pin.computeMinverse(m, d, q),
            rk4_step,
        ],
        calls,
    )
    step, aba, minv, rk4 = np.median(samples, axis=0)
    return step, aba, minv, rk4, float(np.median(samples[:, 0] / samples[:, 1]))


def timed_rtf(plant, ctrl, reference, duration: float, repeats: int) -> float:
    """Median real-time factor of ``repeats`` closed-loop runs (after a warm-up run)."""
    dp.simulate(plant, ctrl, reference, 0.01)  # compile and warm up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        dp.simulate(plant, ctrl, reference, duration)
        rates.append(duration / (time.perf_counter() - t0))
    return float(np.median(rates))


def rtf(arm, duration: float, repeats: int) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ctrl, plant, reference = controller_and_plant(arm)
    return timed_rtf(plant, ctrl, reference, duration, repeats)


def paper_rtf(duration: float, repeats: int, controller: str = "controller1") -> float:
    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    ctrl = dp.make_controller(
        controller, arm, study.law, study.reference, duration, plant=plant, gains=study.gains
    )
    return timed_rtf(plant, ctrl, study.reference, duration, repeats)


def tick_over_pinocchio(duration: float, rounds: int) -> dict:
    """The paper run's closed-loop tick (Controller 1, the whole loop: controller, plant,
    log) against the Pinocchio calls a tick makes, one crba on the nominal model and four
    aba on the true one, at a state of the run: their costs [us] and ratio.

    Each is the fastest 1 % of a run (the loop's progress reports time them: ~40 ticks,
    a fraction of a millisecond) over ``rounds`` runs, and of as many chunks of as many
    Pinocchio calls: the chunks nothing interrupted, on a machine other jobs share."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    ctrl = dp.make_controller(
        "controller1", arm, study.law, study.reference, duration, plant=plant, gains=study.gains
    )
    result = dp.simulate(plant, ctrl, study.reference, duration)  # compile, warm up
    n = result.meta["ticks"]
    k = n // 2
    q, v, tau = result.q[k].copy(), result.v[k].copy(), result.tau[k].copy()
    model, data, pm, pdata = ctrl.model, ctrl.data, plant.model, plant.model.createData()
    crba, aba, clock = pin.crba, pin.aba, time.perf_counter
    reports: list[tuple[int, float]] = []
    best_tick = best_calls = np.inf
    for _ in range(rounds):
        reports.clear()
        dp.simulate(
            plant,
            ctrl,
            study.reference,
            duration,
            progress=lambda d, _: reports.append((d, clock())),
        )
        for (d0, t0), (d1, t1) in pairwise(reports):
            best_tick = min(best_tick, (t1 - t0) / (d1 - d0))
        chunk = max(1, n // 100)
        for _ in range(100):
            t0 = clock()
            for _ in range(chunk):
                crba(model, data, q)
                aba(pm, pdata, q, v, tau)
                aba(pm, pdata, q, v, tau)
                aba(pm, pdata, q, v, tau)
                aba(pm, pdata, q, v, tau)
            best_calls = min(best_calls, (clock() - t0) / chunk)
    out = {
        "path": "python",
        "tick_us": 1e6 * best_tick,
        "pinocchio_us": 1e6 * best_calls,
        "pinocchio_calls": "crba + 4 aba",
        "ratio": best_tick / best_calls,
    }
    loop = calls_in_loop(ctrl, plant, q, v, tau)
    if loop is not None:  # the same calls as the compiled loop makes them, from C++
        best = np.inf
        for _ in range(rounds * 100):
            t0 = clock()
            loop.pinocchio_calls(chunk)
            best = min(best, (clock() - t0) / chunk)
        out.update(
            path="compiled",
            pinocchio_in_loop_us=1e6 * best,
            ratio_in_loop=best_tick / best,
        )
    return out


def calls_in_loop(ctrl, plant, q, v, tau):
    """A compiled loop of ``ctrl`` on ``plant`` with its buffer at the state (q, v) under
    tau, to time a tick's Pinocchio calls as the loop makes them; None where a run takes
    the Python tick."""
    stepper = plant.stepper(ctrl.dt)
    loop = native.replay_loop(ctrl, stepper, np.zeros((1, 3, ctrl.nv)))
    stepper.B[0], stepper.B[1], stepper.B[2], stepper.B[3], stepper.B[7] = q, v, q, v, tau
    return loop


def tick_costs(duration: float, repeats: int) -> dict:
    """us per closed-loop tick (controller, plant, log) of each controller, 2-DOF arm."""
    dt = dp.paper_simulation().law.dt
    return {name: 1e6 * dt / paper_rtf(duration, repeats, name) for name in dp.CONTROLLERS}


def reference_costs(calls: int) -> dict:
    """One reference.sample(t), what a user's own loop pays per tick besides the step."""
    sine = dp.paper_simulation().reference
    jerk = dp.MinimumJerk(waypoints=((0.0, 0.0), (0.5, -0.5), (1.0, 0.2)), segment_time=1.0)
    samples = interleaved_us([lambda: sine.sample(0.7), lambda: jerk.sample(0.7)], calls)
    return dict(
        zip(("ramped_sine", "minimum_jerk"), np.median(samples, axis=0).tolist(), strict=True)
    )


def batch_throughput(n_runs: int, duration: float) -> dict:
    study = dp.paper_simulation()
    arm = study.load_arm()
    scales = np.random.default_rng(0).uniform(0.5, 2.0, n_runs)
    plants = [
        dp.Plant(arm, replace(study.plant, disturbance=study.plant.disturbance.scaled(x)))
        for x in scales
    ]
    controllers = [
        dp.make_controller(
            "controller1", arm, study.law, study.reference, duration, gains=study.gains
        )
        for _ in plants
    ]
    simulate_batch(plants[:1], controllers[:1], study.reference, 0.01)  # compile, warm up
    t0 = time.perf_counter()
    simulate_batch(plants, controllers, study.reference, duration, record_every=20)
    wall = time.perf_counter() - t0
    rate = n_runs * duration / wall
    return {
        "runs": n_runs,
        "duration_s": duration,
        "wall_s": wall,
        "run_seconds_per_s": rate,
        "projected_1024x40s_s": 1024 * 40.0 / rate,
    }


def targets(out: dict) -> dict:
    """The speed targets of the project, each with its measured value and the ratio
    value / target (a ceiling is met at a ratio <= 1, a floor at >= 1)."""
    rows = {
        "ur5_step_over_aba": (out["ratio_to_aba"]["ur5"], 2.0, "max"),
        "panda_step_over_aba": (out["ratio_to_aba"]["panda"], 2.0, "max"),
        "paper_simulation_rtf": (out["rtf"]["paper_simulation"], 50.0, "min"),
        "batch_1024x40s_wall_s": (out["batch"][-1]["projected_1024x40s_s"], 300.0, "max"),
        "paper_tick_over_pinocchio": (out["tick_over_pinocchio"]["ratio"], TICK_TARGET, "max"),
    }
    tick = out["tick_over_pinocchio"]
    if "ratio_in_loop" in tick:  # the same target against the calls as the loop makes them
        rows["paper_tick_over_pinocchio_in_loop"] = (tick["ratio_in_loop"], TICK_TARGET, "max")
    for arm, ratios in out["step_over_aba"].items():  # every controller held to a ratio
        for name, target in STEP_TARGETS.items():
            rows[f"{arm}_{name}_step_over_aba"] = (ratios[name], target, "max")
    for arm, ratios in out["step_over_aba_in_loop"].items():
        for name, target in STEP_TARGETS.items():
            if name in ratios:
                rows[f"{arm}_{name}_step_over_aba_in_loop"] = (ratios[name], target, "max")
    return {
        name: {
            "value": v,
            "target": t,
            "kind": kind,
            "ratio": v / t,
            "met": v <= t if kind == "max" else v >= t,
        }
        for name, (v, t, kind) in rows.items()
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="fewer calls, short runs (a smoke test)"
    )
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    calls = 200 if args.quick else 3000
    duration = 0.5 if args.quick else 10.0
    repeats = 1 if args.quick else 3
    out: dict = {
        "machine": machine(),
        "quick": args.quick,
        "controller_step_us": {},
        "reference_us": {},
        "plant_step_us": {},
        "ratio_to_aba": {},
        "rtf": {},
        "scaling": {"joints": [], "robots": [], "rbf_nodes": []},
        "batch": [],
    }
    for name, lock in ARMS.items():
        arm = load_arm(name, lock=lock)
        step, aba, minv, rk4, ratio = step_costs(arm, calls)
        out["controller_step_us"][name] = step
        out["reference_us"][name] = {"aba": aba, "computeMinverse": minv}
        out["plant_step_us"][name] = rk4
        out["ratio_to_aba"][name] = ratio  # median of the rounds' ratios
        out["rtf"][name] = rtf(arm, duration, repeats)
    out["rtf"]["paper_simulation"] = paper_rtf(duration if args.quick else 40.0, repeats)
    out["tick_us"] = tick_costs(duration, repeats)
    out["tick_over_pinocchio"] = tick_over_pinocchio(duration, 3 if args.quick else 9)
    out["step_targets"] = STEP_TARGETS
    out["step_over_aba"], out["step_over_aba_in_loop"], out["step_us"] = {}, {}, {}
    for name in ("ur5", "panda"):
        arm = load_arm(name, lock=ARMS[name])
        steps = step_over_aba(arm, 0.1 if args.quick else 1.0, 2 if args.quick else 5)
        out["step_over_aba"][name] = {c: row["ratio"] for c, row in steps.items()}
        out["step_over_aba_in_loop"][name] = {
            c: row["ratio_in_loop"] for c, row in steps.items() if "ratio_in_loop" in row
        }
        out["step_us"][name] = steps
    out["reference_sample_us"] = reference_costs(calls)
    for n in (1, 2, 6, 12) if args.quick else (1, 2, 4, 7, 12, 20, 30):
        arm = load_arm(chain_urdf(n), name=f"chain{n}")
        step, aba, _, rk4, _ = step_costs(arm, calls // 2)
        out["scaling"]["joints"].append(
            {"nv": n, "controller_step_us": step, "aba_us": aba, "plant_step_us": rk4}
        )
    # A real tree of 29 joints: Unitree G1 with its floating base locked.
    arm = load_arm("g1", lock=("root_joint",))
    step, aba, _, rk4, _ = step_costs(arm, calls // 2)
    out["scaling"]["robots"] = [
        {
            "robot": "g1 (root_joint locked)",
            "nv": arm.nv,
            "controller_step_us": step,
            "aba_us": aba,
            "plant_step_us": rk4,
        }
    ]
    arm = load_arm("ur5")
    for nodes in (10, 50) if args.quick else (10, 25, 50, 100, 200):
        step, aba, _, _, _ = step_costs(arm, calls // 2, n_nodes=nodes)
        out["scaling"]["rbf_nodes"].append(
            {"nodes": nodes, "controller_step_us": step, "aba_us": aba}
        )

    for n_runs in (1, 16, 256, 1024):
        out["batch"].append(batch_throughput(n_runs, 0.05 if args.quick else 1.0))
    out["targets"] = targets(out)

    print(
        f"{'arm':<18}{'step [us]':>11}{'aba [us]':>10}{'Minv [us]':>11}{'step/aba':>10}"
        f"{'RK4 [us]':>10}{'RTF':>8}"
    )
    for name in ARMS:
        r = out["reference_us"][name]
        print(
            f"{name:<18}{out['controller_step_us'][name]:>11.2f}{r['aba']:>10.2f}"
            f"{r['computeMinverse']:>11.2f}{out['ratio_to_aba'][name]:>10.2f}"
            f"{out['plant_step_us'][name]:>10.2f}{out['rtf'][name]:>8.1f}"
        )
    paper = out["rtf"]["paper_simulation"]
    print(f"paper simulation (2-DOF, RK4 at 0.5 ms, Controller 1): RTF {paper:.1f}")
    print(
        "one closed-loop tick, 2-DOF arm: "
        + ", ".join(f"{k} {v:.2f} us" for k, v in out["tick_us"].items())
    )
    tp = out["tick_over_pinocchio"]
    print(
        f"paper tick {tp['tick_us']:.2f} us over its Pinocchio calls (crba + 4 aba) "
        f"{tp['pinocchio_us']:.2f} us: {tp['ratio']:.2f} (target {TICK_TARGET:g})"
    )
    for name, ratios in out["step_over_aba"].items():
        print(
            f"step / aba, {name}: "
            + ", ".join(
                f"{c} {r:.2f}{'' if r <= STEP_TARGETS.get(c, np.inf) else ' (over)'}"
                for c, r in ratios.items()
            )
        )
    print(
        "reference.sample(t): "
        + ", ".join(f"{k} {v:.2f} us" for k, v in out["reference_sample_us"].items())
    )
    print(
        "joints: "
        + ", ".join(
            f"{r['nv']}: {r['controller_step_us']:.1f}/{r['plant_step_us']:.1f} us"
            for r in out["scaling"]["joints"]
        )
    )
    for r in out["scaling"]["robots"]:
        print(
            f"{r['robot']}, {r['nv']} joints: step {r['controller_step_us']:.1f} us, "
            f"RK4 {r['plant_step_us']:.1f} us"
        )
    print(
        "RBF nodes (ur5): "
        + ", ".join(
            f"{r['nodes']}: {r['controller_step_us']:.1f} us" for r in out["scaling"]["rbf_nodes"]
        )
    )
    print(
        "batch (paper simulation): "
        + ", ".join(f"{b['runs']} runs: {b['run_seconds_per_s']:.0f} run-s/s" for b in out["batch"])
        + f"; 1024 x 40 s projected {out['batch'][-1]['projected_1024x40s_s']:.0f} s"
    )
    print(
        "targets: "
        + ", ".join(
            f"{k} {r['value']:.3g} ({'<=' if r['kind'] == 'max' else '>='} {r['target']:g}: "
            f"{'met' if r['met'] else 'MISSED'})"
            for k, r in out["targets"].items()
        )
    )
    return emit(out, args.json)


if __name__ == "__main__":
    sys.exit(main())

"""Learning that lasts: long episode series and transfers, JSON on standard output.

    python benchmarks/learning_drift.py [--robots two_link_planar,ur5]
        [--controllers dobac_eso,controller1] [--episodes 50] [--duration 5]
        [--config ROBOT=tuned.toml ...] [--gain NAME.GAIN=NUMBER ...] [--no-transfer]
        [--json out.json] [--quick]

For each robot and controller, under realistic sensing (``SensorConfig.realistic()``, the
tuning's rule) on the robot's specification (``spec_for``: the paper's Sec. 4.1 on
two_link_planar, the model's defaults elsewhere; ``--config ROBOT=FILE`` applies a
``tuned.toml``'s gains, ``--gain`` sets one): ``--episodes`` episodes of ``--duration`` s,
each from what the last learned (indices over the second half of each). Printed per
series: the curve of the worst joint's Mz [rad], the best episode, ``final_over_best``
(the requirement: at most 1.1) and ``worst_over_best`` (the largest of any episode after
the best), the actor's weight norm, the compound estimate's relative error and the actor's
share per episode.

With the transfers (the default), the state after 5 episodes is run on two other
references, each for one episode, from the trained state and from zero: ``inside`` (the
amplitude and rate scaled by 0.6: inside the box the training normalised into) and
``beyond`` (by 1.5: beyond it); ``trained_over_zero`` is the ratio of their Mz.
``--quick``: 3 episodes of 1 s, one controller, no transfer. ``--sensing``: instead, the
paper's arm under ideal sensing, realistic sensing without its one-tick delay, and
realistic sensing, 5 s runs at the defaults: the worst joint's Mz and the compound
estimate's relative error of the oracle, ``adrc`` and ``dobac_eso`` (episodes 1 to 5).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings
from pathlib import Path

from common import emit, machine

import dobac_pin as dp
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.studies.defaults import spec_for
from dobac_pin.studies.episodes import run_episodes, transfer
from dobac_pin.studies.runner import build_run
from dobac_pin.studies.toml import apply_toml, load_toml

LOCKS = {"panda": ("panda_finger_joint1", "panda_finger_joint2")}
TRANSFERS = {"inside": 0.6, "beyond": 1.5}  # the test reference's amplitude and rate, scaled
TRAIN_EPISODES = 5


def scaled(reference, factor: float):
    """A ramped sine (the specifications' references) with its amplitude and its rate
    scaled by factor."""
    amplitude = tuple(a * factor for a in reference.amplitude)
    omega = tuple(w * factor for w in reference.omega)
    return dataclasses.replace(reference, amplitude=amplitude, omega=omega)


def series(spec, arm, name: str, episodes: int) -> tuple[dict, object]:
    plant, controller, reference = build_run(spec, name, arm)
    start = time.perf_counter()
    done = run_episodes(
        plant,
        controller,
        reference,
        spec.duration,
        episodes,
        window=spec.metric_window,
        max_velocity=spec.max_velocity,
        sensor=spec.sensor,
    )
    curve = [r.get("Mz_max", float("nan")) for r in done.records]
    best = min(range(len(curve)), key=curve.__getitem__)
    after = curve[best:]
    return {
        "Mz_max": curve,
        "best_episode": best + 1,
        "best": curve[best],
        "final_over_best": curve[-1] / curve[best],
        "worst_over_best": max(after) / curve[best],
        "wa_norm": [r.get("wa_norm", float("nan")) for r in done.records],
        "estimate_err": [r.get("estimate_rel_rms_max", float("nan")) for r in done.records],
        "actor_share": [r.get("actor_share", float("nan")) for r in done.records],
        "diverged": done.diverged,
        "seconds": time.perf_counter() - start,
    }, done.state


def sensing_table() -> dict:
    """What sets the 2-DOF arm's error: the oracle, adrc and dobac_eso under three
    sensings (docs/learning.md)."""
    spec0 = dp.paper_simulation().with_duration(5.0)
    arm = spec0.load_arm()
    real = SensorConfig.realistic()
    sensings = {
        "ideal": None,
        "realistic, no delay": dataclasses.replace(real, delay=0),
        "realistic": real,
    }
    table = {}
    for key, sensor in sensings.items():
        spec = spec0.replace(sensor=sensor)
        row = {}
        for name in ("oracle", "adrc", "dobac_eso"):
            episodes = 5 if name == "dobac_eso" else 1
            plant, controller, reference = build_run(spec, name, arm)
            done = run_episodes(
                plant, controller, reference, spec.duration, episodes, sensor=spec.sensor
            )
            row[name] = {
                "Mz_max": [r["Mz_max"] for r in done.records],
                "estimate_err": [r["estimate_rel_rms_max"] for r in done.records],
            }
        table[key] = row
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="two_link_planar,ur5")
    parser.add_argument("--controllers", default="dobac_eso,controller1")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--config", action="append", default=[], help="ROBOT=tuned.toml")
    parser.add_argument(
        "--gain", action="append", default=[], help="NAME.GAIN=NUMBER, after any --config"
    )
    parser.add_argument("--no-transfer", action="store_true")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--sensing", action="store_true")
    args = parser.parse_args(argv)
    if args.sensing:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return emit({"machine": machine(), "sensing": sensing_table()}, args.json)
    if args.quick:
        args.episodes, args.duration, args.no_transfer = 3, 1.0, True
        args.robots, args.controllers = "two_link_planar", "dobac_eso"
    configs = dict(item.split("=", 1) for item in args.config)
    gains = {k: float(v) for k, v in (item.split("=", 1) for item in args.gain)}
    out: dict = {
        "machine": machine(),
        "episodes": args.episodes,
        "duration": args.duration,
        "gains": gains,
    }
    runs = out["runs"] = {}
    for robot in args.robots.split(","):
        source = dp.ArmSource(robot, lock=LOCKS.get(robot, ()))
        arm = source.load()
        spec = spec_for(source, arm)
        if robot in configs:
            spec = apply_toml(spec, load_toml(configs[robot]))
        if gains:
            spec = spec.with_gains(gains)
        spec = spec.with_duration(args.duration).replace(sensor=SensorConfig.realistic())
        for name in args.controllers.split(","):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a clipped torque, now and then
                record, state = series(spec, arm, name, args.episodes)
                if not args.no_transfer:
                    _, trained = series(spec, arm, name, TRAIN_EPISODES)
                    record["transfer"] = {}
                    for key, factor in TRANSFERS.items():
                        test = scaled(spec.build_reference(arm), factor)
                        curves = transfer(spec, name, arm, test, trained)
                        a = curves["from_trained"][0]["Mz_max"]
                        b = curves["from_zero"][0]["Mz_max"]
                        record["transfer"][key] = {
                            "scale": factor,
                            "Mz_from_trained": a,
                            "Mz_from_zero": b,
                            "trained_over_zero": a / b,
                        }
            record["config"] = configs.get(robot)
            runs[f"{robot}/{name}"] = record
    return emit(out, args.json)


if __name__ == "__main__":
    raise SystemExit(main())

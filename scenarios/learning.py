"""What learning buys: Controllers 1 and 2 over episodes of one task, and transfer.

On the paper's arm (the Sec. 4.1 study: its gains, plant and reference) and on UR5 (the
library's defaults for it), each of Controllers 1 and 2 runs the task ``--episodes`` times
(default 10), each episode from the learned state the last left, the plant reset to the
reference's start and the observer and estimator restarted
(:func:`dobac_pin.studies.episodes.run_episodes`), under three settings:

* ``paper gains``: the printed gains (on UR5 the defaults derived from them);
* ``frozen``: the actor frozen at zero (ka1 = ka2 = ka3 = 0 keeps Wa = 0 for all time):
  Controller 1 is then the observer alone, Controller 2 the feedback law alone;
* ``load-carrying``: NOT the paper's: ka1 = 0.1, ka2 = 0.01, ka3 = 5000 and 50 random
  actor RBF nodes (width 1 on the paper arm's 4 inputs, 3 on UR5's 12): the setting a few
  trials found that lets the actor carry f + d. Eq. (22)'s equilibrium gives the actor
  the share (ka3/beta) / (ka1 + ka3/beta) of the lumped term (docs/reproduction.md):
  0.25 % with the printed gains, 99.8 % here; the leakage ka2 = 0.01 /s (a 100 s memory)
  lets what an episode learned last into the next; the nodes and the width let the
  layer represent f + d (on 12 inputs, b = 1 leaves every feature near exp(-8)).

Then transfer: the state trained over the episodes on the paper's reference runs two other
references (slower and smaller; faster and larger) against the same controller from zero.

Prints the learning-curve table per arm and the transfer comparison; writes metrics.json
(the curves, per arm), learning_curve_ARM.png and report.html into --out.

    python scenarios/learning.py --out out/learning                 # 20 s episodes
    python scenarios/learning.py --out out/quick --episodes 3 --duration 5 --arms paper
"""

from __future__ import annotations

import dataclasses
import sys

import dobac_pin as dp
from dobac_pin.cli.scenario import parse_scenario_args, scenario_parser, show
from dobac_pin.io import write_json
from dobac_pin.progress import ProgressBar
from dobac_pin.reference import RampedSine
from dobac_pin.studies.episodes import run_episodes, transfer
from dobac_pin.studies.references import sine_for_arm
from dobac_pin.studies.runner import build_run
from dobac_pin.viz.learning import learning_table, plot_learning_curve
from dobac_pin.viz.report import write_report

CONTROLLERS = ("controller1", "controller2")
FROZEN = {"ka1": 0.0, "ka2": 0.0, "ka3": 0.0}
# The paper's Sec. 4.1 gains (the arm's own Q and R kept): what "paper gains" runs.
_PAPER = dp.DobacGains.paper_simulation()
PAPER = {
    k: getattr(_PAPER, k)
    for k in ("observer_bandwidth", "beta", "kc1", "kc2", "ka1", "ka2", "ka3", "gamma", "actor_rbf")
}


def load_carrying(width: float) -> dict:
    return {
        "ka1": 0.1,
        "ka2": 0.01,
        "ka3": 5000.0,
        "actor_rbf": dp.RbfConfig(50, width, "random", seed=0),
    }


def arms(duration: float) -> dict:
    """Per arm: its specification, the load-carrying setting and the transfer references."""
    paper = dp.paper_simulation().with_duration(duration)
    ur5 = dp.load_arm("ur5")
    return {
        "paper": (
            paper,
            paper.load_arm(),
            load_carrying(1.0),
            {
                "slower, smaller (0.4, 0.5) rad at 2 rad/s": RampedSine((0.4, 0.5), (2.0,)),
                "faster, larger (0.7, 0.9) rad at 4 rad/s": RampedSine((0.7, 0.9), (4.0,)),
            },
        ),
        "ur5": (
            dp.spec_for(dp.ArmSource("ur5"), ur5, None).with_duration(duration),
            ur5,
            load_carrying(3.0),
            {
                "slower, smaller 0.2 rad at 2 rad/s": sine_for_arm(ur5, amplitude=0.2, omega=2.0),
                "faster, larger 0.4 rad at 4 rad/s": sine_for_arm(ur5, amplitude=0.4, omega=4.0),
            },
        ),
    }


def study_arm(spec, arm, carrying: dict, tests: dict, episodes: int, progress: bool) -> dict:
    settings = {
        "paper gains": PAPER,
        "frozen": {**PAPER, **FROZEN},
        "load-carrying": {**PAPER, **carrying},
    }
    curves, runs, transfers = {}, {}, {}
    for setting, changes in settings.items():
        gains = {n: spec.gains_for(n, arm).replace(**changes) for n in CONTROLLERS}
        s = spec.replace(gains={**spec.gains, **gains})
        for name in CONTROLLERS:
            label = name if setting == "paper gains" else f"{name} {setting}"
            plant, controller, reference = build_run(s, name, arm)
            bar = ProgressBar(f"{arm.name}: {label}", enabled=progress)
            done = run_episodes(
                plant,
                controller,
                reference,
                s.duration,
                episodes,
                window=s.metric_window,
                progress=bar,
            )
            curves[label] = done.records
            runs[label] = {**dp.summary(done.result, s.metric_window), "episodes": done.records}
            if setting != "frozen" and not done.diverged:
                transfers.setdefault(setting, {})[name] = {
                    test: {k: v[-1] for k, v in transfer(s, name, arm, ref, done.state).items()}
                    for test, ref in tests.items()
                }
    return {
        "robot": arm.name,
        "joints": arm.joint_names,
        "duration_s": spec.duration,
        "window_s": spec.metric_window,
        "settings": {
            "frozen": FROZEN,
            "load-carrying": {**carrying, "actor_rbf": dataclasses.asdict(carrying["actor_rbf"])},
        },
        "curves": curves,
        "runs": runs,
        "transfer": transfers,
    }


def print_transfer(key: str, record: dict) -> None:
    print(f"\n{key}: transfer, Mz max over the joints [rad] of one run of another reference")
    heads = ("setting", 16), ("controller", 13), ("reference", 44)
    print("".join(f"{h:<{w}}" for h, w in heads) + f"{'from trained':>14}{'from zero':>12}")
    for setting, by_name in record["transfer"].items():
        for name, by_test in by_name.items():
            for test, out in by_test.items():
                a, b = (out[k].get("Mz_max", float("nan")) for k in ("from_trained", "from_zero"))
                print(f"{setting:<16}{name:<13}{test:<44}{a:>14.4g}{b:>12.4g}")


def main(argv: list[str] | None = None) -> int:
    parser = scenario_parser(__doc__, "out/learning", 20.0, html=False)
    parser.add_argument("--episodes", type=int, default=10, help="episodes per series (default 10)")
    parser.add_argument("--arms", default="paper,ur5", help="comma-separated: paper, ur5")
    args = parse_scenario_args(parser, argv)
    chosen = [a.strip() for a in args.arms.split(",") if a.strip()]
    available = arms(args.duration)
    unknown = [a for a in chosen if a not in available]
    if unknown or args.episodes < 1:
        parser.exit(2, f"{parser.prog}: error: --arms takes paper, ur5 and --episodes >= 1\n")
    report, figures = {}, []
    for key in chosen:
        spec, arm, carrying, tests = available[key]
        record = report[key] = study_arm(spec, arm, carrying, tests, args.episodes, not args.quiet)
        print(
            f"\n{key} ({arm.name}): {args.episodes} episodes of {spec.duration:g} s, indices "
            f"over the last {spec.metric_window:g} s"
        )
        print(learning_table(record["curves"]))
        print_transfer(key, record)
        path = args.out / f"learning_curve_{key}.png"
        title = f"{arm.name}: learning over episodes"
        figures.append(plot_learning_curve(record["curves"], path, title=title))
    write_json(
        args.out / "metrics.json",
        {
            "scenario": "learning",
            "episodes": args.episodes,
            "duration_s": args.duration,
            "arms": report,
        },
    )
    print(f"wrote {write_report(args.out, title='What learning buys')}")
    if not args.no_show:
        show(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())

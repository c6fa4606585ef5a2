"""The time to tune one controller: JSON on standard output.

    python benchmarks/tune.py [--controller dobac] [--trials 60] [--duration 5]
                              [--robot ur5] [--workers N] [--quick]

Tunes ``--controller`` on ``--robot`` under realistic sensing (``SensorConfig.realistic()``)
with ``dobac_pin.tune``: ``--trials`` trials of ``--duration`` s runs on ``--workers``
forked workers (default: the cores), into a fresh temporary folder, then the held-out
validation (3 seeds, two references). The target: 60 trials of 5 s on UR5 in at most
180 s on 2 cores. Printed: the wall time of the whole call (``seconds``), of the study
alone (``study_seconds``, from the trials' own start and end times), the trials that
finished, failed, and the best Mz and roughness ratio. ``--quick``: 6 trials of 1 s.
The numba kernels are compiled (or loaded from the cache) by one run before the clock
starts, as in any process that has run once.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings

LIMIT_S = 180.0  # the target for 60 trials of 5 s on UR5, on 2 cores


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="dobac")
    parser.add_argument("--robot", default="ur5")
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    if args.quick:
        args.trials, args.duration = 6, 1.0

    import optuna

    import dobac_pin as dp
    from dobac_pin._parallel import cores
    from dobac_pin.plant.sensors import SensorConfig
    from dobac_pin.studies.tuning.evaluate import trial_record
    from dobac_pin.studies.tuning.storage import JOURNAL, study_name

    warnings.simplefilter("ignore")
    source = dp.ArmSource(args.robot)
    arm = source.load()
    spec = dp.defaults_for(arm, source).with_duration(args.duration)
    spec = spec.replace(sensor=SensorConfig.realistic(), controllers=("pd",))
    for name in ("pd", args.controller):  # compile (or load) the kernels first
        trial_record(spec.with_duration(0.01), name, arm=arm)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        record = dp.tune(
            spec, [args.controller], arm=arm, out=out, trials=args.trials, workers=args.workers
        )
        seconds = time.perf_counter() - start
        storage = optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(f"{out}/{JOURNAL}")
        )
        name = dp.canonical_name(args.controller)
        trials = optuna.load_study(study_name=study_name(arm.name, name), storage=storage)
        times = [(t.datetime_start, t.datetime_complete) for t in trials.get_trials()]
        study_seconds = (max(e for _, e in times) - min(s for s, _ in times)).total_seconds()
    entry = record["controllers"][name]
    rows = entry["trials"]
    best = entry["best"] or {}
    result = {
        "robot": args.robot,
        "controller": name,
        "sensor": "realistic",
        "trials": args.trials,
        "duration_s": args.duration,
        "workers": args.workers or cores(),
        "cores": cores(),
        "seconds": round(seconds, 2),
        "study_seconds": round(study_seconds, 2),
        "finished": sum(r["state"] == "COMPLETE" for r in rows),
        "failed": sum(r["state"] == "FAIL" for r in rows),
        "best_Mz_rad": best.get("Mz"),
        "best_roughness_ratio": best.get("roughness_ratio"),
        "limit_s": LIMIT_S
        if (args.trials, args.duration, args.robot) == (60, 5.0, "ur5")
        else None,
    }
    if result["limit_s"] is not None:
        result["within_limit"] = seconds <= LIMIT_S
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The per-tick cost of every registered controller on UR5, against one pin.aba call.

    python benchmarks/controllers.py [--quick] [--json FILE]

A controller's tick is what simulate's fused tick calls for it: ``pin.crba`` of its
nominal model, its ``model_terms`` (the Pinocchio terms beyond M, when it needs any) and
its compiled kernel (the fused tick's start runs it, specialised to it). Each is timed
along a real trajectory: a closed-loop run of that controller on UR5 (example-robot-data
'ur5', the defaults' plant and reference) is recorded, then replayed from reset through
the same calls, tick after tick, so that every state the kernel sees is one it saw in
the loop. The yardstick is one ``pin.aba`` on the plant's model at the same states and
torques.

Measured in interleaved rounds (each round replays the trajectory once with each
controller, its crba alone, its model_terms alone, and aba), so that a machine whose
speed drifts slows a round's calls alike; each figure is the median over rounds of the
mean per tick, and ``ratio_to_aba`` the median of the rounds' tick / aba. ``kernel_us``
is the tick less crba and model_terms (their costs measured alone).

Prints JSON: per controller tick_us, ratio_to_aba, crba_us, model_terms_us, kernel_us,
the Pinocchio calls its model_terms makes, and for the arena's new controllers the
target (tick <= 2 aba) and whether it is met; a ``notes`` list says what sets a missed
target. The first pass of each call (numba compilation, caches) is not timed.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

import dobac_pin as dp
from dobac_pin.control.registry import REGISTRY
from dobac_pin.model.loader import load_arm
from dobac_pin.sim import native
from dobac_pin.studies import defaults_for

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import emit, machine  # noqa: E402  (the house's machine record, benchmarks/common.py)

NEW = ("ctc", "mob", "adrc", "dob", "dobac_model")  # the arena's new controllers (issue 14)
TARGET = 2.0  # a new controller's whole tick over one pin.aba on the same arm, at most
TERMS_CALLS = {  # what each controller's model_terms calls on its nominal model
    "ctc": ["nonLinearEffects"],
    "dobac_model": ["nonLinearEffects"],
    "mob": ["nonLinearEffects"],
    "oracle": ["crba", "nonLinearEffects (true model)", "external (Python)"],
}


def recorded(name: str, arm, settings, reference, duration: float):
    """A controller and the trajectory of its closed-loop run: per tick (t, q, v, s, s',
    s'') and the applied torque, as lists of rows (iteration then costs ~30 ns a tick)."""
    plant = dp.Plant(arm, settings.plant)
    ctl = dp.make_controller(
        name, arm, settings.law, reference, duration, plant=plant, gains=settings.gains
    )
    r = dp.simulate(plant, ctl, reference, duration)
    columns = (r.q, r.v, r.s_ref, r.v_ref, r.a_ref)  # (n, nv) each, C-ordered: rows are too
    rows = list(zip(r.t.tolist(), *columns, strict=True))
    return ctl, plant, rows, list(r.tau)


def passes(ctl, plant, rows, torques):
    """The four timed passes over the trajectory: the whole tick, crba alone, model_terms
    alone, pin.aba alone; and a reset to run before each."""
    kernel, P, X = type(ctl).kernel, ctl.P, ctl.X
    model, data, crba = ctl.model, ctl.data, pin.crba
    terms = ctl.model_terms if ctl.terms_rows else None
    q0, v0 = rows[0][1].copy(), rows[0][2].copy()
    pm, pdata, aba = plant.model, plant.data, pin.aba
    states = [(q, v, tau) for (_, q, v, *_), tau in zip(rows, torques, strict=True)]

    def tick_pass():
        for t, q, v, s, sd, sdd in rows:
            M = crba(model, data, q)
            if terms is not None:
                terms(t, q, v)
            kernel(P, X, q, v, s, sd, sdd, M)

    def crba_pass():
        for _, q, *_ in rows:
            crba(model, data, q)

    def terms_pass():
        if terms is not None:
            for t, q, v, *_ in rows:
                terms(t, q, v)

    def aba_pass():
        for q, v, tau in states:
            aba(pm, pdata, q, v, tau)

    return (tick_pass, crba_pass, terms_pass, aba_pass), lambda: ctl.reset(0.0, q0, v0)


def measure(runs: dict, rounds: int) -> dict[str, np.ndarray]:
    """us per tick of each pass of each controller, shape (rounds, 4), interleaved."""
    for fns, reset in runs.values():  # compile and warm up
        for fn in fns:
            reset()
            fn()
    samples = {name: np.empty((rounds, len(fns))) for name, (fns, _) in runs.items()}
    for b in range(rounds):
        for name, (fns, reset) in runs.items():
            for i, fn in enumerate(fns):
                reset()
                t0 = time.perf_counter()
                fn()
                samples[name][b, i] = time.perf_counter() - t0
    return samples


def compiled_replay(ctl, plant, rows):
    """The compiled loop (dobac_pin.sim.native) of ``ctl`` on ``plant`` over the recorded
    ``rows``, the tables it replays them from (Q, V, and the reference as REF), or None
    where a run of ``ctl`` takes the Python tick."""
    stepper = plant.stepper(ctl.dt)
    _, Q, V, S, SD, SDD = (np.array(c) for c in zip(*rows, strict=True))
    REF = np.ascontiguousarray(np.stack((S, SD, SDD), axis=1))
    loop = native.replay_loop(ctl, stepper, REF) if stepper.fused else None
    return None if loop is None else (loop, np.ascontiguousarray(Q), np.ascontiguousarray(V))


def step_over_aba(
    arm, duration: float, rounds: int, chunk: int = 25, names=None
) -> dict[str, dict[str, float]]:
    """Per controller (all registered, or ``names``): its step (crba, model_terms, its
    kernel) and one pin.aba [us], and their ratio, along its own closed-loop run of
    ``duration`` s on ``arm`` (the defaults' plant and reference).

    The step is timed as a run makes it: in the compiled loop (dobac_pin.sim.native:
    Pinocchio called from C++, the kernel through a C pointer; ``path`` "compiled") where
    a run of that controller takes it, else through the Python tick's calls (``path``
    "python"). The yardstick is ``pin.aba`` called from Python (``aba_us``, ``ratio``),
    and, beside it, one aba as the compiled loop calls it (``aba_in_loop_us``,
    ``ratio_in_loop``).

    The run is replayed ``rounds`` times from reset in chunks of ``chunk`` ticks, each
    chunk timed through the step and then through aba at the same states; each figure is
    the fastest chunk's mean per tick. A chunk lasts ~0.1 ms, shorter than the slice a
    shared machine's scheduler takes a core away for, so the fastest chunks are the ones
    nothing interrupted (a median over whole passes is not, once other jobs hold the
    cores)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    clock = time.perf_counter
    out = {}
    for name in names or REGISTRY:
        ctl, plant, rows, torques = recorded(name, arm, settings, reference, duration)
        kernel, P, X = type(ctl).kernel, ctl.P, ctl.X
        model, data, crba = ctl.model, ctl.data, pin.crba
        terms = ctl.model_terms if ctl.terms_rows else None
        pm, pdata, aba = plant.model, plant.data, pin.aba
        q0, v0 = rows[0][1].copy(), rows[0][2].copy()
        starts = range(0, len(rows) - chunk + 1, chunk)
        blocks = [(i, rows[i : i + chunk], torques[i : i + chunk]) for i in starts]
        compiled = compiled_replay(ctl, plant, rows)
        TAU = np.ascontiguousarray(torques)
        best_step = best_aba = best_loop_aba = np.inf
        for _ in range(rounds + 1):  # the first round warms up (compilation, caches)
            ctl.reset(0.0, q0, v0)
            for i, block, taus in blocks:
                t0 = clock()
                if compiled is None:
                    for t, q, v, s, sd, sdd in block:
                        M = crba(model, data, q)
                        if terms is not None:
                            terms(t, q, v)
                        kernel(P, X, q, v, s, sd, sdd, M)
                else:
                    compiled[0].steps(compiled[1], compiled[2], i, i + chunk)
                t1 = clock()
                for (_, q, v, *_), tau in zip(block, taus, strict=True):
                    aba(pm, pdata, q, v, tau)
                t2 = clock()
                if compiled is not None:
                    compiled[0].accelerations(compiled[1], compiled[2], TAU, i, i + chunk)
                best_loop_aba = min(best_loop_aba, (clock() - t2) / chunk)
                best_step = min(best_step, (t1 - t0) / chunk)
                best_aba = min(best_aba, (t2 - t1) / chunk)
        out[name] = {
            "path": "python" if compiled is None else "compiled",
            "step_us": 1e6 * best_step,
            "aba_us": 1e6 * best_aba,
            "ratio": best_step / best_aba,
        }
        if compiled is not None:
            out[name]["aba_in_loop_us"] = 1e6 * best_loop_aba
            out[name]["ratio_in_loop"] = best_step / best_loop_aba
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short trajectory, few rounds")
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    duration, rounds = (0.1, 3) if args.quick else (1.0, 9)
    arm = load_arm("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    runs, ticks = {}, {}
    for name in REGISTRY:
        ctl, plant, rows, torques = recorded(name, arm, settings, reference, duration)
        runs[name] = passes(ctl, plant, rows, torques)
        ticks[name] = len(rows)
    per_tick = {name: 1e6 * s / ticks[name] for name, s in measure(runs, rounds).items()}
    out: dict = {
        "machine": machine(),
        "quick": args.quick,
        "arm": "ur5",
        "nv": arm.nv,
        "trajectory_s": duration,
        "rounds": rounds,
        "target_tick_over_aba": TARGET,
        "controllers": {},
        "notes": [],
    }
    abas = []
    for name, us in per_tick.items():  # (rounds, 4): tick, crba, terms, aba [us per tick]
        tick, crba, terms, aba = np.median(us, axis=0)
        abas.append(us[:, 3])
        row = {
            "tick_us": tick,
            "ratio_to_aba": float(np.median(us[:, 0] / us[:, 3])),
            "crba_us": crba,
            "model_terms_us": terms,
            "kernel_us": tick - crba - terms,
            "model_terms_calls": TERMS_CALLS.get(name, []),
            "aba_us": aba,
        }
        if name in NEW:
            row["target"] = TARGET
            row["met"] = bool(row["ratio_to_aba"] <= TARGET)
            if not row["met"]:
                calls = " + ".join(row["model_terms_calls"]) or "none"
                out["notes"].append(
                    f"{name}: tick {tick:.2f} us = {row['ratio_to_aba']:.2f} aba, over the "
                    f"target {TARGET:g}: crba {crba:.2f} us, model terms ({calls}) "
                    f"{terms:.2f} us, kernel {row['kernel_us']:.2f} us"
                )
        out["controllers"][name] = {
            k: float(v) if isinstance(v, np.floating) else v for k, v in row.items()
        }
    out["aba_us"] = float(np.median(np.concatenate(abas)))
    print(f"UR5, {duration:g} s trajectories, {rounds} rounds; one pin.aba {out['aba_us']:.2f} us")
    print(f"{'controller':<13}{'tick [us]':>10}{'/ aba':>7}{'crba':>7}{'terms':>7}{'kernel':>8}")
    for name, row in out["controllers"].items():
        flag = "" if "met" not in row else ("  met" if row["met"] else "  MISSED")
        print(
            f"{name:<13}{row['tick_us']:>10.2f}{row['ratio_to_aba']:>7.2f}{row['crba_us']:>7.2f}"
            f"{row['model_terms_us']:>7.2f}{row['kernel_us']:>8.2f}{flag}"
        )
    for note in out["notes"]:
        print("note: " + note)
    return emit(out, args.json)


if __name__ == "__main__":
    sys.exit(main())

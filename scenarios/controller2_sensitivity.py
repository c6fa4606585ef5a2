"""Sensitivity of Controllers 1 and 2 (Sec. 4.1 study) to the paper's unstated choices.

Every printed gain of Liang et al. (2023), Sec. 4.1 (k1, k2, a, beta, kc1, kc2, ka1, ka2,
ka3, gamma, Q, R) is kept; only the choices the paper leaves open (docs/method.md, "Open
choices") are varied, one at a time from the package defaults:

* actor RBF centre layout (diagonal / random) and width b;
* actor input normalisation (actor_margin, raw unscaled inputs: offset 0, scale 1);
* critic input scale and critic RBF width;
* K_V (zero, small, large, negative);
* the critic's shape: the package's scalar V_hat = Wc^T phi_c (Wc in R^N) against the
  paper's literal Wc = zeros(N, m), one critic per joint, V_hat_j = Wc[:, j]^T phi_c(z1)
  trained on r_j = Q_j z1_j^2 + R_j u_j^2 (DobacGains(critic_shape="per_joint")).

A few rows marked ``diagnostic`` DO change a printed gain (ka1 = 0, ka3 * beta); they are
not readings of the paper, only a check of the analysis below.

Why the actor learns little whatever the reading. With x2_tilde in quasi-steady state,
x2_tilde ~ (lumped_hat - (f + d)) / beta (beta = 100, the signal is at 3.14 rad/s), the
actor law Eq. (22) is a gradient flow whose equilibrium, per excited RBF direction, is

    f_hat ~ [ (ka3/beta) (f + d - xi_hat) - ka1 K_V V_hat ] / (ka1 + ka3/beta + ka2/|phi|^2)

so the share of the lumped term the actor can take is at most
alpha = (ka3/beta) / (ka1 + ka3/beta) = 0.05 / 20.05 = 0.25 %, independent of the RBF
layout, width and input scaling (they only shape phi, which multiplies both terms), and
the critic term can only add -K_V V_hat, a function of z1 that is (by the half-period
symmetry of the motion) nearly even in z1: a bias and second harmonics, no first-harmonic
cancellation of the friction/disturbance. The tracking loop gives z1 = (f + d -
lumped_hat) / ((s + k1)(s + k2)), so Mz scales with the residual: the paper's Controller 2
(0.0021, 0.0103) needs alpha ~ 0.7, while its Controller 1 (0.0009, 0.0058) is what the
observer (residual |s / (s + a)| = 0.155 at 3.14 rad/s) gives almost alone.

A second, independent limit is representational: the "LS ceiling" column is the RMS share
of the true f + d that no weights on that actor layer could remove (least-squares fit of
the logged f + d of the pd run on phi_a). With the diagonal layout (centres t (1,1,1,1))
every node is a function of |s|^2 and of the sum of the normalised inputs only, so even a
perfect learner leaves ~90 % (joint 1) and ~58 % (joint 2) of f + d; a random layout can
represent ~65 % and ~97 %. The time-varying d(t) (1 rad/s, against the 3.14 rad/s motion)
is not a function of [q; v] at all.

The script prints, per reading, Mz of Controllers 1 and 2, the C2/C1 ratio, the measured
actor share (least-squares coefficient of f_hat on the true f + d over the window), the
relative RMS error of Controller 2's estimate, the LS ceiling and whether Controller 1
stays within 35 % of the paper, and writes everything to ``DIR/sensitivity.json``.

Usage::

    python scenarios/controller2_sensitivity.py --out runs/sensitivity            # 40 s
    python scenarios/controller2_sensitivity.py --out runs/quick --quick --duration 20
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import dobac_pin as dp
from dobac_pin.control import actor_normalisation
from dobac_pin.io import write_json

# --------------------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reading:
    name: str
    changes: dict = field(default_factory=dict)  # DobacGains fields
    actor: dict = field(default_factory=dict)  # RbfConfig fields of the actor layer
    critic: dict = field(default_factory=dict)  # RbfConfig fields of the critic layer
    raw_inputs: bool = False  # actor input unscaled: offset 0, scale 1 (rad, rad/s)
    per_joint_critic: bool = False
    kind: str = "reading"  # "reading" (printed gains kept) or "diagnostic"
    note: str = ""


def grid(quick: bool) -> list[Reading]:
    rows = [
        Reading(
            "default", note="random layout (seed 0), b=1, margin 0.2, critic_scale 0.05, K_V=1e-3"
        ),
        # actor RBF layer
        Reading("actor diagonal layout", actor={"layout": "diagonal"}),
        Reading("actor random layout seed 1", actor={"layout": "random", "seed": 1}),
        Reading("actor b=0.3", actor={"width": 0.3}),
        Reading("actor b=0.5", actor={"width": 0.5}),
        Reading("actor b=2", actor={"width": 2.0}),
        Reading("actor b=5", actor={"width": 5.0}),
        Reading("actor random b=0.5", actor={"layout": "random", "width": 0.5}),
        # actor input normalisation
        Reading("actor margin 0", changes={"actor_margin": 0.0}),
        Reading("actor margin 1", changes={"actor_margin": 1.0}),
        Reading("actor raw inputs", raw_inputs=True, note="offset 0, scale 1 rad, 1 rad/s"),
        Reading("actor raw inputs b=3", raw_inputs=True, actor={"width": 3.0}),
        # critic layer
        Reading("critic_scale 0.01", changes={"critic_scale": 0.01}),
        Reading("critic_scale 0.2", changes={"critic_scale": 0.2}),
        Reading("critic b=0.5", critic={"width": 0.5}),
        Reading("critic b=3", critic={"width": 3.0}),
        # K_V
        Reading("K_V=0", changes={"K_V": (0.0,)}),
        Reading("K_V=1e-4", changes={"K_V": (1e-4,)}),
        Reading("K_V=1e-2", changes={"K_V": (1e-2,)}),
        Reading("K_V=1e-1", changes={"K_V": (1e-1,)}),
        Reading("K_V=1", changes={"K_V": (1.0,)}),
        Reading("K_V=-1e-3", changes={"K_V": (-1e-3,)}),
        Reading("K_V=-1e-2", changes={"K_V": (-1e-2,)}),
        Reading("K_V=-1e-1", changes={"K_V": (-1e-1,)}),
        # critic shape
        Reading("per-joint critic Wc(10,2)", per_joint_critic=True),
        Reading("per-joint critic, K_V=1e-2", per_joint_critic=True, changes={"K_V": (1e-2,)}),
        Reading("per-joint critic, K_V=-1e-2", per_joint_critic=True, changes={"K_V": (-1e-2,)}),
        # diagnostics: printed gains changed, NOT readings of the paper
        Reading(
            "DIAG ka1=0",
            changes={"ka1": 0.0},
            kind="diagnostic",
            note="removes the leakage-like critic term",
        ),
        Reading(
            "DIAG ka3*beta (x2_tilde read as beta*x2_tilde)",
            changes={"ka3": 500.0},
            kind="diagnostic",
            note="alpha = 5/25 = 0.2",
        ),
        Reading(
            "DIAG ka1=0, ka3*beta",
            changes={"ka1": 0.0, "ka3": 500.0},
            kind="diagnostic",
            note="what a strong actor would give",
        ),
        Reading(
            "DIAG ka1=0, ka3*beta, random layout",
            changes={"ka1": 0.0, "ka3": 500.0},
            actor={"layout": "random", "seed": 0},
            kind="diagnostic",
            note="a strong actor on a layout that can represent f + d",
        ),
    ]
    if quick:
        keep = {
            "default",
            "actor diagonal layout",
            "actor b=0.3",
            "actor b=5",
            "actor raw inputs",
            "actor raw inputs b=3",
            "critic_scale 0.2",
            "K_V=0",
            "K_V=1e-2",
            "K_V=1e-1",
            "K_V=-1e-2",
            "per-joint critic Wc(10,2)",
            "per-joint critic, K_V=-1e-2",
            "DIAG ka1=0, ka3*beta",
            "DIAG ka1=0, ka3*beta, random layout",
        }
        rows = [r for r in rows if r.name in keep]
    return rows


def config_for(base: dp.DobacGains, reading: Reading) -> dp.DobacGains:
    changes = dict(reading.changes)
    if reading.per_joint_critic:
        changes["critic_shape"] = "per_joint"
    if reading.actor:
        changes["actor_rbf"] = dp.RbfConfig(**{**base.actor_rbf.__dict__, **reading.actor})
    if reading.critic:
        changes["critic_rbf"] = dp.RbfConfig(**{**base.critic_rbf.__dict__, **reading.critic})
    return base.replace(**changes)


def build(name, arm, cfg, reading, study, duration, plant):
    if name == "pd":
        return dp.make_controller("pd", arm, study.law, study.reference, duration, plant=plant)
    observer = name == "controller1"
    if reading.raw_inputs:
        offset, scale = np.zeros(2 * arm.nv), np.ones(2 * arm.nv)
    else:
        offset, scale = actor_normalisation(cfg, study.reference, duration)
    return dp.DobacController(arm, study.law, cfg, offset, scale, observer=observer)


def measure(plant, controller, study, duration, window, keep=None) -> dict:
    t0 = time.process_time()
    try:
        r = dp.simulate(plant, controller, study.reference, duration)
    except dp.DivergenceError as err:
        return {
            "diverged": True,
            "time": err.time,
            "message": str(err),
            "cpu_s": time.process_time() - t0,
        }
    if keep is not None:
        keep.append(r)
    idx = dp.tracking_indices(r, window)
    m = r.t >= r.duration - window - 1e-9
    truth, f_hat = r.lumped_true[m], r.f_hat[m]
    alpha = (f_hat * truth).sum(0) / np.maximum((truth * truth).sum(0), 1e-300)
    return {
        "diverged": False,
        "Mz": idx["Mz"].tolist(),
        "mu": idx["mu"].tolist(),
        "estimate_rel_rms": dp.estimate_rel_rms(r, window).tolist(),
        "actor_share": alpha.tolist(),  # LS coefficient of f_hat on the true f + d
        "f_hat_mean": f_hat.mean(0).tolist(),
        "f_hat_rms": np.sqrt((f_hat**2).mean(0)).tolist(),
        "value_mean": float(r.value[m].mean()),
        "tau_max": np.abs(r.tau).max(0).tolist(),
        "cpu_s": time.process_time() - t0,
    }


def representation_ceiling(controller, result, window) -> list[float]:
    """RMS share of the true f + d that NO weights of this actor layer could remove.

    Least-squares fit of the logged f + d on the actor's features phi_a([q; v]) over the
    window of a (pd) run: rms(f + d - Phi W_ls) / rms(f + d), per joint. It bounds what a
    perfect learner on this RBF layer could achieve (the part of d(t) that is not a
    function of the state is also out of reach, beyond the in-window fit).
    """
    m = result.t >= result.duration - window - 1e-9
    X = np.concatenate((result.q[m], result.v[m]), axis=1)
    F = result.lumped_true[m]
    phi = np.array([controller.actor.features(x) for x in X])
    w, *_ = np.linalg.lstsq(phi, F, rcond=None)
    res = F - phi @ w
    return (np.sqrt((res**2).mean(0)) / np.sqrt((F**2).mean(0))).tolist()


def fmt_mz(rec) -> str:
    if rec["diverged"]:
        return f"diverged@{rec['time']:.2f}s"
    return f"({rec['Mz'][0]:.5f}, {rec['Mz'][1]:.5f})"


def ratio(c1, c2) -> str:
    if c1["diverged"] or c2["diverged"]:
        return "-"
    return "({:.2f}, {:.2f})".format(*(np.array(c2["Mz"]) / np.array(c1["Mz"])))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="folder for sensitivity.json")
    p.add_argument("--duration", type=float, default=40.0, help="simulated seconds [40]")
    p.add_argument("--window", type=float, default=None, help="metric window [duration/2]")
    p.add_argument("--quick", action="store_true", help="a reduced grid")
    args = p.parse_args(argv)
    duration = args.duration
    window = args.window if args.window is not None else duration / 2

    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    base = study.gains["controller1"]
    ka1, ka3, beta = base.ka1, base.ka3, base.beta
    alpha_pred = (ka3 / beta) / (ka1 + ka3 / beta)

    out = {
        "study": study.study,
        "duration": duration,
        "window": window,
        "paper": study.paper["Mz"],
        "alpha_predicted": alpha_pred,
        "rows": [],
    }
    pd_runs: list = []
    pd_rec = measure(
        plant,
        build("pd", arm, base, Reading("pd"), study, duration, plant),
        study,
        duration,
        window,
        keep=pd_runs,
    )
    out["pd"] = pd_rec
    print(f"Sec. 4.1, {duration:g} s, window {window:g} s; pd baseline Mz = {fmt_mz(pd_rec)}")
    print(
        f"paper: C1 {tuple(study.paper['Mz']['controller1'])}, "
        f"C2 {tuple(study.paper['Mz']['controller2'])}; predicted actor share "
        f"alpha = (ka3/beta)/(ka1+ka3/beta) = {alpha_pred:.4f}"
    )
    head = (
        f"{'reading':46s} {'kind':10s} {'C1 Mz [rad]':>20s} {'C2 Mz [rad]':>20s} "
        f"{'C2/C1':>13s} {'C2 share':>15s} {'C2 relRMS':>13s} {'LS ceiling':>13s} "
        f"{'C1 in 35%':>9s}"
    )
    print(head)
    print("-" * len(head))
    paper_c1 = np.array(study.paper["Mz"]["controller1"])
    for reading in grid(args.quick):
        cfg = config_for(base, reading)
        rec = {
            "reading": reading.name,
            "kind": reading.kind,
            "note": reading.note,
            "changes": {k: v for k, v in reading.changes.items()},
            "actor_rbf": reading.actor,
            "critic_rbf": reading.critic,
            "raw_inputs": reading.raw_inputs,
            "per_joint_critic": reading.per_joint_critic,
        }
        for name in ("controller1", "controller2"):
            c = build(name, arm, cfg, reading, study, duration, plant)
            rec[name] = measure(plant, c, study, duration, window)
        c1, c2 = rec["controller1"], rec["controller2"]
        ceiling = representation_ceiling(c, pd_runs[0], window) if pd_runs else [np.nan] * 2
        rec["ls_ceiling_residual_share"] = ceiling
        ok = (not c1["diverged"]) and bool(
            np.all(np.abs(np.array(c1["Mz"]) / paper_c1 - 1.0) <= 0.35)
        )
        rec["c1_within_35pct"] = ok
        share = "-" if c2["diverged"] else "({:.3f}, {:.3f})".format(*c2["actor_share"])
        rel = "-" if c2["diverged"] else "({:.2f}, {:.2f})".format(*c2["estimate_rel_rms"])
        print(
            f"{reading.name:46s} {reading.kind:10s} {fmt_mz(c1):>20s} {fmt_mz(c2):>20s} "
            f"{ratio(c1, c2):>13s} {share:>15s} {rel:>13s} "
            f"{'({:.2f}, {:.2f})'.format(*ceiling):>13s} {'yes' if ok else 'NO':>9s}",
            flush=True,
        )
        out["rows"].append(rec)
    path = write_json(Path(args.out) / "sensitivity.json", out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

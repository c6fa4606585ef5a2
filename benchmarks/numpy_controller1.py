"""Controller 1 on the paper's 2-DOF arm, written the plain way: numpy and Pinocchio in
one Python loop, no numba, nothing of dobac_pin's loop or kernels.

    python benchmarks/numpy_controller1.py [--duration 40] [--json FILE]

This is the yardstick of the main job's speed target (benchmarks/main_job.py): what a
researcher would write first from the paper (Eqs. 3, 5, 7, 8, 11-16, 20, 22), with the
plant integrated by classical RK4 on ``pin.aba`` under the torque held over each 0.5 ms
period. Only the numbers are taken from the package (the paper's gains, plant, reference
and the actor's seeded RBF centres), so that its Mz can be compared with Controller 1's:
the two implementations of the same equations must agree to rounding.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pinocchio as pin


def setup(duration: float = 40.0) -> dict:
    """The paper's numbers for a run of ``duration`` s, from the package (import time is
    part of the whole process); the indices' window is the study's for that duration."""
    from dobac_pin.control.dobac import actor_normalisation
    from dobac_pin.control.rbf import rbf_centers
    from dobac_pin.model.loader import builtin_urdf
    from dobac_pin.studies.presets import paper_simulation

    spec = paper_simulation().with_duration(duration)
    model = pin.buildModelFromUrdf(str(builtin_urdf("two_link_planar")))
    c, law, plant, ref = spec.gains["controller1"], spec.law, spec.plant, spec.reference
    offset, scale = actor_normalisation(c, ref, spec.duration)
    return {
        "model": model,
        "c": c,
        "law": law,
        "ref": ref,
        "duration": spec.duration,
        "window": spec.metric_window,
        "viscous": np.array(plant.friction.viscous),
        "dist_amp": np.array(plant.disturbance.amplitude),
        "dist_omega": float(plant.disturbance.omega[0]),
        "actor_centers": rbf_centers(c.actor_rbf.n_nodes, 4, c.actor_rbf.layout, c.actor_rbf.seed),
        "actor_offset": offset,
        "actor_scale": scale,
        "critic_centers": rbf_centers(c.critic_rbf.n_nodes, 2, c.critic_rbf.layout),
    }


def reference(ref, t: float):
    """The paper's ramped sine s = A sin(w t) (1 - exp(-t)) and its two derivatives."""
    A, w = np.asarray(ref.amplitude, float), float(ref.omega[0])
    d = np.exp(-t)
    e, e1, e2 = 1.0 - d, d, -d
    p, p1, p2 = A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)
    return p * e, p1 * e + p * e1, p2 * e + 2.0 * p1 * e1 + p * e2


def run(s: dict) -> dict:
    """The closed loop over the set-up's duration; Mz of |z1| over its window."""
    model, c, law = s["model"], s["c"], s["law"]
    data = model.createData()
    dt, nv = law.dt, model.nv
    tau_max = model.effortLimit.copy()
    Ca, oa, sa = s["actor_centers"], s["actor_offset"], s["actor_scale"]
    Cc, sc = s["critic_centers"], c.critic_scale
    ib2a, ib2c = 1.0 / c.actor_rbf.width**2, 1.0 / c.critic_rbf.width**2
    Q, R, K_V = np.array(c.Q), np.array(c.R), np.broadcast_to(np.array(c.K_V), (nv,))
    Wa = np.zeros((len(Ca), nv))
    Wc = np.zeros(len(Cc))
    q, v = np.zeros(nv), np.zeros(nv)
    h, x2_hat = -c.observer_bandwidth * v, v.copy()
    duration = s["duration"]
    n = int(round(duration / dt))
    z1_log = np.empty((n, nv))

    def accel(t, q, v, u):  # the true plant: M q'' + h(q, v) + F v + tau_d(t) = u
        ext = s["viscous"] * v + s["dist_amp"] * np.sin(s["dist_omega"] * t)
        return pin.aba(model, data, q, v, u - ext)

    for k in range(n):
        t = k * dt
        yr, yr1, yr2 = reference(s["ref"], t)
        z1, z1d = q - yr, v - yr1
        w = yr2 - law.k1 * z1d - law.k2 * (z1d + law.k1 * z1)  # Eqs. (3), (8)
        xa = np.concatenate((q, v))
        phi_a = np.exp(-ib2a * np.sum(((xa - oa) / sa - Ca) ** 2, axis=1))  # Eq. (5)
        f_hat = Wa.T @ phi_a
        xi_hat = h + c.observer_bandwidth * v  # Eq. (7)
        gu = w - f_hat - xi_hat
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        u_demand = M @ gu
        u = np.clip(u_demand, -tau_max, tau_max)
        if np.any(u != u_demand):  # anti-windup: g u of the applied torque
            gu = gu + np.linalg.solve(M, u - u_demand)
        # Critic, Eqs. (11)-(16), on z1 / critic_scale.
        d = z1 / sc - Cc
        phi_c = np.exp(-ib2c * np.sum(d**2, axis=1))
        jac = (-2.0 * ib2c * phi_c)[:, None] * d / sc
        K = jac @ z1d - c.gamma * phi_c
        V = Wc @ phi_c
        r = np.sum(Q * z1**2) + np.sum(R * u**2)
        x2_tilde = x2_hat - v
        pull = c.ka1 * (K_V * V + Wa.T @ phi_a) + c.ka3 * x2_tilde
        Wa += dt * (-np.outer(phi_a, pull) - c.ka2 * Wa)  # Eq. (22)
        e_c = r + Wc @ K
        Wc += dt * (-c.kc1 * e_c * K - c.kc2 * Wc)  # Eq. (16)
        x2_hat += dt * (gu + f_hat + xi_hat - c.beta * x2_tilde)  # Eq. (20)
        h += dt * (
            -c.observer_bandwidth * (h + c.observer_bandwidth * v)
            - c.observer_bandwidth * (f_hat + gu)
        )  # Eq. (7)
        z1_log[k] = z1
        # The plant over the period, RK4 with u held.
        a1 = accel(t, q, v, u)
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = accel(t + 0.5 * dt, q2, v2, u)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3 = accel(t + 0.5 * dt, q3, v3, u)
        q4, v4 = q + dt * v3, v + dt * a3
        a4 = accel(t + dt, q4, v4, u)
        q = q + dt / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    tail = np.arange(n) * dt >= duration - s["window"] - 1e-9  # as dobac_pin.sim.metrics
    return {"Mz": np.max(np.abs(z1_log[tail]), axis=0).tolist(), "ticks": n}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--json", help="write the result (Mz, ticks, loop seconds) here")
    args = parser.parse_args(argv)
    s = setup(args.duration)
    start = time.perf_counter()
    out = run(s)
    out["loop_s"] = time.perf_counter() - start
    text = json.dumps(out)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

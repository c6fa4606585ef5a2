"""Tracking indices of Liang et al. (2023), Sec. 4 (docs/method.md), as plain functions.

Over a trailing window of the run: the maximum Mz, the mean mu and the standard deviation
sigma of |z1|, per joint; and what a controls engineer weighs beside them (the controller
arena, docs/arena.md): the RMS torque, the torque's total variation per second (how much
measurement noise the controller passes to the motors), the share of the compensation the
learned part gives, and the wall time per tick (:func:`with_tick_cost`, measured by the
runner).
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ConfigError
from ..model.arm import Arm
from .result import SimulationResult

# Per velocity coordinate: the unit of a position, and what a velocity, an acceleration
# and a generalised force are in, for a revolute (or continuous) and a prismatic joint.
UNITS = {
    "rad": {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s²", "effort": "N m"},
    "m": {"position": "m", "velocity": "m/s", "acceleration": "m/s²", "effort": "N"},
}
# What each per-joint field of a metrics record is measured in.
FIELD_QUANTITY = {
    "Mz": "position",
    "mu": "position",
    "sigma": "position",
    "tau_max": "effort",
    "torque_rms": "effort",
    "roughness": "effort",
}


def joint_units(arm: Arm) -> list[str]:
    """The position unit of each velocity coordinate: "m" (prismatic) or "rad"."""
    return ["m" if p else "rad" for p in arm.prismatic_mask()]


def result_units(result: SimulationResult) -> list[str]:
    """The position unit of each joint of a run (``meta["joint_units"]``, which
    :func:`dobac_pin.studies.run` records; "rad" for a result without it)."""
    units = list(result.meta.get("joint_units") or [])
    return units if len(units) == result.nv else ["rad"] * result.nv


def unit_of(position_unit: str, quantity: str) -> str:
    """The unit of ``quantity`` (position, velocity, acceleration, effort) of a joint whose
    positions are in ``position_unit``."""
    return UNITS.get(position_unit, UNITS["rad"])[quantity]


def window_mask(result: SimulationResult, window: float) -> np.ndarray:
    """Ticks in the last ``window`` seconds of the run."""
    if not (np.isfinite(window) and window > 0):
        raise ConfigError("window", window, "must be finite and > 0 [s]")
    if window > result.duration + 1e-12:
        raise ConfigError("window", window, f"is longer than the run ({result.duration:g} s)")
    mask = result.t >= result.start + result.duration - window - 1e-9
    if not mask.any():
        raise ConfigError(
            "window",
            window,
            f"holds no sample of the run (they are {result.dt:g} s "
            "apart): take a longer window, or record every tick",
        )
    return mask


def tracking_indices(result: SimulationResult, window: float) -> dict[str, np.ndarray]:
    """Mz = max |z1|, mu = mean |z1|, sigma = std |z1| per joint over the last ``window`` s.

    Args:
        result: The run.
        window: The last seconds of the run the indices are taken over [s].

    Returns:
        ``{"Mz", "mu", "sigma"}``, each an array of one value per joint [rad or m].

    Raises:
        ConfigError: a window that is not finite and > 0, longer than the run, or that
            holds no recorded sample.
    """
    err = np.abs(result.z1[window_mask(result, window)])
    return {"Mz": err.max(axis=0), "mu": err.mean(axis=0), "sigma": err.std(axis=0)}


def estimate_rel_rms(result: SimulationResult, window: float) -> np.ndarray:
    """RMS(lumped_hat - lumped_true) / RMS(lumped_true) per joint over the window.

    Args:
        result: The run.
        window: The last seconds of the run it is taken over [s].

    Returns:
        One relative error per joint [1]: 0 for a perfect estimate of f + d, 1 for none.

    Raises:
        ConfigError: a bad window (as :func:`tracking_indices`).
    """
    m = window_mask(result, window)
    err = result.lumped_hat[m] - result.lumped_true[m]
    truth = result.lumped_true[m]
    return np.sqrt((err**2).mean(axis=0)) / np.maximum(np.sqrt((truth**2).mean(axis=0)), 1e-300)


def torque_max(result: SimulationResult) -> np.ndarray:
    """max |tau| per joint over the whole run [N m]."""
    return np.abs(result.tau).max(axis=0)


def torque_rms(result: SimulationResult, window: float) -> np.ndarray:
    """RMS of the commanded torque u (``result.u``, after the controller's clipping at the
    effort limits; with a drive lag not the applied ``tau``) per joint over the last
    ``window`` s [N m, or N for a prismatic joint]."""
    u = result.u[window_mask(result, window)]
    return np.sqrt((u**2).mean(axis=0))


def torque_tv(result: SimulationResult, window: float) -> np.ndarray:
    """The total variation of the commanded torque per second, per joint over the last
    ``window`` s: sum_k |u[k+1] - u[k]| / window [N m/s, or N/s].

    A smooth command tracking a smooth reference has a small one (of the order of the
    torque's amplitude times the reference's frequency); measurement noise that the
    feedback and the observers amplify makes u jump from tick to tick, and this grows as
    the noise's amplitude times the tick rate. The sum is over consecutive recorded
    samples (every tick unless the run kept every k-th, which can only lower it)."""
    u = result.u[window_mask(result, window)]
    return np.abs(np.diff(u, axis=0)).sum(axis=0) / window


def roughness(result: SimulationResult, window: float) -> np.ndarray:
    """The torque's roughness per joint: the RMS of the tick-to-tick change of the applied
    torque (``result.tau``, after the actuator lag when there is one) over the last
    ``window`` s, sqrt(mean_k (tau[k+1] - tau[k])^2) [N m, or N for a prismatic joint].

    What a motor and a gearbox feel of the noise the controller passes on: a smooth
    command changes by little from one tick to the next, a noisy one by the noise's
    amplitude times the loop's gain. Divided by pd's in the same setting
    (:func:`roughness_ratio`) it is the budget a tuning holds (docs/tuning.md). The change
    is over consecutive recorded samples (every tick unless the run kept every k-th)."""
    tau = result.tau[window_mask(result, window)]
    if len(tau) < 2:
        return np.zeros(result.nv)
    return np.sqrt((np.diff(tau, axis=0) ** 2).mean(axis=0))


def roughness_ratio(record: dict, baseline: dict) -> float:
    """The worst joint's roughness of a run's record over the worst joint's of
    ``baseline``'s (pd's, in the same setting) [1]: NaN when either has no roughness (a
    run that diverged) or the baseline's is zero."""
    mine, base = record.get("roughness"), baseline.get("roughness")
    if not mine or not base or max(base) <= 0.0:
        return math.nan
    return float(max(mine) / max(base))


def actor_share(result: SimulationResult, window: float) -> float:
    """The learned part's share of the compensation: RMS(f_hat) / RMS(f_hat + xi_hat), both
    RMS over the window's samples and every joint (one number for the run) [1].

    ``f_hat`` is the actor's output, ``xi_hat`` every other part of the controller's
    estimate of f + d (the observer, a model's feed-forward). 0 when the controller has no
    actor (f_hat = 0: pd, oracle, the observers alone), whatever its estimate, so that a
    run without any compensation (pd: both zero) gives 0, never NaN. Not bounded by 1: an
    actor and an observer that cancel each other give more."""
    m = window_mask(result, window)
    actor = math.sqrt(float(np.mean(result.f_hat[m] ** 2)))
    if actor == 0.0:
        return 0.0
    lumped = math.sqrt(float(np.mean(result.lumped_hat[m] ** 2)))
    return actor / lumped if lumped > 0.0 else math.inf


def saturated_fraction(result: SimulationResult) -> float:
    """Share of ticks at which the plant clipped the torque at its effort limit."""
    return float(np.mean(result.saturated)) if result.n else 0.0


def summary(result: SimulationResult, window: float) -> dict:
    """The per-run metrics record written to metrics.json.

    Args:
        result: The run (one that did not diverge: :func:`run_record` takes either).
        window: The last seconds of the run the windowed metrics are taken over [s].

    Returns:
        A JSON-ready dict: the controller, the indices (``Mz``, ``mu``, ``sigma``), the
        torque's maximum, RMS and total variation, the actor's share, the estimate's
        relative error, the saturated fraction, per joint where they are per joint, with
        the joints' names, each field's unit and the window's start and end [s].

    Raises:
        ConfigError: a bad window (as :func:`tracking_indices`).
    """
    idx = tracking_indices(result, window)
    units = result_units(result)
    return {
        "controller": result.controller,
        **{k: v.tolist() for k, v in idx.items()},
        "tau_max": torque_max(result).tolist(),
        "torque_rms": torque_rms(result, window).tolist(),
        "torque_tv": torque_tv(result, window).tolist(),
        "roughness": roughness(result, window).tolist(),
        "actor_share": actor_share(result, window),
        "estimate_rel_rms": estimate_rel_rms(result, window).tolist(),
        "saturated_fraction": saturated_fraction(result),
        "joints": list(result.joint_names) or [f"joint {j + 1}" for j in range(result.nv)],
        "units": {k: [unit_of(u, q) for u in units] for k, q in FIELD_QUANTITY.items()}
        | {
            "torque_tv": [unit_of(u, "effort") + "/s" for u in units],
            "estimate_rel_rms": "1",
            "saturated_fraction": "1",
            "actor_share": "1",
        },
        "window": {"start_s": max(result.duration - window, 0.0), "end_s": result.duration},
    }


def with_roughness_ratios(records: dict[str, dict], baseline: str = "pd") -> dict[str, dict]:
    """Where ``baseline`` (pd) ran in the same setting and finished, each finished record
    of ``records`` (by run name) gains ``roughness_ratio`` (:func:`roughness_ratio`) and
    its unit; the records are changed in place and returned."""
    base = next(
        (r for r in records.values() if r.get("controller") == baseline and "error" not in r),
        None,
    )
    if base is None:
        return records
    for record in records.values():
        if "error" not in record and "roughness" in record:
            record["roughness_ratio"] = roughness_ratio(record, base)
            record.setdefault("units", {})["roughness_ratio"] = "1"
    return records


def with_tick_cost(record: dict, tick_cost_us: float) -> dict:
    """``record`` with the run's wall time per control tick [us] (and its unit), as the
    runner measured it around the loop (:func:`dobac_pin.studies.run`); a record of a run
    that diverged (an error, no indices) is left as it is. Returns the same dict."""
    if "error" not in record:
        record["tick_cost_us"] = float(tick_cost_us)
        record["units"]["tick_cost_us"] = "us"
    return record


def run_record(result: SimulationResult, window: float) -> dict:
    """What a run leaves in metrics.json, a batch and a sweep alike: its metrics, or for a
    run that diverged the error and its facts (no indices)."""
    if result.divergence is not None:
        return {
            "controller": result.controller,
            "error": result.divergence["message"],
            "divergence": dict(result.divergence),
        }
    return summary(result, window)

"""Defaults for an arm the paper never saw: reference, controller and plant from the model.

How each default is derived (README, "Defaults for any arm"):

* Reference: the paper's ramped sinusoid per joint about the home configuration, of
  amplitude ``min(amplitude, 45 % of the joint's range)`` (for prismatic joints the same
  fraction of the range only), centred so the whole swing stays ``margin`` inside the
  limits, at frequencies ``omega / (1 + spread j)`` so the joints do not move in lockstep.
* Controller: the paper's Sec. 4.1 gains. They are already scale-free: the law is
  u = M(q) (acceleration command), so k1, k2, a and beta are bandwidths [1/s] and the
  actor and observer work in acceleration units whatever the arm's size. What does
  depend on the arm is the cost r = z1' Q z1 + u' R u: R is normalised by the inertia,
  R_j = r_scale / M_jj(q_home)^2, so that u' R u weighs the commanded acceleration alike on
  a 1 kg and a 100 kg arm. The RBF centres and widths follow the reference's range (the
  actor normalisation of dobac_pin.controllers).
* Plant (the unknowns a real arm has): viscous and smoothed Coulomb friction and a
  sinusoidal disturbance, each a stated fraction of the joint's torque scale (its URDF
  effort limit, or, where none is given, its gravity and inertia torques at home).
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin

from .arm import Arm
from .config import DobacConfig
from .plant import Friction, PlantConfig, SinusoidalDisturbance
from .reference import MinimumJerk, RampedSine, Reference, reference_range


class ReferenceLimitWarning(UserWarning):
    """The reference leaves the URDF's joint position limits."""


class TorqueLimitWarning(UserWarning):
    """The arm cannot hold its home configuration within the URDF's effort limits."""


def joints_over_effort(arm: Arm, fraction: float = 0.9) -> list[tuple[str, float, float]]:
    """Joints whose gravity torque at home exceeds ``fraction`` of their effort limit:
    (name, |G_j(q_home)| [N m], effort limit [N m])."""
    g = np.abs(pin.computeGeneralizedGravity(arm.model, arm.data, arm.q_home))
    effort = np.asarray(arm.model.effortLimit, dtype=float)
    names = arm.joint_names
    return [(names[j], float(g[j]), float(effort[j])) for j in range(arm.nv)
            if 0 < effort[j] < 1e6 and g[j] > fraction * effort[j]]  # fmt: skip


def joint_swing(arm: Arm, amplitude: float = 0.3, margin: float = 0.05):
    """Per joint, the amplitude and the centre offset (bias) from home of a swing that stays
    ``margin`` inside the joint limits: amplitude ``min(amplitude, 45 % of the range)``
    (prismatic joints: 45 % of the range), at most 90 % of the half-range less margin."""
    lo, hi = arm.position_limits()
    home = arm.angles(arm.q_home)
    prismatic = arm.prismatic_mask()
    amp = np.full(arm.nv, float(amplitude))
    bias = np.zeros(arm.nv)
    for j in range(arm.nv):
        if not (np.isfinite(lo[j]) and np.isfinite(hi[j]) and hi[j] > lo[j]):
            continue  # continuous or unlimited joint: any amplitude fits
        m = min(margin, 0.1 * (hi[j] - lo[j]))  # a short joint (a finger) keeps 10 %
        room = max(0.0, (hi[j] - lo[j]) / 2 - m)
        amp[j] = min(0.45 * (hi[j] - lo[j]) if prismatic[j] else amplitude, 0.9 * room)
        centre = np.clip(home[j], lo[j] + m + amp[j], hi[j] - m - amp[j])
        bias[j] = centre - home[j]
    return amp, bias


def sine_for_arm(
    arm: Arm, amplitude: float = 0.3, omega: float = 3.14, spread: float = 0.15,
    margin: float = 0.05, ramp_time: float = 1.0,
) -> RampedSine:  # fmt: skip
    """The paper's ramped sinusoid generalised to every joint, inside the joint limits.

    amplitude [rad] (revolute; prismatic joints get 45 % of their range), omega [rad/s]
    for the first joint and omega / (1 + spread j) for joint j, margin [rad or m] kept
    from each limit.
    """
    amp, bias = joint_swing(arm, amplitude, margin)
    omegas = omega / (1.0 + spread * np.arange(arm.nv))
    return RampedSine(tuple(amp), tuple(omegas), (0.0,), tuple(bias), ramp_time, nv=arm.nv)


def minjerk_for_arm(
    arm: Arm, amplitude: float = 0.3, segment_time: float = 2.0, margin: float = 0.05
) -> MinimumJerk:
    """Minimum-jerk moves centre -> +swing -> centre -> -swing -> ..., inside the limits.

    The first move starts at home (the centre may be offset from home to fit the limits).
    """
    amp, bias = joint_swing(arm, amplitude, margin)
    points = [np.zeros(arm.nv), bias + amp, bias, bias - amp]
    return MinimumJerk(tuple(tuple(p) for p in points), segment_time, cyclic=True)


def check_reference_limits(arm: Arm, reference: Reference, duration: float) -> list[str]:
    """Warn (ReferenceLimitWarning) for each joint the reference takes outside its limits."""
    lo, hi = arm.position_limits()
    (s_lo, s_hi), _ = reference_range(reference, duration)
    home = arm.angles(arm.q_home)
    names = arm.joint_names
    out = []
    for j in range(arm.nv):
        if home[j] + s_lo[j] < lo[j] - 1e-9 or home[j] + s_hi[j] > hi[j] + 1e-9:
            msg = (
                f"the reference takes joint {names[j]!r} to [{home[j] + s_lo[j]:.3f}, "
                f"{home[j] + s_hi[j]:.3f}], outside its limits [{lo[j]:.3f}, {hi[j]:.3f}]"
            )
            warnings.warn(msg, ReferenceLimitWarning, stacklevel=2)
            out.append(msg)
    return out


def torque_scale(arm: Arm, acceleration: float = 10.0) -> np.ndarray:
    """Per joint, the torque a motion needs: |G(q_home)| + M_jj(q_home) * acceleration.

    acceleration [rad/s^2] is of the order the default reference asks (0.3 rad at
    3.14 rad/s gives 3 rad/s^2; 10 leaves room). Effort limits are not used: they say what
    the motor can give, not what the arm needs, and on small joints (fingers) they are
    orders of magnitude above it.
    """
    g = np.abs(pin.computeGeneralizedGravity(arm.model, arm.data, arm.q_home))
    return g + acceleration * np.diag(arm.mass_matrix(arm.q_home))


def controller_for_arm(arm: Arm, r_scale: float = 1.0, **changes) -> DobacConfig:
    """The paper's Sec. 4.1 gains with the input weight R normalised by the arm's inertia."""
    m_diag = np.diag(arm.mass_matrix(arm.q_home))
    R = tuple(float(r_scale / m**2) for m in m_diag)
    base = DobacConfig.paper_simulation()
    return base.replace(Q=(50.0,), R=R, **changes)


def plant_for_arm(
    arm: Arm, damping: float = 2.0, coulomb: float = 0.05, disturbance: float = 0.05,
    **changes,
) -> PlantConfig:  # fmt: skip
    """Friction and disturbance sized from the arm's own inertia and gravity.

    viscous_j = damping * M_jj(q_home) [N m s/rad]: a damping rate of ``damping`` [1/s],
    the order of the paper's arm (fd / M_jj = 1.5 and 5.6 /s), which keeps the plant's
    time constants far above the control period on any arm; Coulomb friction and the
    disturbance amplitude are fractions of the torque scale (:func:`torque_scale`);
    tau_d = disturbance * scale * sin(t + 0.7 j), a slow load that differs per joint.
    """
    scale = torque_scale(arm)
    m_diag = np.diag(arm.mass_matrix(arm.q_home))
    phases = 0.7 * np.arange(arm.nv)
    return PlantConfig(
        friction=Friction(viscous=tuple(damping * m_diag), coulomb=tuple(coulomb * scale)),
        disturbance=SinusoidalDisturbance(
            amplitude=tuple(disturbance * scale), omega=(1.0,), phase=tuple(phases)
        ),
        **changes,
    )

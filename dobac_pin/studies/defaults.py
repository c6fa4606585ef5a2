"""Defaults for an arm the paper never saw: reference, controller and plant from the model.

How each default is derived (docs/defaults.md):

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
  actor normalisation of dobac_pin.control.dobac).
* Plant (the unknowns a real arm has): viscous friction from the joint's inertia, and
  smoothed Coulomb friction and a sinusoidal disturbance, each a stated fraction of the
  joint's torque scale, its gravity and inertia torques at home (:func:`torque_scale`;
  effort limits say what a motor can give, not what the arm needs).
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin

from ..control.config import DobacConfig
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..model.loader import BUILTIN_URDFS
from ..plant.config import Friction, PlantConfig, SinusoidalDisturbance
from .presets import STUDIES
from .spec import ArmSource, RunSpec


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


def defaults_for(arm: Arm, source: ArmSource | None = None) -> RunSpec:
    """A run specification derived from the arm's model (never the paper's studies: see
    :func:`spec_for`). An arm that cannot hold its home pose within its effort limits
    gets a :class:`TorqueLimitWarning` and runs without limits."""
    over = joints_over_effort(arm)
    if over:
        name, g, effort = over[0]
        warnings.warn(
            f"{arm.name} cannot hold its home configuration within the URDF's effort "
            f"limits (joint {name!r} needs {g:.3g} N m against {effort:.3g} N m"
            + (f", and {len(over) - 1} more" if len(over) > 1 else "")
            + "): torque limits are off for this run; give another home pose to keep them "
            "(--q-home VALUES or mid, [arm] q_home in a TOML file, load_arm(q_home=...))",
            TorqueLimitWarning, stacklevel=2,
        )  # fmt: skip
    limits = not over
    return RunSpec(controller_for_arm(arm, torque_limits=limits),
                   plant_for_arm(arm, torque_limits=limits), arm=source)  # fmt: skip


def spec_for(source: ArmSource, arm: Arm, study: str | None = None) -> RunSpec:
    """What to run on an arm, chosen by what the user asked for: the paper's study for a
    shipped paper arm asked for by its name (``two_link_planar``, ``single_link``) with no
    joint locked, or an explicit ``study``; otherwise defaults derived from the model.

    A URDF file of the same name given by path is not the paper's arm: it gets defaults.
    """
    if study is not None:
        if study not in STUDIES:
            raise ConfigError("study", study, f"must be one of {', '.join(STUDIES)}")
        spec = STUDIES[study]()
        if source.robot != spec.arm.robot or source.lock or source.q_home is not None:
            raise ConfigError("study", study, f"is defined on the shipped arm {spec.arm.robot!r} "
                              "with no joint locked, at its own home pose")  # fmt: skip
        return spec
    if source.robot in BUILTIN_URDFS and not source.lock and source.q_home is None:
        return STUDIES["paper_simulation" if source.robot == "two_link_planar" else "paper_payload"]()
    return defaults_for(arm, source)

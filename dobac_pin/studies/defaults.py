"""Defaults for an arm the paper never saw: reference, controller and plant from the model.

How each default is derived (docs/defaults.md):

* Reference: the paper's ramped sinusoid per joint about the home configuration, of
  amplitude ``min(amplitude, 45 % of the joint's range)`` (for prismatic joints the same
  fraction of the range only), centred so the whole swing stays ``margin`` inside the
  limits, at frequencies ``omega / (1 + spread j)`` so the joints do not move in lockstep.
* Controllers: the law of Sec. 4.1 (k1 = 30, k2 = 10 /s, dt = 0.5 ms) for every
  controller, and each controller's gains by its gains class's rule
  (``REGISTRY[name].gains.for_arm(arm, law)``, stated field by field in their ``rule``
  and in docs/defaults.md). The law is u = M(q) (acceleration command), so the gains are
  bandwidths [1/s] and rates in acceleration units whatever the arm's size: the observers
  scale with the law's bandwidth k1 + k2, DOBAC's actor gains give the actor most of the
  lumped term (the composite update's share (ka3 / beta) / (ka1 + ka3 / beta)), and what
  depends on the arm is DOBAC's cost r = z1' Q z1 + u' R u: R_j = r_scale / M_jj(q_home)^2,
  so that u' R u weighs the commanded acceleration alike on a 1 kg and a 100 kg arm.
* Plant (the unknowns a real arm has): viscous friction from the joint's inertia, and
  smoothed Coulomb friction and a sinusoidal disturbance, each a stated fraction of the
  joint's torque scale, its gravity and inertia torques at home (:func:`torque_scale`;
  effort limits say what a motor can give, not what the arm needs).
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..control.config import LawConfig
from ..control.gains import Gains
from ..control.registry import REGISTRY
from ..exceptions import ConfigError, shown
from ..model.arm import Arm
from ..model.loader import BUILTIN_URDFS
from ..plant.config import Friction, PlantConfig, SinusoidalDisturbance
from .presets import STUDIES
from .references import ReferenceSpec
from .spec import ArmSource, RunSpec


class TorqueLimitWarning(UserWarning):
    """The arm cannot hold its home configuration within the URDF's effort limits."""


def joints_over_effort(arm: Arm, fraction: float = 0.9) -> list[tuple[str, float, float]]:
    """Joints whose gravity torque at home exceeds ``fraction`` of their effort limit:
    (name, |G_j(q_home)| [N m], effort limit [N m])."""
    g = np.abs(pin.computeGeneralizedGravity(arm.model, arm.data, arm.q_home))
    effort = np.asarray(arm.model.effortLimit, dtype=float)
    names = arm.joint_names
    return [
        (names[j], float(g[j]), float(effort[j]))
        for j in range(arm.nv)
        if 0 < effort[j] < 1e6 and g[j] > fraction * effort[j]
    ]


def torque_scale(arm: Arm, acceleration: float = 10.0) -> np.ndarray:
    """Per joint, the torque a motion needs: |G(q_home)| + M_jj(q_home) * acceleration.

    acceleration [rad/s^2] is of the order the default reference asks (0.3 rad at
    3.14 rad/s gives 3 rad/s^2; 10 leaves room). Effort limits are not used: they say what
    the motor can give, not what the arm needs, and on small joints (fingers) they are
    orders of magnitude above it.
    """
    g = np.abs(pin.computeGeneralizedGravity(arm.model, arm.data, arm.q_home))
    return g + acceleration * np.diag(arm.mass_matrix(arm.q_home))


def law_for_arm(arm: Arm, **changes) -> LawConfig:
    """The law of Sec. 4.1 (k1 = 30, k2 = 10 /s, dt = 0.5 ms): scale-free, any arm's."""
    return LawConfig.paper_simulation().replace(**changes)


def gains_for_arm(arm: Arm, law: LawConfig, r_scale: float = 1.0) -> dict[str, Gains]:
    """Every registered controller's gains on ``arm`` under ``law``, by its gains class's
    rule; DOBAC's input weight R scaled by ``r_scale``."""
    gains = {name: entry.default_gains(arm, law) for name, entry in REGISTRY.items()}
    for name, value in gains.items():
        if hasattr(value, "R"):
            gains[name] = value.replace(R=tuple(r_scale * r for r in value.R))
    return gains


# The fastest damping mode the default viscous friction may give the plant [1/s]: 0.2 / dt
# at the default period of 0.5 ms, well inside RK4's real stability bound (h lambda < 2.785),
# and still inside it up to dt = 7 ms (docs/defaults.md#viscous-friction-and-stiffness).
MAX_DAMPING_RATE = 400.0


def damping_rates(arm: Arm, viscous) -> np.ndarray:
    """The plant's damping rates [1/s] at q_home under a diagonal viscous friction B:
    the generalised eigenvalues of (B, M(q_home)), those of M^-1 B, in ascending order.
    An explicit integrator of step h is stable on them while h max(rates) stays inside
    its real stability bound (2.785 for RK4)."""
    return _fastest_rate(arm)(viscous, everything=True)


def _fastest_rate(arm: Arm):
    """rate(b): the largest generalised eigenvalue of (diag(b), M(q_home)), with the
    Cholesky factor M = L L' computed once: the eigenvalues of L^-1 diag(b) L^-T."""
    l_inv = np.linalg.inv(np.linalg.cholesky(arm.mass_matrix(arm.q_home)))
    n = arm.nv

    def rate(b, everything=False):
        b = np.broadcast_to(np.asarray(b, dtype=float), (n,))
        c = (l_inv * b) @ l_inv.T
        if everything:
            return scipy.linalg.eigh(c, eigvals_only=True)
        return float(scipy.linalg.eigh(c, eigvals_only=True, subset_by_index=(n - 1, n - 1))[0])

    return rate


def default_viscous(
    arm: Arm, damping: float = 2.0, max_rate: float = MAX_DAMPING_RATE
) -> np.ndarray:
    """The default viscous friction [N m s/rad] per joint.

    ``damping * M_jj(q_home)``: a damping rate of ``damping`` [1/s] per joint, unless the
    arm is so ill-conditioned (a long chain of light links) that this makes a plant
    damping mode faster than ``max_rate`` [1/s]; then each joint's friction is capped at
    ``damping * c * m_j``, with m_j = 1 / (M^-1)_jj the inertia the joint feels when every
    other joint is free, and c the largest factor (found by bisection, to 0.1 %) that keeps
    the fastest mode within ``max_rate``. Joints whose friction is under the cap keep it.
    """
    rate = _fastest_rate(arm)
    m_diag = np.diag(arm.mass_matrix(arm.q_home))
    viscous = damping * m_diag
    if rate(viscous) <= max_rate:
        return viscous
    m_free = 1.0 / np.diag(arm.minverse(arm.q_home))
    capped = lambda c: damping * np.minimum(m_diag, c * m_free)  # noqa: E731
    lo, hi = 1.0, float(np.max(m_diag / m_free))  # hi: no joint capped, too fast
    while rate(capped(lo)) > max_rate:  # the rate at c is at most damping nv c
        lo, hi = lo / 4.0, lo
    while hi > 1.001 * lo:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if rate(capped(mid)) <= max_rate else (lo, mid)
    return capped(lo)


def plant_for_arm(
    arm: Arm,
    damping: float = 2.0,
    coulomb: float = 0.05,
    disturbance: float = 0.05,
    **changes,
) -> PlantConfig:
    """Friction and disturbance sized from the arm's own inertia and gravity.

    viscous_j = damping * M_jj(q_home) [N m s/rad]: a damping rate of ``damping`` [1/s],
    the order of the paper's arm (fd / M_jj = 1.5 and 5.6 /s), capped on ill-conditioned
    arms so that the plant's fastest damping mode stays within ``MAX_DAMPING_RATE``
    (:func:`default_viscous`); Coulomb friction and the disturbance amplitude are
    fractions of the torque scale (:func:`torque_scale`), scaled down on a joint by the
    same factor as its viscous friction (a torque M_jj-sized is as much too large for
    a joint that feels far less inertia); tau_d = disturbance * scale * sin(t + 0.7 j), a
    slow load that differs per joint.
    """
    viscous = default_viscous(arm, damping)
    scale = torque_scale(arm) * viscous / (damping * np.diag(arm.mass_matrix(arm.q_home)))
    phases = 0.7 * np.arange(arm.nv)
    return PlantConfig(
        friction=Friction(viscous=tuple(viscous), coulomb=tuple(coulomb * scale)),
        disturbance=SinusoidalDisturbance(
            amplitude=tuple(disturbance * scale), omega=(1.0,), phase=tuple(phases)
        ),
        **changes,
    )


# The default reference swings every joint 0.3 rad; along a deep serial chain the swings
# add up (30 joints: 9 rad of curl, 200 joints: 60 rad) and the whole-chain motion whips
# the light end beyond any velocity bound under pd and DOBAC alike (a 200-joint chain of
# 5 cm links does, 0.7 s into the run, at any control period). The swing summed along the
# deepest chain of joints is kept at most SWING_BUDGET [rad]: the example-robot-data arms
# (at most 15 joints deep, Tiago) keep 0.3 rad.
SWING_BUDGET = 5.0


def chain_depth(arm: Arm) -> int:
    """The number of moving coordinates on the longest path from the base to a leaf."""
    model = arm.model
    depth = [0] * model.njoints
    for jid in range(1, model.njoints):
        depth[jid] = depth[model.parents[jid]] + model.joints[jid].nv
    return max(depth)


def default_amplitude(arm: Arm, amplitude: float = 0.3) -> float:
    """The default reference amplitude [rad]: ``amplitude``, or less on a chain deeper
    than ``SWING_BUDGET / amplitude`` joints, so the swings sum to SWING_BUDGET."""
    return min(amplitude, SWING_BUDGET / chain_depth(arm))


def defaults_for(arm: Arm, source: ArmSource | None = None) -> RunSpec:
    """A run specification derived from the arm's model (never the paper's studies: see
    :func:`spec_for`). An arm that cannot hold its home pose within its effort limits
    gets a :class:`TorqueLimitWarning` and runs without limits."""
    over = joints_over_effort(arm)
    if over:
        name, g, effort = over[0]
        warnings.warn(
            f"{arm.name} cannot hold its home configuration within the URDF's effort "
            f"limits (joint {shown(name)} needs {g:.3g} N m against {effort:.3g} N m"
            + (f", and {len(over) - 1} more" if len(over) > 1 else "")
            + "): torque limits are off for this run; give another home pose to keep them "
            "(--q-home VALUES or mid, [arm] q_home in a TOML file, load_arm(q_home=...))",
            TorqueLimitWarning,
            stacklevel=2,
        )
    limits = not over
    amplitude = default_amplitude(arm)
    reference = None if amplitude == 0.3 else ReferenceSpec("sine", {"amplitude": amplitude})
    law = law_for_arm(arm, torque_limits=limits)
    return RunSpec(
        law=law,
        gains=gains_for_arm(arm, law),
        plant=plant_for_arm(arm, torque_limits=limits),
        reference=reference,
        arm=source,
    )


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
            raise ConfigError(
                "study",
                study,
                f"is defined on the shipped arm {shown(spec.arm.robot)} "
                "with no joint locked, at its own home pose",
            )
        return spec
    if source.robot in BUILTIN_URDFS and not source.lock and source.q_home is None:
        return STUDIES[
            "paper_simulation" if source.robot == "two_link_planar" else "paper_payload"
        ]()
    return defaults_for(arm, source)

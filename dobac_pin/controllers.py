"""Controllers 1 and 2 of Liang et al. (2023) and two baselines, in one interface.

All four share the filtered-error control law, Eqs. (3) and (8):

    z1 = q - yr,   z2 = z1' + k1 z1,
    u  = g^-1 (yr'' - k1 z1' - k2 z2 - lumped_hat),   g^-1 = M(q) of the nominal model

and differ only in ``lumped_hat``, their estimate of the unknown term f + d:

    controller1 (alias dobac)  f_hat + xi_hat: actor-critic plus disturbance observer
    controller2 (alias ac)     f_hat: the same actor-critic without the observer
    pd                         0: the feedback law alone
    oracle                     the true f + d, from the plant (the best the law can do)

A controller sees only the measured state (q, v) and the reference; the oracle alone is
handed the plant's inverse dynamics, by definition.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .actor import Actor
from .arm import Arm
from .config import DobacConfig, broadcast
from .critic import Critic
from .estimator import SerialParallelEstimator
from .exceptions import ControllerNotFound
from .observer import DisturbanceObserver
from .rbf import GaussianRbf, rbf_centers
from .reference import Reference, ReferenceSample, reference_range

CONTROLLERS = ("controller1", "controller2", "pd", "oracle")
ALIASES = {"dobac": "controller1", "ac": "controller2"}


def canonical_name(name: str) -> str:
    name = ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise ControllerNotFound(name, [*CONTROLLERS, *ALIASES])
    return name


class TrackingController:
    """The filtered-error law shared by every controller; subclasses give lumped_hat."""

    name = "tracking"

    def __init__(self, arm: Arm, config: DobacConfig) -> None:
        self.arm = arm
        self.config = config
        self.dt = config.dt
        self.nv = arm.nv
        self._zero = np.zeros(arm.nv)
        self.f_hat = self._zero
        self.xi_hat = self._zero
        self.value = 0.0
        effort = np.asarray(arm.model.effortLimit, dtype=float)
        limited = (effort > 0) & (effort < 1e6) if config.torque_limits else np.zeros(arm.nv, bool)
        self.effort_limit = np.where(limited, effort, np.inf)
        self.limited = bool(limited.any())
        self.u_demand = self._zero  # the unclipped command of the last tick

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.f_hat = self.xi_hat = self._zero
        self.value = 0.0

    @property
    def lumped_hat(self) -> np.ndarray:
        return self.f_hat + self.xi_hat

    def weight_norms(self) -> tuple[float, float]:
        return 0.0, 0.0

    def errors(self, q: np.ndarray, v: np.ndarray, ref: ReferenceSample):
        """z1 (tangent space, so continuous joints are right), z1' and z2, Eq. (3)."""
        q_ref = self.arm.configuration(ref.s)
        z1 = self.arm.difference(q_ref, q)
        z1_dot = v - ref.s_dot
        return z1, z1_dot, z1_dot + self.config.k1 * z1

    def feedback(self, ref: ReferenceSample, z1_dot: np.ndarray, z2: np.ndarray) -> np.ndarray:
        """yr'' - k1 z1' - k2 z2: the acceleration the law asks for before compensation."""
        return ref.s_ddot - self.config.k1 * z1_dot - self.config.k2 * z2

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """u clipped at the nominal model's effort limits (if the config asks)."""
        self.u_demand = u
        return np.clip(u, -self.effort_limit, self.effort_limit) if self.limited else u

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        """The torque to hold over [t, t + dt]; advances the internal states by dt."""
        _, z1_dot, z2 = self.errors(q, v, ref)
        return self.saturate(self.arm.mass_matrix(q) @ self.feedback(ref, z1_dot, z2))


class PdController(TrackingController):
    """The feedback law with f_hat = xi_hat = 0."""

    name = "pd"


class OracleController(TrackingController):
    """The law fed the true lumped term: u such that the true plant's v' equals the command.

    With the command w = yr'' - k1 z1' - k2 z2, the true f + d at the held torque makes
    v' = w exactly: u = RNEA_true(q, v, w) + F(v) + tau_d(t), and then lumped_hat =
    w - g u is the truth.
    """

    name = "oracle"

    def __init__(
        self,
        arm: Arm,
        config: DobacConfig,
        inverse_dynamics: Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        super().__init__(arm, config)
        self.inverse_dynamics = inverse_dynamics

    def compute(self, t, q, v, ref):
        _, z1_dot, z2 = self.errors(q, v, ref)
        w = self.feedback(ref, z1_dot, z2)
        u = self.saturate(self.inverse_dynamics(t, q, v, w))
        self.f_hat = w - self.arm.minverse(q) @ u
        return u


class DobacController(TrackingController):
    """Controller 1 (``observer=True``) or Controller 2 (``observer=False``), DOBAC.md Sec. 2."""

    def __init__(
        self,
        arm: Arm,
        config: DobacConfig,
        actor_offset: np.ndarray,
        actor_scale: np.ndarray,
        observer: bool = True,
    ) -> None:
        super().__init__(arm, config)
        nv = arm.nv
        self.name = "controller1" if observer else "controller2"
        c = config
        actor_rbf = GaussianRbf(
            rbf_centers(c.actor_rbf.n_nodes, 2 * nv, c.actor_rbf.layout, c.actor_rbf.seed),
            c.actor_rbf.width, actor_offset, actor_scale,
        )  # fmt: skip
        critic_rbf = GaussianRbf(
            rbf_centers(c.critic_rbf.n_nodes, nv, c.critic_rbf.layout, c.critic_rbf.seed),
            c.critic_rbf.width, np.zeros(nv), np.full(nv, c.critic_scale),
        )  # fmt: skip
        self.actor = Actor(actor_rbf, nv, c.ka1, c.ka2, c.ka3, broadcast(c.K_V, nv, "K_V"))
        self.critic = Critic(
            critic_rbf, broadcast(c.Q, nv, "Q"), broadcast(c.R, nv, "R"), c.gamma, c.kc1, c.kc2
        )
        self.estimator = SerialParallelEstimator(c.beta, nv)
        self.observer = DisturbanceObserver(c.a, nv) if observer else None

    def reset(self, t, q, v):
        super().reset(t, q, v)
        self.actor.reset()
        self.critic.reset()
        self.estimator.reset(v)
        if self.observer is not None:
            self.observer.reset(v)

    def weight_norms(self) -> tuple[float, float]:
        return float(np.linalg.norm(self.actor.Wa)), float(np.linalg.norm(self.critic.Wc))

    def compute(self, t, q, v, ref):
        dt = self.dt
        z1, z1_dot, z2 = self.errors(q, v, ref)
        phi_a = self.actor.features(np.concatenate((self.arm.coordinates(q), v)))
        self.f_hat = self.actor.output(phi_a)  # Eq. (17)
        self.xi_hat = self.observer.estimate(v) if self.observer is not None else self._zero
        gu = self.feedback(ref, z1_dot, z2) - self.f_hat - self.xi_hat  # g u, Eq. (8)
        u_demand = self.arm.mass_matrix(q) @ gu
        u = self.saturate(u_demand)
        if u is not u_demand and np.any(u != u_demand):  # anti-windup: what is applied
            gu = gu + self.arm.minverse(q) @ (u - u_demand)
        # Learning and estimation, all from the values at this tick (explicit Euler).
        self.value, K = self.critic.evaluate(z1, z1_dot)  # Eqs. (12)-(15)
        x2_tilde = self.estimator.error(v)
        self.actor.update(phi_a, self.value, x2_tilde, dt)  # Eq. (22)
        self.critic.update(self.critic.cost(z1, u), K, dt)  # Eq. (16)
        self.estimator.update(v, gu, self.f_hat + self.xi_hat, dt)  # Eq. (20)
        if self.observer is not None:
            self.observer.update(v, self.f_hat, gu, dt)  # Eq. (7)
        return u


def actor_normalisation(
    config: DobacConfig, reference: Reference, duration: float
) -> tuple[np.ndarray, np.ndarray]:
    """Offset and scale of the actor input [s; s_dot] from the range the reference visits."""
    (s_lo, s_hi), (sd_lo, sd_hi) = reference_range(reference, duration)
    grow = 1.0 + config.actor_margin
    offset = np.concatenate(((s_lo + s_hi) / 2, (sd_lo + sd_hi) / 2))
    scale = np.concatenate(
        (
            np.maximum(grow * (s_hi - s_lo) / 2, config.min_angle_scale),
            np.maximum(grow * (sd_hi - sd_lo) / 2, config.min_rate_scale),
        )
    )
    return offset, scale


def make_controller(
    name: str,
    arm: Arm,
    config: DobacConfig,
    reference: Reference,
    duration: float,
    plant=None,
) -> TrackingController:
    """Build a controller by name: controller1/dobac, controller2/ac, pd or oracle."""
    name = canonical_name(name)
    if name == "pd":
        return PdController(arm, config)
    if name == "oracle":
        if plant is None:
            raise ValueError("the oracle controller needs the plant (its inverse dynamics)")
        return OracleController(arm, config, plant.inverse_dynamics)
    offset, scale = actor_normalisation(config, reference, duration)
    # The actor's input is [q - q_home; v]; the reference is already about q_home.
    return DobacController(arm, config, offset, scale, observer=(name == "controller1"))

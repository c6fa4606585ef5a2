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
import pinocchio as pin
from numba import njit

from .actor import Actor, actor_output, actor_update
from .arm import NOT_POSITIVE_DEFINITE, SOLVED, Arm, spd_solve
from .buffers import rebind
from .config import DobacConfig, broadcast
from .critic import Critic, critic_cost, critic_evaluate, critic_update
from .estimator import SerialParallelEstimator, estimator_update
from .exceptions import ControllerNotFound, ModelError
from .observer import DisturbanceObserver, observer_estimate, observer_update
from .rbf import GaussianRbf, rbf_centers, rbf_features, rbf_features_jacobian
from .reference import Reference, ReferenceSample, reference_range

CONTROLLERS = ("controller1", "controller2", "pd", "oracle")
ALIASES = {"dobac": "controller1", "ac": "controller2"}


def canonical_name(name: str) -> str:
    name = ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise ControllerNotFound(name, [*CONTROLLERS, *ALIASES])
    return name


class FixedAttribute:
    """An attribute set once, in ``__init__``; rebinding it raises (a data descriptor,
    so other attributes keep Python's fast assignment path)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name, self.slot = name, "_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return obj.__dict__[self.slot]

    def __set__(self, obj, value) -> None:
        if self.slot in obj.__dict__:
            raise AttributeError(
                f"{type(obj).__name__}.{self.name} is fixed at construction (the compiled "
                "step packs it); build a new controller, e.g. from config.replace(...)"
            )
        obj.__dict__[self.slot] = value


class TrackingController:
    """The filtered-error law shared by every controller; subclasses give lumped_hat.

    Each tick leaves its diagnostics in ``out`` = [u, u_demand, f_hat, xi_hat, z1, V,
    |Wa|, |Wc|] (u the torque returned, u_demand before saturation), which the
    simulation logs in one copy; ``M`` is the nominal mass matrix at the tick (its upper
    triangle is what counts: the compiled step keeps pin.crba's raw output).

    The arm, config, period and effort limits are fixed at construction (the compiled
    step packs them): rebinding one raises; build a new controller instead.
    """

    name = "tracking"
    arm = FixedAttribute()
    config = FixedAttribute()
    dt = FixedAttribute()
    nv = FixedAttribute()
    effort_limit = FixedAttribute()
    limited = FixedAttribute()

    def __init__(self, arm: Arm, config: DobacConfig) -> None:
        self.arm = arm
        self.config = config
        self.dt = config.dt
        self.nv = nv = arm.nv
        effort = np.asarray(arm.model.effortLimit, dtype=float)
        limited = (effort > 0) & (effort < 1e6) if config.torque_limits else np.zeros(nv, bool)
        self.effort_limit = np.where(limited, effort, np.inf)
        self.effort_limit.flags.writeable = False
        self.limited = bool(limited.any())
        self.out = np.zeros(out_size(nv))
        self.M = np.eye(nv)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.out[:] = 0.0

    def _part(self, i: int) -> np.ndarray:
        return self.out[i * self.nv : (i + 1) * self.nv].copy()

    @property
    def u_demand(self) -> np.ndarray:
        """The command of the last tick before saturation."""
        return self._part(1)

    @property
    def f_hat(self) -> np.ndarray:
        return self._part(2)

    @property
    def xi_hat(self) -> np.ndarray:
        return self._part(3)

    @property
    def lumped_hat(self) -> np.ndarray:
        return self._part(2) + self._part(3)

    @property
    def value(self) -> float:
        return float(self.out[5 * self.nv])

    def weight_norms(self) -> tuple[float, float]:
        return float(self.out[5 * self.nv + 1]), float(self.out[5 * self.nv + 2])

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
        """u clipped at the nominal model's effort limits (if the config asks); both kept."""
        nv = self.nv
        self.out[nv : 2 * nv] = u
        if self.limited:
            u = np.clip(u, -self.effort_limit, self.effort_limit)
        self.out[:nv] = u
        return u

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        """The torque to hold over [t, t + dt]; advances the internal states by dt."""
        z1, z1_dot, z2 = self.errors(q, v, ref)
        self.out[4 * self.nv : 5 * self.nv] = z1
        self.M = self.arm.mass_matrix(q)
        return self.saturate(self.M @ self.feedback(ref, z1_dot, z2))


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
        z1, z1_dot, z2 = self.errors(q, v, ref)
        w = self.feedback(ref, z1_dot, z2)
        u = self.saturate(self.inverse_dynamics(t, q, v, w))
        nv = self.nv
        self.M = self.arm.mass_matrix(q)
        self.out[2 * nv : 3 * nv] = w - np.linalg.solve(self.M, u)
        self.out[4 * nv : 5 * nv] = z1
        return u


# Layout of the gains vector G and the per-joint rows J of the compiled step.
G_K1, G_K2, G_A, G_BETA, G_KC1, G_KC2, G_KA1, G_KA2, G_KA3, G_GAMMA, G_DT = range(11)
G_INV_B2_ACTOR, G_INV_B2_CRITIC, G_OBSERVER, G_LIMITED, G_NA, G_NC, G_SIZE = range(11, 18)
J_Q, J_R, J_KV, J_LIMIT, J_QHOME, J_SIZE = range(6)


@njit(cache=True)
def unpack_parameters(P, nv):
    """Views of the packed constants P = [G, J, Ca, Oa, Cc, Oc] (see pack_parameters):
    G, the rows of J, the actor's centres, offset and scale, the critic's likewise.
    1-D slices are free in compiled code; each reshape costs ~30 ns, so only the two
    centre matrices are reshaped."""
    n_a, n_c = int(P[G_NA]), int(P[G_NC])
    o = G_SIZE
    J = P[o : o + J_SIZE * nv]
    o += J_SIZE * nv
    Ca = P[o : o + n_a * 2 * nv].reshape((n_a, 2 * nv))
    o += n_a * 2 * nv
    oa, sa = P[o : o + 2 * nv], P[o + 2 * nv : o + 4 * nv]
    o += 4 * nv
    Cc = P[o : o + n_c * nv].reshape((n_c, nv))
    o += n_c * nv
    oc, sc = P[o : o + nv], P[o + nv : o + 2 * nv]
    return P[:G_SIZE], J, Ca, oa, sa, Cc, oc, sc


def pack_parameters(G, J, Ca, Oa, Cc, Oc) -> np.ndarray:
    return np.concatenate([np.ravel(x) for x in (G, J, Ca, Oa, Cc, Oc)])


def state_size(n_a: int, n_c: int, nv: int) -> int:
    """Length of the state buffer X of a controller (see :func:`unpack_state`)."""
    work = 8 * nv + n_a + 2 * n_c + n_c * nv + nv * nv
    return state_out(n_a, n_c, nv) + out_size(nv) + work


@njit(cache=True)
def out_size(nv):
    """Length of a controller's ``out`` = [u, u_demand, f_hat, xi_hat, z1, V, |Wa|, |Wc|]."""
    return 5 * nv + 3


@njit(cache=True)
def state_out(n_a, n_c, nv):
    """Offset of ``out`` in the state buffer (see :func:`unpack_state`)."""
    return n_a * nv + n_c + 2 * nv


@njit(cache=True)
def unpack_state(X, n_a, n_c, nv):
    """Views of the state buffer X = [Wa, Wc, h, x2_hat, out, work]: the actor's and
    critic's weights, the observer's and estimator's states, the tick's diagnostics
    ``out`` = [u, u_demand, f_hat, xi_hat, z1, V, |Wa|, |Wc|] and the step's scratch."""
    o = n_a * nv
    Wa = X[:o].reshape((n_a, nv))
    Wc = X[o : o + n_c]
    o += n_c
    h = X[o : o + nv]
    x2_hat = X[o + nv : o + 2 * nv]
    o = state_out(n_a, n_c, nv)
    n_out = out_size(nv)
    return Wa, Wc, h, x2_hat, X[o : o + n_out], X[o + n_out :]


@njit(cache=True)
def dobac_step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick of Controller 1 (G[G_OBSERVER] = 1) or 2 (= 0): DOBAC.md Sec. 2.

    P holds the constants (gains, RBF layers), X the state, advanced in place (see
    unpack_parameters and unpack_state); M is the nominal mass matrix, of which only the
    upper triangle is read (pin.crba's output).

    From the measured (q, v) and the reference (s, s', s'') to the torque, with the
    actor, critic, estimator and observer advanced over one period (explicit Euler).
    q - q_home must be the joint coordinates (revolute and prismatic joints); for other
    joints the caller passes coordinates and a shifted s (see DobacController.compute).
    The torque and the diagnostics are left in ``out`` (a view of X).
    """
    nv = v.shape[0]
    G, J, Ca, oa, sa, Cc, oc, sc = unpack_parameters(P, nv)
    n_a, n_c = Ca.shape[0], Cc.shape[0]
    Wa, Wc, h, x2_hat, out, work = unpack_state(X, n_a, n_c, nv)
    k1, k2, dt = G[G_K1], G[G_K2], G[G_DT]
    u = out[0:nv]
    u_demand = out[nv : 2 * nv]
    f_hat = out[2 * nv : 3 * nv]
    xi_hat = out[3 * nv : 4 * nv]
    z1 = out[4 * nv : 5 * nv]
    xa = work[0 : 2 * nv]
    z1_dot = work[2 * nv : 3 * nv]
    gu = work[3 * nv : 4 * nv]
    x2_tilde = work[4 * nv : 5 * nv]
    lumped = work[5 * nv : 6 * nv]
    du = work[6 * nv : 7 * nv]
    dgu = work[7 * nv : 8 * nv]
    o = 8 * nv
    phi_a = work[o : o + n_a]
    phi_c = work[o + n_a : o + n_a + n_c]
    K = work[o + n_a + n_c : o + n_a + 2 * n_c]
    o += n_a + 2 * n_c
    jac_c = work[o : o + n_c * nv].reshape((n_c, nv))
    o += n_c * nv
    # Filtered errors, Eq. (3), and the actor's input [q - q_home; v].
    for j in range(nv):
        x = q[j] - J[J_QHOME * nv + j]
        z1[j] = x - s[j]
        z1_dot[j] = v[j] - s_dot[j]
        xa[j] = x
        xa[nv + j] = v[j]
    # Actor, Eqs. (5), (17); observer estimate, Eq. (7).
    rbf_features(xa, oa, sa, Ca, G[G_INV_B2_ACTOR], phi_a)
    actor_output(Wa, phi_a, f_hat)
    if G[G_OBSERVER] > 0.0:
        observer_estimate(h, v, G[G_A], xi_hat)
    else:
        xi_hat[:] = 0.0
    # Control law, Eq. (8): g u = yr'' - k1 z1' - k2 z2 - f_hat - xi_hat, u = M (g u).
    for j in range(nv):
        gu[j] = s_ddot[j] - k1 * z1_dot[j] - k2 * (z1_dot[j] + k1 * z1[j]) - f_hat[j] - xi_hat[j]
    for i in range(nv):  # M holds its upper triangle only (as pin.crba fills it)
        acc = 0.0
        for j in range(nv):
            acc += (M[i, j] if j >= i else M[j, i]) * gu[j]
        u_demand[i] = acc
        u[i] = acc
    if G[G_LIMITED] > 0.0:  # saturation; the observer and estimator see what is applied
        clipped = False
        for j in range(nv):
            lim = J[J_LIMIT * nv + j]
            if u[j] > lim:
                u[j] = lim
                clipped = True
            elif u[j] < -lim:
                u[j] = -lim
                clipped = True
        if clipped:  # anti-windup: g u of the applied torque, g (u - u_demand) added
            for j in range(nv):
                du[j] = u[j] - u_demand[j]
            status = spd_solve(M, du, work[o : o + nv * nv].reshape((nv, nv)), dgu)
            if status == NOT_POSITIVE_DEFINITE:
                raise ModelError("the nominal mass matrix is not positive definite")
            if status == SOLVED:  # (not for a non-finite demand: the run is diverging)
                for j in range(nv):
                    gu[j] += dgu[j]
    # Critic, Eqs. (11)-(15), on xc = z1 (offset and scale in oc, sc).
    rbf_features_jacobian(z1, oc, sc, Cc, G[G_INV_B2_CRITIC], phi_c, jac_c)
    value = critic_evaluate(Wc, phi_c, jac_c, z1_dot, G[G_GAMMA], K)
    # Learning and estimation, all from this tick's values.
    for j in range(nv):
        x2_tilde[j] = x2_hat[j] - v[j]
        lumped[j] = f_hat[j] + xi_hat[j]
    K_V = J[J_KV * nv : (J_KV + 1) * nv]
    Q, R = J[J_Q * nv : (J_Q + 1) * nv], J[J_R * nv : (J_R + 1) * nv]
    actor_update(Wa, phi_a, value, x2_tilde, K_V, G[G_KA1], G[G_KA2], G[G_KA3], dt)  # (22)
    critic_update(Wc, critic_cost(z1, u, Q, R), K, G[G_KC1], G[G_KC2], dt)  # (16)
    estimator_update(x2_hat, v, gu, lumped, G[G_BETA], dt)  # Eq. (20)
    if G[G_OBSERVER] > 0.0:
        observer_update(h, v, f_hat, gu, G[G_A], dt)  # Eq. (7)
    wa2 = 0.0
    for i in range(n_a):
        for j in range(nv):
            wa2 += Wa[i, j] * Wa[i, j]
    wc2 = 0.0
    for i in range(n_c):
        wc2 += Wc[i] * Wc[i]
    out[5 * nv] = value
    out[5 * nv + 1] = np.sqrt(wa2)
    out[5 * nv + 2] = np.sqrt(wc2)


class DobacController(TrackingController):
    """Controller 1 (``observer=True``) or Controller 2 (``observer=False``), DOBAC.md Sec. 2.

    The step is :func:`dobac_step`, compiled with numba (cached on disk after the first
    run); the actor, critic, estimator and observer objects hold its state and expose
    each equation on its own for inspection and tests.
    """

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
        # All the state lives in one buffer X (see unpack_state), the components' arrays
        # are views of it: the compiled step then takes a single argument for the state.
        n_a, n_c = actor_rbf.n_nodes, critic_rbf.n_nodes
        self._X = np.zeros(state_size(n_a, n_c, nv))
        Wa, Wc, h, x2_hat, out, _ = unpack_state(self._X, n_a, n_c, nv)
        self.out, self._u = out, out[:nv]
        self.actor = Actor(
            actor_rbf, nv, c.ka1, c.ka2, c.ka3, broadcast(c.K_V, nv, "K_V"), buffer=Wa
        )
        self.critic = Critic(
            critic_rbf, broadcast(c.Q, nv, "Q"), broadcast(c.R, nv, "R"), c.gamma, c.kc1, c.kc2,
            buffer=Wc,
        )  # fmt: skip
        self.estimator = SerialParallelEstimator(c.beta, nv, buffer=x2_hat)
        # Controller 2 leaves h in the buffer unused (its step skips the observer).
        self.observer = DisturbanceObserver(c.a, nv, buffer=h) if observer else None
        # The compiled step's parameters, packed once.
        G = np.zeros(G_SIZE)
        G[[G_K1, G_K2, G_A, G_BETA, G_KC1, G_KC2, G_KA1, G_KA2, G_KA3, G_GAMMA, G_DT]] = (
            c.k1, c.k2, c.a, c.beta, c.kc1, c.kc2, c.ka1, c.ka2, c.ka3, c.gamma, c.dt,
        )  # fmt: skip
        G[G_INV_B2_ACTOR] = actor_rbf.inv_b2
        G[G_INV_B2_CRITIC] = critic_rbf.inv_b2
        G[G_OBSERVER] = 1.0 if observer else 0.0
        G[G_LIMITED] = 1.0 if self.limited else 0.0
        G[G_NA], G[G_NC] = n_a, n_c
        self._G = G
        self._J = np.zeros((J_SIZE, nv))
        self._J[J_Q], self._J[J_R], self._J[J_KV] = self.critic.Q, self.critic.R, self.actor.K_V
        self._J[J_LIMIT] = self.effort_limit
        # Joints whose coordinates are q - q_home (revolute, prismatic): the step computes
        # z1 itself; otherwise pin.difference does it here (continuous joints).
        self.euclidean = arm.nq == arm.nv
        if self.euclidean:
            self._J[J_QHOME] = arm.q_home
        self._P = pack_parameters(
            G, self._J, actor_rbf.centers, np.stack((actor_rbf.offset, actor_rbf.scale)),
            critic_rbf.centers, np.stack((critic_rbf.offset, critic_rbf.scale)),
        )  # fmt: skip
        self._model, self._data = arm.model, arm.data

    def __setstate__(self, state: dict) -> None:
        """After a deep copy or unpickling, point the components at the new buffer (their
        own copies would otherwise be detached from what the step updates)."""
        self.__dict__.update(state)
        n_a, n_c = self.actor.rbf.n_nodes, self.critic.rbf.n_nodes
        Wa, Wc, h, x2_hat, out, _ = unpack_state(self._X, n_a, n_c, self.nv)
        self.out, self._u = out, out[: self.nv]
        rebind(self.actor, "Wa", Wa)
        rebind(self.critic, "Wc", Wc)
        rebind(self.estimator, "x2_hat", x2_hat)
        if self.observer is not None:
            rebind(self.observer, "h", h)

    def reset(self, t, q, v):
        super().reset(t, q, v)
        self.actor.reset()
        self.critic.reset()
        self.estimator.reset(v)
        if self.observer is not None:
            self.observer.reset(v)

    def compute(self, t, q, v, ref):
        M = self.M = pin.crba(self._model, self._data, q)  # upper triangle (see dobac_step)
        if self.euclidean:
            dobac_step(self._P, self._X, q, v, ref.s, ref.s_dot, ref.s_ddot, M)
        else:
            arm = self.arm
            coords = arm.coordinates(q)
            z1 = arm.difference(arm.configuration(ref.s), q)
            # (q - 0) - s = z1 in the step
            dobac_step(self._P, self._X, coords, v, coords - z1, ref.s_dot, ref.s_ddot, M)
        return self._u.copy()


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

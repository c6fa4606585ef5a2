"""Controllers 1 and 2 of Liang et al. (2023): actor-critic learning with (1) or without
(2) the adaptive neural disturbance observer; and model-aware DOBAC, Controller 1 with
the nominal model's h(q, v) as feed-forward.

    f_hat  = Wa^T phi_a([q - q_home; v])           the actor, Eqs. (5), (17)
    xi_hat = h + a v                               the observer, Eq. (7) (Controller 1),
                                                   a = observer_bandwidth
    g u    = w - f_hat - xi_hat                    the law, Eq. (8) (dobac_pin.control.law)

then, from this tick's values, the critic (Eqs. 11-16), the composite actor update
(Eq. 22), the serial-parallel estimator (Eq. 20) and the observer (Eq. 7) advance over
one period (explicit Euler). The step is one compiled function built from the compiled
equations of :mod:`.rbf`, :mod:`.actor`, :mod:`.critic`, :mod:`.observer` and
:mod:`.estimator`; the component objects hold views of the controller's state buffer
and expose each equation on its own for inspection and tests.

Model-aware DOBAC (``feedforward=True``, registry name ``dobac_model``) adds the nominal
h_nom = C v + G (``pin.nonLinearEffects``; not the observer's state h) to the torque, so
that the actor and the observer learn only what the URDF does not know:

    xi_obs = h + a v,   u = M (w - f_hat - xi_obs) + h_nom,   xi_hat = xi_obs - M^-1 h_nom

(in ``out``, f_hat + xi_hat still estimates f + d := v' - M^-1 tau). With v' = g u + f + d,
g u the applied law acceleration, the observer's target is f_r = f + d + M^-1 h_nom, zero
on a plant that is the nominal model; its Eq. (7) therefore takes g u - M^-1 h_nom as its
input, while the serial-parallel estimator (Eq. 20) keeps g u + f_hat + xi_hat, unchanged.
With the option off the step's arithmetic is Controller 1's and 2's as it always was.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from .._validation import broadcast
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..reference.base import Reference, reference_range
from ._buffers import rebind
from .actor import Actor, actor_output, actor_update
from .base import TrackingController
from .config import DobacGains, LawConfig
from .critic import (
    Critic,
    critic_cost,
    critic_evaluate,
    critic_evaluate_per_joint,
    critic_update,
    critic_update_per_joint,
)
from .estimator import SerialParallelEstimator, estimator_update
from .law import begin, finish, period, solve_nominal
from .layout import (
    F_HAT,
    LAW_QHOME,
    VALUE,
    W_GU,
    W_Z1_DOT,
    WA_NORM,
    WC_NORM,
    XI_HAT,
    Z1,
    Layout,
    U,
    field,
    field2,
    law_params_size,
    law_row,
    out_block,
    out_scalar,
    work_block,
)
from .observer import DisturbanceObserver, observer_estimate, observer_update
from .rbf import GaussianRbf, rbf_centers, rbf_layer, rbf_layer_jacobian, rbf_normalise

# The gains vector, the first field of the own parameters.
G_A, G_BETA, G_KC1, G_KC2, G_KA1, G_KA2, G_KA3, G_GAMMA = range(8)
G_INV_B2_ACTOR, G_INV_B2_CRITIC, G_OBSERVER, G_NA, G_NC, G_PER_JOINT = range(8, 14)
G_FEEDFORWARD, N_GAINS = range(14, 16)
# Field indices of the own parameters and state (see dobac_layouts).
P_GAINS, P_Q, P_R, P_KV, P_CA, P_OA, P_SA, P_CC, P_OC, P_SC, N_P = range(11)
X_WA, X_WC, X_H, X_X2HAT, X_XA, X_X2T, X_LUMPED, X_PHIA, X_PHIC, X_K, X_JACC, X_V, X_PULL = range(
    13
)
X_TERMS, X_MINV_H, X_GU_OBS = range(13, 16)  # model-aware DOBAC only (feedforward=True)


def dobac_layouts(
    n_a: int, n_c: int, nv: int, per_joint: bool = False, feedforward: bool = False
) -> tuple[Layout, Layout]:
    """The own parameters and the own state of Controllers 1 and 2 (in the order of the
    P_* and X_* field indices), and of model-aware DOBAC (``feedforward``: three more
    state fields, the nominal h the model terms write, M^-1 h and the observer's input)."""
    params = Layout(
        (
            ("gains", N_GAINS),
            ("Q", nv),
            ("R", nv),
            ("K_V", nv),
            ("actor_centers", (n_a, 2 * nv)),
            ("actor_offset", 2 * nv),
            ("actor_scale", 2 * nv),
            ("critic_centers", (n_c, nv)),
            ("critic_offset", nv),
            ("critic_scale", nv),
        )
    )
    state = Layout(
        (
            ("Wa", (n_a, nv)),
            ("Wc", (n_c, nv) if per_joint else n_c),
            ("h", nv),
            ("x2_hat", nv),
            # scratch of the step
            ("xa", 2 * nv),  # the actor's input [q - q_home; v], normalised
            ("x2_tilde", nv),
            ("lumped", nv),
            ("phi_a", n_a),
            ("phi_c", n_c),
            ("K", n_c),
            ("jac_c", (n_c, nv)),
            ("V", nv),  # the critic's input z1 normalised, then (per joint) V_j
            ("pull", nv),  # (per joint) K_V V_j, then the actor update's pull
            *((("terms", (1, nv)), ("minv_h", nv), ("gu_obs", nv)) if feedforward else ()),
        )
    )
    return params, state


@njit(cache=True)
def estimate(P, X, q, v, M):
    """f_hat = Wa^T phi_a([q - q_home; v]) and, for Controller 1, xi_hat = h + a v
    (model-aware DOBAC: xi_hat = h + a v - M^-1 h_nom)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    g = field(P, P, hp, P_GAINS, N_GAINS)
    n_a = int(g[G_NA])
    q_home = law_row(P, LAW_QHOME, nv)
    offset, scale = field(P, P, hp, P_OA, 2 * nv), field(P, P, hp, P_SA, 2 * nv)
    xa = field(X, P, hx, X_XA, 2 * nv)  # normalised once, (x - offset) / scale
    for j in range(nv):
        xa[j] = ((q[j] - q_home[j]) - offset[j]) / scale[j]
        xa[nv + j] = (v[j] - offset[nv + j]) / scale[nv + j]
    phi_a = field(X, P, hx, X_PHIA, n_a)
    rbf_layer(xa, field2(P, P, hp, P_CA, n_a, 2 * nv), g[G_INV_B2_ACTOR], phi_a)
    actor_output(field2(X, P, hx, X_WA, n_a, nv), phi_a, out_block(X, F_HAT, nv))
    xi_hat = out_block(X, XI_HAT, nv)
    if g[G_OBSERVER] > 0.0:
        observer_estimate(field(X, P, hx, X_H, nv), v, g[G_A], xi_hat)
    else:
        xi_hat[:] = 0.0
    if g[G_FEEDFORWARD] > 0.0:  # the nominal h_nom as feed-forward: xi_hat -= M^-1 h_nom
        minv_h = field(X, P, hx, X_MINV_H, nv)
        solve_nominal(M, field(X, P, hx, X_TERMS, nv), X, minv_h)
        for j in range(nv):
            xi_hat[j] -= minv_h[j]


@njit(cache=True)
def learn(P, X, v):
    """Critic, actor, estimator and observer over one period, from this tick's values
    (the applied g u, after the law's saturation)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    g = field(P, P, hp, P_GAINS, N_GAINS)
    n_a, n_c = int(g[G_NA]), int(g[G_NC])
    dt = period(P)
    z1, u = out_block(X, Z1, nv), out_block(X, U, nv)
    f_hat, xi_hat = out_block(X, F_HAT, nv), out_block(X, XI_HAT, nv)
    z1_dot, gu = work_block(X, W_Z1_DOT, nv), work_block(X, W_GU, nv)
    per_joint = g[G_PER_JOINT] > 0.0
    Wa = field2(X, P, hx, X_WA, n_a, nv)
    h, x2_hat = field(X, P, hx, X_H, nv), field(X, P, hx, X_X2HAT, nv)
    x2_tilde, lumped = field(X, P, hx, X_X2T, nv), field(X, P, hx, X_LUMPED, nv)
    phi_c, K = field(X, P, hx, X_PHIC, n_c), field(X, P, hx, X_K, n_c)
    # Critic, Eqs. (11)-(15), on xc = z1 (offset and scale of its normalisation).
    jac_c = field2(X, P, hx, X_JACC, n_c, nv)
    centers_c, scale_c = field2(P, P, hp, P_CC, n_c, nv), field(P, P, hp, P_SC, nv)
    xc = field(X, P, hx, X_V, nv)  # read by the critic's layer alone, before any V_j
    rbf_normalise(z1, field(P, P, hp, P_OC, nv), scale_c, xc)
    Q, R = field(P, P, hp, P_Q, nv), field(P, P, hp, P_R, nv)
    phi_a = field(X, P, hx, X_PHIA, n_a)
    K_V = field(P, P, hp, P_KV, nv)
    for j in range(nv):
        x2_tilde[j] = x2_hat[j] - v[j]
        lumped[j] = f_hat[j] + xi_hat[j]
    pull = field(X, P, hx, X_PULL, nv)  # the actor update's, in place
    ka1, ka2, ka3 = g[G_KA1], g[G_KA2], g[G_KA3]
    rbf_layer_jacobian(xc, scale_c, centers_c, g[G_INV_B2_CRITIC], phi_c, jac_c)
    if per_joint:  # one critic per joint; the actor pulled by K_V[j] V_j
        Wc2 = field2(X, P, hx, X_WC, n_c, nv)
        V = field(X, P, hx, X_V, nv)
        value = critic_evaluate_per_joint(Wc2, phi_c, jac_c, z1_dot, g[G_GAMMA], K, V)
        for j in range(nv):
            pull[j] = K_V[j] * V[j]
        wa2 = actor_update(Wa, phi_a, f_hat, 1.0, x2_tilde, pull, ka1, ka2, ka3, dt, pull)
        critic_update_per_joint(Wc2, z1, u, Q, R, K, g[G_KC1], g[G_KC2], dt)
        wc2 = 0.0
        for i in range(n_c):
            for j in range(nv):
                wc2 += Wc2[i, j] * Wc2[i, j]
    else:
        Wc = field(X, P, hx, X_WC, n_c)
        value = critic_evaluate(Wc, phi_c, jac_c, z1_dot, g[G_GAMMA], K)
        wa2 = actor_update(Wa, phi_a, f_hat, value, x2_tilde, K_V, ka1, ka2, ka3, dt, pull)
        r = critic_cost(z1, u, Q, R)
        wc2 = critic_update(Wc, r, K, g[G_KC1], g[G_KC2], dt)[1]  # Eq. (16)
    estimator_update(x2_hat, v, gu, lumped, g[G_BETA], dt)  # Eq. (20)
    if g[G_OBSERVER] > 0.0 and g[G_FEEDFORWARD] > 0.0:
        # Eq. (7) on f_r = f + d + M^-1 h_nom, what the URDF does not know: g u - M^-1 h_nom
        gu_obs, minv_h = field(X, P, hx, X_GU_OBS, nv), field(X, P, hx, X_MINV_H, nv)
        for j in range(nv):
            gu_obs[j] = gu[j] - minv_h[j]
        observer_update(h, v, f_hat, gu_obs, g[G_A], dt)
    elif g[G_OBSERVER] > 0.0:
        observer_update(h, v, f_hat, gu, g[G_A], dt)  # Eq. (7)
    X[out_scalar(nv, VALUE)] = value
    X[out_scalar(nv, WA_NORM)] = np.sqrt(wa2)
    X[out_scalar(nv, WC_NORM)] = np.sqrt(wc2)


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick of Controller 1 or 2 (or model-aware DOBAC): the law around the
    actor-critic and the observer."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, q, v, M)
    finish(P, X, M)
    learn(P, X, v)


def check_actor_normalisation(rbf: GaussianRbf, offset, scale, centers=None) -> None:
    """A learned state's actor input normalisation (``offset``, ``scale``) by the rule of
    the RBF layer ``rbf`` (GaussianRbf: a scale finite and > 0, which the tick divides
    by; an offset finite), on ``centers`` (default the layer's own), or ConfigError
    naming the ``actor_`` field."""
    for name, value in (("actor_offset", offset), ("actor_scale", scale)):
        if np.shape(value) != (rbf.n_inputs,):
            raise ConfigError(name, np.shape(value), f"must be of shape ({rbf.n_inputs},)")
    try:
        GaussianRbf(rbf.centers if centers is None else centers, rbf.width, offset, scale)
    except ConfigError as exc:
        raise ConfigError(f"actor_{exc.field}", exc.value, exc.requirement) from None
    if not np.all(np.isfinite(offset)):
        raise ConfigError("actor_offset", np.asarray(offset).tolist(), "every entry must be finite")


class DobacController(TrackingController):
    """Controller 1 (``observer=True``) or Controller 2 (``observer=False``); with
    ``feedforward=True``, model-aware DOBAC (``dobac_model``): Controller 1 with the
    nominal h_nom(q, v) = C v + G as feed-forward (the module's docstring; it needs the
    observer).

    ``actor_offset`` and ``actor_scale`` normalise the actor's input [q - q_home; v]
    (:func:`actor_normalisation` derives them from the reference's range).
    """

    kernel = staticmethod(step)
    gains_class = DobacGains
    terms_algorithm = "nonLinearEffects"  # model_terms (dobac_model): h_nom into row 0
    learned_state = ("Wa", "Wc")  # the actor's and the critic's weights
    learned_params = ("actor_offset", "actor_scale")  # the actor input's normalisation

    def __init__(
        self,
        arm: Arm,
        law: LawConfig,
        gains: DobacGains | None,
        actor_offset: np.ndarray,
        actor_scale: np.ndarray,
        observer: bool = True,
        feedforward: bool = False,
    ) -> None:
        nv = arm.nv
        gains = DobacGains() if gains is None else gains
        if feedforward and not observer:
            why = "needs the observer: model-aware DOBAC is Controller 1 with the nominal h"
            raise ConfigError("feedforward", feedforward, why)
        self.name = "dobac_model" if feedforward else "controller1" if observer else "controller2"
        self.terms_rows = 1 if feedforward else 0
        c = gains
        actor_rbf = GaussianRbf(
            rbf_centers(c.actor_rbf.n_nodes, 2 * nv, c.actor_rbf.layout, c.actor_rbf.seed),
            c.actor_rbf.width,
            actor_offset,
            actor_scale,
        )
        critic_rbf = GaussianRbf(
            rbf_centers(c.critic_rbf.n_nodes, nv, c.critic_rbf.layout, c.critic_rbf.seed),
            c.critic_rbf.width,
            np.zeros(nv),
            np.full(nv, c.critic_scale),
        )
        n_a, n_c = actor_rbf.n_nodes, critic_rbf.n_nodes
        packed = np.zeros(N_GAINS)
        packed[[G_A, G_BETA, G_KC1, G_KC2, G_KA1, G_KA2, G_KA3, G_GAMMA]] = (
            c.observer_bandwidth,
            c.beta,
            c.kc1,
            c.kc2,
            c.ka1,
            c.ka2,
            c.ka3,
            c.gamma,
        )
        packed[G_INV_B2_ACTOR], packed[G_INV_B2_CRITIC] = actor_rbf.inv_b2, critic_rbf.inv_b2
        packed[G_OBSERVER] = 1.0 if observer else 0.0
        packed[G_NA], packed[G_NC] = n_a, n_c
        per_joint = c.critic_shape == "per_joint"
        packed[G_PER_JOINT] = 1.0 if per_joint else 0.0
        packed[G_FEEDFORWARD] = 1.0 if feedforward else 0.0
        params, state = dobac_layouts(n_a, n_c, nv, per_joint, feedforward)
        values = {
            "gains": packed,
            "Q": broadcast(c.Q, nv, "Q"),
            "R": broadcast(c.R, nv, "R"),
            "K_V": broadcast(c.K_V, nv, "K_V"),
            "actor_centers": actor_rbf.centers,
            "actor_offset": actor_rbf.offset,
            "actor_scale": actor_rbf.scale,
            "critic_centers": critic_rbf.centers,
            "critic_offset": critic_rbf.offset,
            "critic_scale": critic_rbf.scale,
        }
        self._rbfs = (actor_rbf, critic_rbf)
        self._observer = observer
        super().__init__(arm, law, gains, params, state, values)

    def _bind(self) -> None:
        """The components hold views of the state buffer (assigning to ``actor.Wa``
        copies into it), so the compiled step always sees what the user set."""
        super()._bind()
        c, nv = self.gains, self.nv
        actor_rbf, critic_rbf = self._rbfs
        if "actor" not in self.__dict__:
            self.actor = Actor(
                actor_rbf,
                nv,
                c.ka1,
                c.ka2,
                c.ka3,
                broadcast(c.K_V, nv, "K_V"),
                buffer=self.own_state("Wa"),
            )
            self.critic = Critic(
                critic_rbf,
                broadcast(c.Q, nv, "Q"),
                broadcast(c.R, nv, "R"),
                c.gamma,
                c.kc1,
                c.kc2,
                buffer=self.own_state("Wc"),
                per_joint=c.critic_shape == "per_joint",
            )
            self.estimator = SerialParallelEstimator(c.beta, nv, buffer=self.own_state("x2_hat"))
            # Controller 2 leaves h in the buffer unused (its step skips the observer).
            self.observer = (
                DisturbanceObserver(c.observer_bandwidth, nv, buffer=self.own_state("h"))
                if self._observer
                else None
            )
            return
        rebind(self.actor, "Wa", self.own_state("Wa"))
        rebind(self.critic, "Wc", self.own_state("Wc"))
        rebind(self.estimator, "x2_hat", self.own_state("x2_hat"))
        if self.observer is not None:
            rebind(self.observer, "h", self.own_state("h"))

    def check_learned_params(self, values: dict[str, np.ndarray]) -> None:
        """The actor's input normalisation by the rule of its RBF layer (GaussianRbf: a
        scale finite and > 0, which the tick divides by)."""
        actor_rbf = self._rbfs[0]
        check_actor_normalisation(
            actor_rbf,
            values.get("actor_offset", actor_rbf.offset),
            values.get("actor_scale", actor_rbf.scale),
        )

    def _learned_params_set(self) -> None:
        """The actor's RBF layer mirrors the normalisation a learned state brought."""
        actor_rbf = self._rbfs[0]
        actor_rbf.offset[...] = self.own_params("actor_offset")
        actor_rbf.scale[...] = self.own_params("actor_scale")

    def reset(self, t, q, v):
        super().reset(t, q, v)
        self.actor.reset()
        self.critic.reset()
        self.estimator.reset(v)
        if self.observer is not None:
            self.observer.reset(v)

    def model_terms(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        """Model-aware DOBAC's row 0: the nominal h_nom(q, v) = C v + G [N m]
        (pin.nonLinearEffects); Controllers 1 and 2 need none."""
        if self.terms is not None:
            self.terms[0] = pin.nonLinearEffects(self.model, self.data, q, v)
        return self.terms


def actor_normalisation(
    config: DobacGains, reference: Reference, duration: float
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

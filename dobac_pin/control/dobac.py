"""Controllers 1 and 2 of Liang et al. (2023): actor-critic learning with (1) or without
(2) the adaptive neural disturbance observer; and model-aware DOBAC, Controller 1 with
the nominal model's h(q, v) as feed-forward.

    f_hat  = Wa^T phi_a([q - q_home; v])           the actor, Eqs. (5), (17)
    xi_hat = h + a v                               the observer, Eq. (7) (Controller 1),
                                                   a = observer_bandwidth
    g u    = w - f_hat - xi_hat                    the law, Eq. (8) (dobac_pin.control.law)

then, from this tick's values, the critic (Eqs. 11-16), the composite actor update
(Eq. 22), the serial-parallel estimator (Eq. 20) and the observer (Eq. 7) advance over
one period (explicit Euler). The step is one compiled function (:mod:`.dobac_kernel`)
that computes the compiled equations of :mod:`.rbf`, :mod:`.actor`, :mod:`.critic`,
:mod:`.observer` and :mod:`.estimator` in one pass, bit for bit; the component objects
hold views of the controller's state buffer and expose each equation on its own for
inspection and tests.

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

from .._validation import broadcast
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..reference.base import Reference, reference_range
from ._buffers import rebind
from .actor import Actor
from .base import TrackingController
from .config import DobacGains, LawConfig
from .critic import Critic
from .dobac_kernel import (
    G_A,
    G_BETA,
    G_FEEDFORWARD,
    G_GAMMA,
    G_INV_B2_ACTOR,
    G_INV_B2_CRITIC,
    G_KA1,
    G_KA2,
    G_KA3,
    G_KC1,
    G_KC2,
    G_NA,
    G_NC,
    G_OBSERVER,
    G_PER_JOINT,
    N_GAINS,
    derived_params,
    dobac_layouts,
    step,
)
from .estimator import SerialParallelEstimator
from .observer import DisturbanceObserver
from .rbf import GaussianRbf, rbf_centers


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
        derived = derived_params(actor_rbf.centers)  # the step's transposed centres
        super().__init__(arm, law, gains, params, state, values, derived)

    def _bind(self) -> None:
        """The components hold views of the state buffer (assigning to ``actor.Wa``
        copies into it), so the compiled step always sees what the user set."""
        super()._bind()
        c, nv = self.gains, self.nv
        actor_rbf, critic_rbf = self._rbfs
        tail = self.P[self._own_params_at + self.params_layout.size :]
        if not np.array_equal(tail, derived_params(self.own_params("actor_centers"))):
            # (a controller unpickled from a version whose P had no such tail)
            why = "must end with the actor's centres transposed, which the step reads"
            raise ConfigError("P", f"{tail.size} entries after the parameters", why)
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

"""DOBAC's actor on ADRC's observer (``dobac_eso``): a learning controller of the DOBAC
family, registered beside Controllers 1 and 2 (which stay the paper's), made to learn
over episodes without drifting.

The observer is the per-joint third-order extended state observer of :mod:`.adrc`,
whose input now includes the actor's output, so that it estimates what the actor has not
learned; the actor is DOBAC's RBF network (:mod:`.rbf`), trained on that residual:

    f_hat  = g(xa) Wa^T phi_a(xa)                  the actor, faded by its guard g
    e      = zhat1 - z1                            the ESO on y = z1 (bandwidth w)
    zhat1' = zhat2 - l1 e
    zhat2' = zhat3 + (g u + f_hat - s'') - l2 e
    zhat3' = -l3 e,        (l1, l2, l3) = (3 w, 3 w^2, w^3)
    xi_hat = zhat3                                 ~ f + d - f_hat, the residual
    g u    = w_law - f_hat - xi_hat                the law, Eq. (8)

    Wa'    = g(xa) ka3 phi_a dz(xi_hat)^T / (1 + |phi_a|^2) - ka2 Wa,
    then   Wa <- Wa min(1, W_max / |Wa|_F)         projection onto a ball

The actor's update is a normalised gradient step on |f + d - f_hat|^2 / 2 with the
observer's residual standing in for the unknown error (ka3 [1/s] is the rate at which
f_hat follows the residual where the actor is excited), so the observer carries the
time-varying part and the actor the part that is a function of its input; once the actor
carries its share, the observer's bandwidth, and the noise it passes, can come down.
Against drift over episodes, three robust-adaptation terms, each a gain of its own:
sigma-modification (the leakage ka2 [1/s]), the projection of the weights onto the ball
of radius ``weight_bound`` (the Frobenius norm), and a dead-zone of half-width
``dead_zone`` [rad/s^2] on the residual (noise smaller than it trains nothing).

**The guard.** ``xa`` is normalised by the training reference's range (the learned
parameters, as Controller 1's); ``d`` is how far the normalised input lies beyond the
span of the actor's centres (the largest excess over the coordinates, normalised units).
The fade g is 1 for d <= ``guard_margin``, 0 for d >= ``guard_margin + guard_width``,
a raised cosine between: beyond its box the actor neither acts nor learns, and the ESO,
which sees f + d - f_hat, carries the term alone.

**The actor's input** (``actor_input``): ``reference``, the reference's [s; s'] (the
task's phase: noise-free, and the same from one episode to the next), or ``measured``,
[q - q_home; v] as Controller 1 reads it. There is no critic: DOBAC's critic pulls the
actor by K_V V_hat, measured negligible at its stable K_V (docs/learning.md).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import ConfigError
from ..model.arm import Arm
from ..reference.base import Reference, reference_range, sample_table
from .adrc import eso_gains
from .base import TrackingController
from .config import LawConfig, RbfConfig
from .dobac import actor_normalisation, check_actor_normalisation
from .eso_actor import (
    G_BOUND,
    G_DEAD,
    G_INPUT,
    G_INV_B2,
    G_KA2,
    G_KA3,
    G_MARGIN,
    G_NA,
    G_WIDTH,
    N_GAINS,
    eso_actor_layouts,
    step,
)
from .gains import Gains, gain
from .rbf import GaussianRbf, rbf_centers

INPUTS = ("reference", "measured")
CENTRES = ("trajectory", "layer")


def _actor_rbf() -> RbfConfig:
    return RbfConfig(50, 3.0, "random", seed=0)


@dataclass(frozen=True)
class DobacEsoGains(Gains):
    """The ESO's bandwidth, the actor's layer, rate and input, and the robust terms that
    hold its weights (leakage, projection, dead-zone) and its guard."""

    bandwidth: float = gain(
        400.0,
        unit="1/s",
        meaning="ESO bandwidth w: the three poles of its error dynamics at -w",
        rule="adrc's, min(10 (k1 + k2), 0.2 / dt) (400 /s at the default law)",
        check="positive",
        search=(30.0, 1500.0),
        log=True,
        stable=(0.0, 2000.0),
        stable_note="explicit Euler of the ESO: w dt well under 1 (at dt = 0.5 ms, w < 2000 /s)",
    )
    ka3: float = gain(
        20.0,
        unit="1/s",
        meaning="actor rate: how fast f_hat follows the observer's residual where the "
        "actor is excited (normalised gradient)",
        rule="20",
        check="nonnegative",
        search=(1.0, 200.0),
        log=True,
        stable=(0.0, 1000.0),
        stable_note="the actor must be slower than the ESO it learns from (ka3 << w)",
    )
    ka2: float = gain(
        1e-3,
        unit="1/s",
        meaning="actor leakage (sigma-modification): the weights' memory is 1 / ka2",
        rule="1e-3 (a memory of 1000 s, many episodes)",
        check="nonnegative",
        search=(1e-5, 0.1),
        log=True,
    )
    weight_bound: float = gain(
        1000.0,
        meaning="radius of the ball the actor's weights are projected onto (Frobenius)",
        rule="1000: 18x the norm UR5's actor reaches in 50 episodes at the defaults (56); "
        "a ball of 8 stops the 2-DOF arm's drift at its gains tuned at episode 5",
        check="positive",
        search=(10.0, 10000.0),
        log=True,
    )
    dead_zone: float = gain(
        0.0,
        unit="rad/s^2",
        meaning="half-width of the dead-zone on the residual the actor learns from",
        rule="0 (off)",
        check="nonnegative",
    )
    guard_margin: float = gain(
        0.25,
        meaning="how far (normalised units) the actor's input may lie beyond its "
        "centres' span before the guard fades the actor out",
        rule="0.25",
        check="nonnegative",
    )
    guard_width: float = gain(
        0.25,
        meaning="the width (normalised units) over which the guard fades the actor from 1 to 0",
        rule="0.25",
        check="positive",
    )
    actor_centres: Literal["trajectory", "layer"] = gain(
        "layer",
        meaning="where the actor's centres lie: on the training reference's path "
        "(n_nodes samples of its [s; s'] over the run), or as actor_rbf.layout says",
        rule="layer (the path's centres do better on their own path, worse on any other: "
        "docs/learning.md)",
        choices=CENTRES,
    )
    actor_input: Literal["reference", "measured"] = gain(
        "reference",
        meaning="what the actor reads: the reference's [s; s'] or the measured [q - q_home; v]",
        rule="reference",
        choices=INPUTS,
    )
    actor_rbf: RbfConfig = gain(
        default_factory=_actor_rbf,
        meaning="the actor's RBF layer on its input",
        rule="Controller 1's: 50 random nodes of width 3",
        nested={
            "n_nodes": {"low": 10.0, "high": 200.0, "integer": True, "rule": "50"},
            "width": {"low": 0.5, "high": 5.0, "log": True, "rule": "3"},
            "layout": {"rule": "random"},
        },
    )
    actor_margin: float = gain(
        0.2,
        meaning="margin on the reference's half-range in the actor's input normalisation",
        rule="0.2",
        check="nonnegative",
    )
    min_angle_scale: float = gain(
        0.1, unit="rad", meaning="floor on the actor's angle scale", rule="0.1", check="positive"
    )
    min_rate_scale: float = gain(
        0.5, unit="rad/s", meaning="floor on the actor's rate scale", rule="0.5", check="positive"
    )

    @classmethod
    def for_arm(cls, arm, law: LawConfig) -> DobacEsoGains:
        """The ESO at adrc's bandwidth, min(10 (k1 + k2), 0.2 / dt); the rest the class
        defaults."""
        return cls(bandwidth=min(10.0 * law.bandwidth, 0.2 / law.dt))

    def memory_bytes(self, nv: int) -> float:
        """The actor's centres (N x 2 nv), weights (N x nv) and features, twice."""
        n_a = self.actor_rbf.n_nodes
        return 2 * 8.0 * n_a * (3 * nv + 1)


def trajectory_centres(
    reference, duration: float, n_nodes: int, offset: np.ndarray, scale: np.ndarray
) -> np.ndarray:
    """n_nodes centres on the reference's path: its [s; s'] at n_nodes times evenly
    spaced over [0, duration), normalised by (offset, scale) (the actor's units)."""
    times = np.arange(n_nodes) * (duration / n_nodes)
    s, s_dot, _ = sample_table(reference, times)
    return (np.hstack((s, s_dot)) - offset) / scale


class DobacEsoController(TrackingController):
    """DOBAC's actor on ADRC's ESO (``dobac_eso``), with a guard and robust adaptation
    (the module's docstring). ``actor_offset`` and ``actor_scale`` normalise the actor's
    input (:func:`dobac_pin.control.dobac.actor_normalisation` of the reference's range)."""

    name = "dobac_eso"
    kernel = staticmethod(step)
    gains_class = DobacEsoGains
    learned_state = ("Wa",)  # the actor's weights
    # the actor input's normalisation, its centres and their span (a trajectory layout's
    # centres are the training reference's path: the weights mean nothing without them)
    learned_params = ("actor_offset", "actor_scale", "actor_centers", "span_lo", "span_hi")

    def __init__(
        self,
        arm: Arm,
        law: LawConfig,
        gains: DobacEsoGains | None,
        actor_offset: np.ndarray,
        actor_scale: np.ndarray,
        centres: np.ndarray | None = None,
        box: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        nv = arm.nv
        c = DobacEsoGains() if gains is None else gains
        if centres is None:
            centres = rbf_centers(c.actor_rbf.n_nodes, 2 * nv, c.actor_rbf.layout, c.actor_rbf.seed)
        if np.shape(centres) != (c.actor_rbf.n_nodes, 2 * nv):
            raise ConfigError(
                "centres", np.shape(centres), f"must be of shape ({c.actor_rbf.n_nodes}, {2 * nv})"
            )
        rbf = GaussianRbf(centres, c.actor_rbf.width, actor_offset, actor_scale)
        packed = np.zeros(N_GAINS)
        packed[[G_KA2, G_KA3, G_BOUND, G_DEAD, G_MARGIN, G_WIDTH]] = (
            c.ka2,
            c.ka3,
            c.weight_bound,
            c.dead_zone,
            c.guard_margin,
            c.guard_width,
        )
        packed[G_INV_B2], packed[G_NA] = rbf.inv_b2, rbf.n_nodes
        packed[G_INPUT] = 1.0 if c.actor_input == "reference" else 0.0
        params, state = eso_actor_layouts(rbf.n_nodes, nv)
        values = {
            "gains": packed,
            "l": np.array(eso_gains(c.bandwidth)),
            "actor_centers": rbf.centers,
            "actor_offset": rbf.offset,
            "actor_scale": rbf.scale,
            # the span the actor is trusted over: its centres' and the trained box's
            # (normalised; trajectory centres miss the path's peaks)
            "span_lo": rbf.centers.min(axis=0),
            "span_hi": rbf.centers.max(axis=0),
        }
        if box is not None:
            lo, hi = ((b - rbf.offset) / rbf.scale for b in box)
            values["span_lo"] = np.minimum(values["span_lo"], lo)
            values["span_hi"] = np.maximum(values["span_hi"], hi)
        self.rbf = rbf
        # The run's own reference box ([s; s'] lowest and highest) and learned parameters:
        # what a learned state is held to, and what the run goes back to if it fails.
        self.box = box
        self._own = {k: np.array(values[k]) for k in self.learned_params}
        self.refused: float | None = None  # how far a refused state's box was left
        self._drop_weights = False  # the next restart starts from zero (a refused state)
        super().__init__(arm, law, c, params, state, values)

    @property
    def Wa(self) -> np.ndarray:
        """The actor's weights (N, nv): a view into the state buffer."""
        return self.own_state("Wa")

    @property
    def z_hat(self) -> np.ndarray:
        """The ESO's state (zhat1 [rad], zhat2 [rad/s], zhat3 [rad/s^2]) by joint, (3, nv)."""
        return self.own_state("z_hat").copy()

    @property
    def fade(self) -> float:
        """The guard's fade at the last tick (1: the actor acts, 0: the ESO alone)."""
        return float(self.own_state("fade")[0])

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Zero the weights and clear the ESO (its first tick starts it at (z1, z1', 0))."""
        super().reset(t, q, v)
        self.X[self._own_state_at :] = 0.0

    def restart(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Another run with the weights kept, unless the learned state they came with was
        refused (:meth:`box_excess`): then the run starts from zero, as built."""
        super().restart(t, q, v)
        if self._drop_weights:
            self.own_state("Wa")[...] = 0.0
            self._drop_weights = False

    def box_excess(self) -> float:
        """How far (normalised units of the actor's present normalisation) this run's
        reference box lies beyond the span of the actor's centres; 0 within it."""
        if self.box is None:
            return 0.0
        offset, scale = self.own_params("actor_offset"), self.own_params("actor_scale")
        lo, hi = ((b - offset) / scale for b in self.box)
        span_lo, span_hi = self.own_params("span_lo"), self.own_params("span_hi")
        return float(max(0.0, np.max(span_lo - lo), np.max(hi - span_hi)))

    def check_learned_params(self, values: dict[str, np.ndarray]) -> None:
        """The actor's input normalisation by the rule of its RBF layer (a scale finite
        and > 0, an offset finite), as Controller 1's; centres finite, and the span the
        centres' own."""
        centres = np.asarray(values.get("actor_centers", self.rbf.centers))
        if centres.shape != self.rbf.centers.shape or not np.all(np.isfinite(centres)):
            raise ConfigError(
                "actor_centers", centres.shape, f"must be finite, of shape {self.rbf.centers.shape}"
            )
        lo, hi = values.get("span_lo"), values.get("span_hi")
        if lo is not None and not (np.all(np.isfinite(lo)) and np.all(lo <= centres.min(axis=0))):
            raise ConfigError("span_lo", np.asarray(lo).tolist(), "must hold the centres' span")
        if hi is not None and not (np.all(np.isfinite(hi)) and np.all(hi >= centres.max(axis=0))):
            raise ConfigError("span_hi", np.asarray(hi).tolist(), "must hold the centres' span")
        check_actor_normalisation(
            self.rbf,
            values.get("actor_offset", self.rbf.offset),
            values.get("actor_scale", self.rbf.scale),
            centres,
        )

    def _learned_params_set(self) -> None:
        """The guard at load: a learned state whose box this run's reference leaves by
        more than ``guard_margin`` is refused (a warning says so); the run keeps its own
        normalisation and centres and starts from zero weights. Otherwise the RBF layer
        mirrors the normalisation and centres the state brought."""
        excess = self.box_excess()
        self.refused = excess if excess > self.gains.guard_margin else None
        self._drop_weights = self.refused is not None
        if self.refused is not None:
            own = self.P[self._own_params_at :]
            for name, value in self._own.items():
                self.params_layout.view(own, name)[...] = value
            warnings.warn(
                f"{self.name}: this run's reference leaves the learned state's box by "
                f"{excess:.3g} (normalised units; the guard allows "
                f"{self.gains.guard_margin:g}): the actor starts from zero",
                BoxGuardWarning,
                stacklevel=3,
            )
        self.rbf.offset[...] = self.own_params("actor_offset")
        self.rbf.scale[...] = self.own_params("actor_scale")
        self.rbf.centers[...] = self.own_params("actor_centers")


class BoxGuardWarning(UserWarning):
    """A learned state of ``dobac_eso`` was not used: the run's reference leaves the box
    it was trained in (the actor starts from zero)."""


def build(
    arm: Arm, law: LawConfig, gains: DobacEsoGains, reference: Reference, duration: float
) -> DobacEsoController:
    """``dobac_eso`` on ``reference`` over ``duration`` [s]: the actor's input ([s; s'] or
    [q - q_home; v]) normalised on the reference's range, its centres on the reference's
    path (``actor_centres = "trajectory"``) or the layer's layout, and the reference's box
    (what a learned state is held to)."""
    offset, scale = actor_normalisation(gains, reference, duration)
    centres = None
    if gains.actor_centres == "trajectory":
        centres = trajectory_centres(reference, duration, gains.actor_rbf.n_nodes, offset, scale)
    (s_lo, s_hi), (sd_lo, sd_hi) = reference_range(reference, duration)
    box = (np.concatenate((s_lo, sd_lo)), np.concatenate((s_hi, sd_hi)))
    return DobacEsoController(arm, law, gains, offset, scale, centres, box)

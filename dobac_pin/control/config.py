"""The law's settings, shared by every controller, and DOBAC's gains with the paper's presets.

:class:`LawConfig` is the tracking law's part (k1, k2, the control period, the torque
limits) that every controller runs. Each controller's own gains are a
:class:`~dobac_pin.control.gains.Gains` class of its module; DOBAC's (Controllers 1 and 2
and model-aware DOBAC share :class:`DobacGains`, each with its own instance) live here
beside the law so that the paper's two studies, ``LawConfig.paper_simulation()`` with
``DobacGains.paper_simulation()`` (Sec. 4.1) and the ``paper_payload()`` pair (Sec. 4.2),
show every printed number in one place. The open choices (docs/method.md, "Open
choices") are the fields below the paper's gains; each says what it means and why its
default is what it is.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from .._validation import Vector, check_allocation, check_positive, is_bool
from ..exceptions import ConfigError
from .gains import Gains, gain
from .rbf import LAYOUTS

# Euler's real stability bound: a first-order filter of bandwidth a stepped by explicit
# Euler over dt stays stable while a dt < 2 (at the default dt = 0.5 ms, a < 4000 /s).
EULER_BOUND = "explicit Euler over dt is stable while gain x dt < 2 (4000 /s at dt = 0.5 ms)"


@dataclass(frozen=True)
class LawConfig:
    """The filtered-error law of Eqs. (3) and (8), the same for every controller."""

    k1: float = 30.0  # filtered-error gain, Eq. (3) [1/s]
    """Filtered-error gain k1 of Eq. (3) [1/s]: z2 = v - v_ref + k1 z1."""
    k2: float = 10.0  # feedback gain, Eq. (8) [1/s]
    """Feedback gain k2 of Eq. (8) [1/s]."""
    dt: float = 5e-4  # control period Ts [s]; u is held between ticks
    """Control period Ts [s]; the torque is held between ticks."""
    # Not in the paper: the controller clips its torque at its own URDF's effort limits
    # and feeds the clipped torque (g u_sat) to its observers and estimators, so that a
    # saturated actuator does not wind their states up (anti-windup).
    torque_limits: bool = True
    """Clip the torque at the URDF's effort limits and feed the clipped torque to the observers and
    estimators (anti-windup; not in the paper)."""

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "dt"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if not is_bool(self.torque_limits):
            raise ConfigError("torque_limits", self.torque_limits, "must be true or false")

    @property
    def bandwidth(self) -> float:
        """k1 + k2 [1/s]: the law's closed-loop bandwidth (the sum of its two poles, at
        -k1 and -k2 for z1 and z2), what the observers' default bandwidths scale with."""
        return self.k1 + self.k2

    def replace(self, **changes) -> LawConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def paper_simulation(cls) -> LawConfig:
        """Sec. 4.1 (2-DOF arm): k1 = 30, k2 = 10, Ts = 0.5 ms."""
        return cls(k1=30.0, k2=10.0, dt=5e-4)

    @classmethod
    def paper_payload(cls) -> LawConfig:
        """Sec. 4.2 (single-link rig): k1 = 150, k2 = 50, Ts = 0.5 ms."""
        return cls(k1=150.0, k2=50.0, dt=5e-4)


@dataclass(frozen=True)
class RbfConfig(Gains):
    """A Gaussian RBF layer: N nodes, width b and centre layout, in normalised input units."""

    n_nodes: int = gain(
        10, meaning="number of Gaussian nodes N", rule="the paper's 10", check="count"
    )
    width: float = gain(
        1.0,
        meaning="width b of every node, in normalised units (input range -> [-1, 1])",
        rule="the paper's 1",
        check="positive",
    )
    layout: Literal["diagonal", "random"] = gain(
        "diagonal",
        meaning="where the centres lie: on the diagonal of the box, or uniformly random",
        rule="diagonal",
        choices=LAYOUTS,
    )
    seed: int = gain(0, meaning="seed of the random layout", rule="0", check="index")


def _actor_rbf() -> RbfConfig:
    return RbfConfig(10, 1.0, "random", seed=0)


def _critic_rbf() -> RbfConfig:
    return RbfConfig(10, 1.0, "diagonal")


@dataclass(frozen=True)
class DobacGains(Gains):
    """Gains and open choices of Controllers 1 and 2 and model-aware DOBAC
    (docs/method.md); the class defaults are the paper's Sec. 4.1 gains.

    Per-joint quantities (Q, R, K_V) are tuples of length 1 (broadcast) or nv.
    """

    # --- The paper's gains -------------------------------------------------------------
    observer_bandwidth: float = gain(
        20.0,
        unit="1/s",
        meaning="disturbance-observer gain a, Eq. (7): the bandwidth of its estimate",
        rule="2 (k1 + k2) (80 /s at the default law), as dob's observer; the paper's 20",
        check="positive",
        search=(5.0, 200.0),
        log=True,
        stable=(0.0, 4000.0),
        stable_note=EULER_BOUND,
    )
    beta: float = gain(
        100.0,
        unit="1/s",
        meaning="serial-parallel estimator gain, Eq. (20)",
        rule="the paper's 100",
        check="positive",
        search=(10.0, 1000.0),
        log=True,
        stable=(0.0, 4000.0),
        stable_note=EULER_BOUND,
    )
    kc1: float = gain(
        2.0,
        meaning="critic learning rate, Eq. (16)",
        rule="the paper's 2",
        check="nonnegative",
        search=(0.1, 20.0),
        log=True,
    )
    kc2: float = gain(
        0.1,
        meaning="critic leakage, Eq. (16)",
        rule="the paper's 0.1",
        check="nonnegative",
        search=(0.01, 1.0),
        log=True,
    )
    ka1: float = gain(
        20.0,
        meaning="actor rate on the critic term, Eq. (22); against ka3 / beta it sets the "
        "actor's share (ka3 / beta) / (ka1 + ka3 / beta) of f + d",
        rule="0.1: with ka3 = 500 and beta = 100 the actor's share is 98 %",
        check="nonnegative",
        search=(0.01, 30.0),
        log=True,
    )
    ka2: float = gain(
        1.0,
        meaning="actor leakage, Eq. (22)",
        rule="0.01",
        check="nonnegative",
        search=(0.001, 2.0),
        log=True,
    )
    ka3: float = gain(
        5.0,
        meaning="actor rate on the estimator error, Eq. (22)",
        rule="500",
        check="nonnegative",
        search=(1.0, 4000.0),
        log=True,
        stable=(0.0, 5000.0),
        stable_note="ka3 >= 5000 with wide actor RBFs diverged in 34 of 762 measured "
        "runs (UR5, xArm7, 2-DOF, realistic sensing); the search stops below it",
    )
    gamma: float = gain(
        0.1,
        meaning="discount of the critic's cost-to-go, Eq. (11)",
        rule="the paper's 0.1",
        check="positive",
        search=(0.02, 1.0),
        log=True,
    )
    Q: Vector = gain(
        (50.0, 200.0),
        unit="1/rad^2",
        meaning="diagonal of the error weight in the cost r, Eq. (12)",
        rule="50 on every joint",
        check="vector_nonnegative",
        per_joint=True,
    )
    R: Vector = gain(
        (0.1, 0.1),
        unit="1/(N m)^2",
        meaning="diagonal of the input weight in the cost r, Eq. (12)",
        rule="1 / M_jj(q_home)^2: u' R u weighs the commanded acceleration alike on any arm",
        check="vector_positive",
        per_joint=True,
    )
    # --- Open choices (docs/method.md) --------------------------------------------------
    # Item 4: how hard the critic value pulls the actor, f_hat -> -K_V V_hat. The paper
    # gives no value. V_hat is a discounted cost-to-go (order r / gamma, here ~10^2), so a
    # value of order 1 makes f_hat a large state-independent bias and destabilises the
    # loop; 1e-3 keeps the critic's pull a small fraction of the lumped term.
    K_V: Vector = gain(
        (1e-3,),
        meaning="how hard the critic's value pulls the actor, f_hat -> -K_V V_hat",
        rule="1e-3 (open choice 4)",
        check="vector",
        per_joint=True,
        stable=(-1e-2, 1e-2),
        stable_note="|K_V| >= 1e-2 makes Controllers 1 and 2 worse (docs/reproduction.md)",
    )
    # Item 1: actor RBFs on xa = [q; v], normalised by the reference's range (offset =
    # midpoint, scale = half-range of each joint's angle and rate, plus a margin). Centres
    # uniformly random (seeded) in the normalised box: with the paper's 10 nodes on a 2m-
    # dimensional input, the usual diagonal layout depends on the state only through
    # |x|^2 and sum(x) and cannot represent f + d (a least-squares fit leaves 90 % / 58 %
    # of it on the 2-DOF arm); the random layout leaves 35 % / 3 %
    # (scenarios/controller2_sensitivity.py).
    actor_rbf: RbfConfig = gain(
        default_factory=_actor_rbf,
        meaning="the actor's RBF layer on [q - q_home; v]",
        rule="50 random nodes of width 3",
        nested={
            "n_nodes": {"low": 10.0, "high": 100.0, "integer": True, "rule": "50"},
            "width": {"low": 0.5, "high": 5.0, "log": True, "rule": "3"},
            "layout": {"rule": "random"},
        },
    )
    critic_rbf: RbfConfig = gain(
        default_factory=_critic_rbf,
        meaning="the critic's RBF layer on z1 / critic_scale",
        rule="the paper's 10 diagonal nodes of width 1",
        nested={
            "n_nodes": {"low": 5.0, "high": 50.0, "integer": True},
            "width": {"low": 0.3, "high": 5.0, "log": True},
        },
    )
    # Item 2: the critic's shape. "scalar": one V_hat = Wc^T phi_c (Wc in R^N), since the
    # cost r is a scalar. "per_joint": the paper's literal Wc = zeros(N, m), one critic per
    # joint, V_j = Wc[:, j]^T phi_c(z1) trained on r_j = Q_j z1_j^2 + R_j u_j^2, and the
    # actor pulled by K_V[j] V_j (docs/reproduction.md: neither moves Controller 2).
    critic_shape: Literal["scalar", "per_joint"] = gain(
        "scalar",
        meaning="one scalar critic, or one critic per joint (open choice 2)",
        rule="scalar",
        choices=("scalar", "per_joint"),
    )
    critic_scale: float = gain(
        0.05,
        unit="rad",
        meaning="the error range the critic resolves (its input's scale)",
        rule="0.05",
        check="positive",
    )
    # Margin added to the reference's half-range when normalising the actor input
    # (fraction of the half-range), so the visited states sit inside [-1, 1].
    actor_margin: float = gain(
        0.2,
        meaning="margin on the reference's half-range in the actor's input normalisation",
        rule="0.2",
        check="nonnegative",
    )
    # Floors on the actor normalisation scale, for joints the reference barely moves.
    min_angle_scale: float = gain(
        0.1, unit="rad", meaning="floor on the actor's angle scale", rule="0.1", check="positive"
    )
    min_rate_scale: float = gain(
        0.5, unit="rad/s", meaning="floor on the actor's rate scale", rule="0.5", check="positive"
    )

    @classmethod
    def for_arm(cls, arm, law: LawConfig) -> DobacGains:
        """The defaults on an arm: the observer at twice the law's bandwidth (dob's), an
        actor that carries the lumped term (ka1 = 0.1, ka2 = 0.01, ka3 = 500: a share of 98 %, 50
        random nodes of width 3), Q = 50 and R_j = 1 / M_jj(q_home)^2 (docs/defaults.md)."""
        m_diag = np.diag(arm.mass_matrix(arm.q_home))
        return cls(
            observer_bandwidth=2.0 * law.bandwidth,
            ka1=0.1,
            ka2=0.01,
            ka3=500.0,
            actor_rbf=RbfConfig(50, 3.0, "random", seed=0),
            Q=(50.0,),
            R=tuple(float(1.0 / m**2) for m in m_diag),
        )

    @property
    def actor_share(self) -> float:
        """(ka3 / beta) / (ka1 + ka3 / beta): the share of f + d the composite update's
        equilibrium leaves the actor (docs/reproduction.md); 1 for ka1 = ka3 = 0."""
        pull = self.ka3 / self.beta
        return pull / (self.ka1 + pull) if self.ka1 + pull > 0 else 1.0

    def memory_bytes(self, nv: int) -> float:
        """The memory [bytes] a controller of these gains allocates on an arm of nv
        joints, counted twice (the centres are built, then copied into the parameters):
        the actor's centres (N_a x 2 nv) and weights (N_a x nv), the critic's centres,
        Jacobian and weights (N_c x nv each), and their scratch rows."""
        n_a, n_c = self.actor_rbf.n_nodes, self.critic_rbf.n_nodes
        floats = n_a * (3 * nv + 1) + n_c * (3 * nv + 3)
        return 2 * 8.0 * floats

    def check_size(self, nv: int, runs: int = 1) -> float:
        """Refuse (:func:`~dobac_pin._validation.check_allocation`) RBF layers whose weights
        and centres exceed the memory budget on ``runs`` controllers of nv joints; returns
        the bytes they take."""
        nbytes = runs * self.memory_bytes(nv)
        check_allocation(
            f"{runs} controller(s) of {self.actor_rbf.n_nodes} actor and "
            f"{self.critic_rbf.n_nodes} critic RBF nodes on {nv} joints",
            nbytes,
            "fewer nodes ([gains.dobac.actor_rbf] / [gains.dobac.critic_rbf] n_nodes)",
        )
        return nbytes

    @classmethod
    def paper_simulation(cls) -> DobacGains:
        """Every gain of Sec. 4.1 (2-DOF arm), Controller 1 and 2 alike."""
        return cls(
            observer_bandwidth=20.0,
            beta=100.0,
            kc1=2.0,
            kc2=0.1,
            ka1=20.0,
            ka2=1.0,
            ka3=5.0,
            gamma=0.1,
            Q=(50.0, 200.0),
            R=(0.1, 0.1),
        )

    @classmethod
    def paper_payload(cls) -> DobacGains:
        """Every gain of Sec. 4.2 (single-link rig), Controller 1 and 2 alike."""
        return cls(
            observer_bandwidth=10.0,
            beta=50.0,
            kc1=2.0,
            kc2=0.5,
            ka1=20.0,
            ka2=2.0,
            ka3=5.0,
            gamma=0.1,
            Q=(50.0,),
            R=(1.0,),
        )

"""Controller configuration: every gain of the paper and every choice it leaves open.

The two studies of Liang et al. (2023) are named presets, ``DobacConfig.paper_simulation()``
(Sec. 4.1) and ``DobacConfig.paper_payload()`` (Sec. 4.2), holding every printed number in
one place. The open choices (docs/method.md, "Open choices") are the fields below the
gains; each says what it means and why its default is what it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from .._validation import Vector, as_vector, check_allocation, check_count, check_positive
from ..exceptions import ConfigError
from .rbf import LAYOUTS


@dataclass(frozen=True)
class RbfConfig:
    """A Gaussian RBF layer: N nodes, width b and centre layout, in normalised input units."""

    n_nodes: int = 10
    width: float = 1.0  # b, in normalised units (input range -> [-1, 1])
    layout: Literal["diagonal", "random"] = "diagonal"
    seed: int = 0  # for the random layout

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_nodes", check_count("n_nodes", self.n_nodes))
        object.__setattr__(self, "width", check_positive("width", self.width))
        if self.layout not in LAYOUTS:
            raise ConfigError("layout", self.layout, f"must be one of {', '.join(LAYOUTS)}")
        object.__setattr__(self, "seed", check_count("seed", self.seed, minimum=0))


@dataclass(frozen=True)
class DobacConfig:
    """Gains and open choices of Controllers 1 and 2 (docs/method.md).

    Per-joint quantities (Q, R, K_V) are tuples of length 1 (broadcast) or nv.
    """

    # --- The paper's gains -------------------------------------------------------------
    k1: float = 30.0  # filtered-error gain, Eq. (3) [1/s]
    k2: float = 10.0  # feedback gain, Eq. (8) [1/s]
    a: float = 20.0  # observer gain (bandwidth), Eq. (7) [1/s]
    beta: float = 100.0  # serial-parallel estimator gain, Eq. (20) [1/s]
    kc1: float = 2.0  # critic learning rate, Eq. (16)
    kc2: float = 0.1  # critic leakage, Eq. (16)
    ka1: float = 20.0  # actor rate on the critic term, Eq. (22)
    ka2: float = 1.0  # actor leakage, Eq. (22)
    ka3: float = 5.0  # actor rate on the estimator error, Eq. (22)
    gamma: float = 0.1  # discount, Eq. (11)
    Q: Vector = (50.0, 200.0)  # diagonal of the error weight in r, Eq. (12)
    R: Vector = (0.1, 0.1)  # diagonal of the input weight in r, Eq. (12)
    dt: float = 5e-4  # control period Ts [s]; u is held between ticks

    # --- Open choices (docs/method.md) --------------------------------------------------
    # Item 4: how hard the critic value pulls the actor, f_hat -> -K_V V_hat. The paper
    # gives no value. V_hat is a discounted cost-to-go (order r / gamma, here ~10^2), so a
    # value of order 1 makes f_hat a large state-independent bias and destabilises the
    # loop; 1e-3 keeps the critic's pull a small fraction of the lumped term.
    K_V: Vector = (1e-3,)
    # Item 1: actor RBFs on xa = [q; v], normalised by the reference's range (offset =
    # midpoint, scale = half-range of each joint's angle and rate, plus a margin). Centres
    # uniformly random (seeded) in the normalised box: with the paper's 10 nodes on a 2m-
    # dimensional input, the usual diagonal layout depends on the state only through
    # |x|^2 and sum(x) and cannot represent f + d (a least-squares fit leaves 90 % / 58 %
    # of it on the 2-DOF arm); the random layout leaves 35 % / 3 %
    # (scenarios/controller2_sensitivity.py).
    actor_rbf: RbfConfig = field(default_factory=lambda: RbfConfig(10, 1.0, "random", seed=0))
    # Critic RBFs on xc = z1, normalised by critic_scale [rad].
    critic_rbf: RbfConfig = field(default_factory=lambda: RbfConfig(10, 1.0, "diagonal"))
    # Item 2: the critic's shape. "scalar": one V_hat = Wc^T phi_c (Wc in R^N), since the
    # cost r is a scalar. "per_joint": the paper's literal Wc = zeros(N, m), one critic per
    # joint, V_j = Wc[:, j]^T phi_c(z1) trained on r_j = Q_j z1_j^2 + R_j u_j^2, and the
    # actor pulled by K_V[j] V_j (docs/reproduction.md: neither moves Controller 2).
    critic_shape: Literal["scalar", "per_joint"] = "scalar"
    critic_scale: float = 0.05  # [rad]: the error range the critic resolves
    # Margin added to the reference's half-range when normalising the actor input
    # (fraction of the half-range), so the visited states sit inside [-1, 1].
    actor_margin: float = 0.2
    # Floors on the actor normalisation scale, for joints the reference barely moves.
    min_angle_scale: float = 0.1  # [rad]
    min_rate_scale: float = 0.5  # [rad/s]
    # Not in the paper: the controller clips its torque at its own URDF's effort limits
    # and feeds the clipped torque (g u_sat) to the observer and the estimator, so that a
    # saturated actuator does not wind their states up (anti-windup).
    torque_limits: bool = True

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "a", "beta", "gamma", "dt", "critic_scale"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("kc1", "kc2", "ka1", "ka2", "ka3", "actor_margin"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), True))
        for name in ("min_angle_scale", "min_rate_scale"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        object.__setattr__(self, "Q", as_vector("Q", self.Q, positive=True, allow_zero=True))
        object.__setattr__(self, "R", as_vector("R", self.R, positive=True))
        object.__setattr__(self, "K_V", as_vector("K_V", self.K_V, positive=False))
        for name in ("actor_rbf", "critic_rbf"):
            if not isinstance(getattr(self, name), RbfConfig):
                raise ConfigError(name, getattr(self, name), "must be an RbfConfig")
        if self.critic_shape not in ("scalar", "per_joint"):
            raise ConfigError("critic_shape", self.critic_shape, "must be 'scalar' or 'per_joint'")

    def memory_bytes(self, nv: int) -> float:
        """The memory [bytes] a controller of this configuration allocates on an arm of nv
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
            "fewer nodes ([controller.actor_rbf] / [controller.critic_rbf] n_nodes)",
        )
        return nbytes

    def replace(self, **changes) -> DobacConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def paper_simulation(cls) -> DobacConfig:
        """Every number of Sec. 4.1 (2-DOF arm), Controller 1 and 2 alike."""
        return cls(
            k1=30.0,
            k2=10.0,
            a=20.0,
            beta=100.0,
            kc1=2.0,
            kc2=0.1,
            ka1=20.0,
            ka2=1.0,
            ka3=5.0,
            gamma=0.1,
            Q=(50.0, 200.0),
            R=(0.1, 0.1),
            dt=5e-4,
        )

    @classmethod
    def paper_payload(cls) -> DobacConfig:
        """Every number of Sec. 4.2 (single-link rig), Controller 1 and 2 alike."""
        return cls(
            k1=150.0,
            k2=50.0,
            a=10.0,
            beta=50.0,
            kc1=2.0,
            kc2=0.5,
            ka1=20.0,
            ka2=2.0,
            ka3=5.0,
            gamma=0.1,
            Q=(50.0,),
            R=(1.0,),
            dt=5e-4,
        )

"""Controller configuration: every gain of the paper and every choice it leaves open.

The two studies of Liang et al. (2023) are named presets, ``DobacConfig.paper_simulation()``
(Sec. 4.1) and ``DobacConfig.paper_payload()`` (Sec. 4.2), holding every printed number in
one place. The open choices (DOBAC.md Sec. 3) are the fields below the gains; each says
what it means and why its default is what it is.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields, replace
from typing import Literal

import numpy as np

from .exceptions import ConfigError
from .rbf import LAYOUTS

Vector = tuple[float, ...]


def _is_real(x) -> bool:
    """A real number (Python or NumPy), not a bool."""
    return isinstance(x, numbers.Real) and not _is_bool(x)


def _is_bool(x) -> bool:
    return isinstance(x, bool | np.bool_)


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int beyond float range
        return False


def _as_vector(name: str, value, positive: bool, allow_zero: bool = False) -> Vector:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if _is_real(value):
        values: tuple = (value,)
    else:
        try:
            values = tuple(value)
        except TypeError:
            raise ConfigError(name, value, "must be a number or a sequence of numbers") from None
    if not values:
        raise ConfigError(name, value, "must hold at least one number")
    for x in values:
        if not _is_real(x) or not _finite(x):
            raise ConfigError(name, value, "every entry must be a finite number")
        if positive and (x < 0 or (x == 0 and not allow_zero)):
            raise ConfigError(
                name, value, "every entry must be > 0" + (" or 0" if allow_zero else "")
            )
    return tuple(float(x) for x in values)


def _check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    ok = _is_real(value) and _finite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ConfigError(
            name, value, "must be a finite number " + (">= 0" if allow_zero else "> 0")
        )
    return float(value)


def broadcast(values: Vector, n: int, name: str) -> list[float]:
    """A per-joint vector from a tuple of length 1 (broadcast) or n."""
    if len(values) == 1:
        return [values[0]] * n
    if len(values) != n:
        raise ConfigError(name, values, f"needs 1 or {n} entries (one per joint)")
    return list(values)


@dataclass(frozen=True)
class RbfConfig:
    """A Gaussian RBF layer: N nodes, width b and centre layout, in normalised input units."""

    n_nodes: int = 10
    width: float = 1.0  # b, in normalised units (input range -> [-1, 1])
    layout: Literal["diagonal", "random"] = "diagonal"
    seed: int = 0  # for the random layout

    def __post_init__(self) -> None:
        if (
            not isinstance(self.n_nodes, numbers.Integral)
            or _is_bool(self.n_nodes)
            or self.n_nodes < 1
        ):
            raise ConfigError("n_nodes", self.n_nodes, "must be a positive integer")
        object.__setattr__(self, "n_nodes", int(self.n_nodes))
        object.__setattr__(self, "width", _check_positive("width", self.width))
        if self.layout not in LAYOUTS:
            raise ConfigError("layout", self.layout, f"must be one of {', '.join(LAYOUTS)}")
        if not isinstance(self.seed, numbers.Integral) or _is_bool(self.seed) or self.seed < 0:
            raise ConfigError("seed", self.seed, "must be a non-negative integer")
        object.__setattr__(self, "seed", int(self.seed))


@dataclass(frozen=True)
class DobacConfig:
    """Gains and open choices of Controllers 1 and 2 (DOBAC.md Secs. 2-3).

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
    gamma: float = 0.1  # discount, Eq. (13)
    Q: Vector = (50.0, 200.0)  # diagonal of the error weight in r, Eq. (11)
    R: Vector = (0.1, 0.1)  # diagonal of the input weight in r, Eq. (11)
    dt: float = 5e-4  # control period Ts [s]; u is held between ticks

    # --- Open choices (DOBAC.md Sec. 3) --------------------------------------------------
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
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        for name in ("kc1", "kc2", "ka1", "ka2", "ka3", "actor_margin"):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name), True))
        for name in ("min_angle_scale", "min_rate_scale"):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        object.__setattr__(self, "Q", _as_vector("Q", self.Q, positive=True, allow_zero=True))
        object.__setattr__(self, "R", _as_vector("R", self.R, positive=True))
        object.__setattr__(self, "K_V", _as_vector("K_V", self.K_V, positive=False))
        for name in ("actor_rbf", "critic_rbf"):
            if not isinstance(getattr(self, name), RbfConfig):
                raise ConfigError(name, getattr(self, name), "must be an RbfConfig")

    def replace(self, **changes) -> DobacConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def paper_simulation(cls) -> DobacConfig:
        """Every number of Sec. 4.1 (2-DOF arm), Controller 1 and 2 alike."""
        return cls(
            k1=30.0, k2=10.0, a=20.0, beta=100.0,
            kc1=2.0, kc2=0.1, ka1=20.0, ka2=1.0, ka3=5.0, gamma=0.1,
            Q=(50.0, 200.0), R=(0.1, 0.1), dt=5e-4,
        )  # fmt: skip

    @classmethod
    def paper_payload(cls) -> DobacConfig:
        """Every number of Sec. 4.2 (single-link rig), Controller 1 and 2 alike."""
        return cls(
            k1=150.0, k2=50.0, a=10.0, beta=50.0,
            kc1=2.0, kc2=0.5, ka1=20.0, ka2=2.0, ka3=5.0, gamma=0.1,
            Q=(50.0,), R=(1.0,), dt=5e-4,
        )  # fmt: skip

"""The sensors and actuators between the plant and the controller: what a real controller
reads of the arm, and what its drives deliver of the torque it asks for.

Off by default (``RunSpec.sensor = None``: the controller reads the true state and the
plant receives the command, as in the paper's studies). With a :class:`SensorConfig`,
the loop runs each tick k (period dt) through this chain, all of it compiled
(:func:`sense`, :func:`actuate`), seeded and deterministic:

    encoder    y_m[k] = delta round((y[k] + n[k]) / delta)     (y: the true joint
               coordinates, angles [rad] and prismatic positions [m]; n[k] ~ N(0,
               noise^2) drawn from (seed, k, joint) alone; delta = 2 pi / counts on a
               revolute or continuous joint, 1 / counts_per_metre on a prismatic one;
               no rounding where the count is None)
    velocity   v_raw[k] = (y_m[k] - y_m[k-1]) / dt               (backward difference;
               on a continuous joint the difference is wrapped to (-pi, pi])
               v_f[k] = v_f[k-1] + alpha (v_raw[k] - v_f[k-1]),  alpha = 1 - exp(-2 pi fc dt)
    delay      the controller reads (y_m, v_f)[k - delay]        (whole ticks; the first
               measurement until there is an older one)
    actuator   tau[k] = tau[k-1] + beta (u[k] - tau[k-1]),       beta = 1 - exp(-dt / T)
               held over [t_k, t_k+1), then saturated by the plant as any torque

The velocity filter is the first-order low-pass 1 / (1 + s / (2 pi fc)) discretised by
matching its pole, z = exp(-2 pi fc dt) (the step-invariant, zero-order-hold
equivalent), i.e. H(z) = alpha / (1 - (1 - alpha) z^-1). With the difference D(z) = (1 -
z^-1) / dt, the measured velocity of an angle sampled exactly is D(z) H(z) y. Its gain
at a frequency w is |D H|(e^{j w dt}); it tends to the continuous |j w / (1 + j w / wc)|
as w dt -> 0: at fc = 200 Hz and dt = 0.5 ms it is 3e-6 below it at 20 Hz, 8e-5 at 100
Hz, and lags it by 0.05 tick (see docs/sensors.md).

The actuator lag is the continuous first-order lag T tau' = u - tau discretised at the
control rate: the torque held over tick k is the continuous lag's value at the end of
the tick, had the command u[k] been applied from its start (the step-invariant map, with
the exact pole exp(-dt / T)). Why this one: the plant integrates one torque held over
each tick (zero-order hold, the fused RK4 tick), so the lag must give one value per
tick; taking the end-of-tick value rather than the start-of-tick one adds no hidden tick
of delay, so that T = 0 is exactly no lag (beta = 1), and its step response at the tick
instants is the continuous one's, 1 - exp(-(j + 1) dt / T) after j ticks.

Initial conditions, chosen so that a run starts without a transient the sensor did not
cause: the velocity filter starts at the true initial velocity (a drive that has been
running, not one started at rest while the arm moves), the delay line holds the first
measurement, and the lag starts at the first command (the drive was holding it: a lag
started at zero would drop the arm under gravity for a few T).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._validation import is_bool, is_finite, is_real
from ..exceptions import ConfigError, shown

MAX_DELAY = 1000  # [ticks] the longest computation delay a run may model
MAX_COUNTS = 2**53  # counts per revolution, at most (an exact float; 2 pi / 2^53 ~ 7e-16 rad)
MAX_SEED = 2**64 - 1  # the noise generator's seed is a 64-bit word
# The largest noise and lag a run may model: far beyond any sensor or drive (a noise of a
# whole radian, a lag of a minute), small enough that nothing in the chain overflows.
MAX_NOISE = 1.0  # [rad or m] standard deviation
MAX_LAG = 60.0  # [s] time constant
TWO_PI = 2.0 * math.pi

# P (the compiled parameters, 1-D): scalars, then rows of nv.
P_DT, P_ALPHA, P_BETA, P_DELAY, P_NOISE, P_SEED_HI, P_SEED_LO, N_SCALARS = range(8)
R_DELTA, R_WRAP, N_ROWS = range(3)  # per joint: the encoder's step (0: none), 1 = continuous
# X (the state, rows of nv): the last measurement, the filtered velocity, the applied
# torque, what the controller reads (q, v), then the delay line (delay + 1 slots of q, v).
X_LAST, X_VF, X_TAU, X_Q, X_V, N_STATE_ROWS = range(6)


def _check_integer(name: str, value, low: int, high: int, shown: str | None = None) -> int:
    """``value`` as an int from ``low`` to ``high`` (``shown``: how to write ``high``)."""
    if not isinstance(value, numbers.Integral) or is_bool(value) or not low <= value <= high:
        raise ConfigError(name, value, f"must be an integer from {low} to {shown or high}")
    return int(value)


@dataclass(frozen=True)
class SensorConfig:
    """What the controller's sensors and actuators do to the state and the torque (see the
    module's docstring for the laws; None or 0 switches a part off).

    ``counts``: encoder counts per revolution of a revolute or continuous joint (None:
    the angle is not rounded); ``counts_per_metre``: the same for a prismatic joint;
    ``noise``: the standard deviation of the Gaussian noise added to each joint
    coordinate before rounding [rad or m]; ``velocity_cutoff``: the cut-off [Hz] of the
    first-order low-pass on the difference of measured angles (None: the raw difference;
    the controller never reads the true velocity either way); ``delay``: whole ticks
    between a measurement and the controller's use of it; ``actuator_lag``: the time
    constant [s] of the drives' first-order torque lag (0: none); ``seed``: the noise
    generator's seed (an integer from 0 to 2^64 - 1).

    The cut-off must lie below the Nyquist frequency 1 / (2 dt), which the run checks
    (:meth:`check_period`) where dt is known.
    """

    counts: int | None = None  # [1/rev]
    """Encoder counts per revolution of a revolute or continuous joint [1/rev] (None: the angle is
    not rounded)."""
    counts_per_metre: float | None = None  # [1/m]
    """Encoder counts per metre of a prismatic joint [1/m] (None: not rounded)."""
    noise: float = 0.0  # [rad or m] standard deviation
    """Standard deviation of the Gaussian noise added to each joint coordinate before rounding [rad
    or m]."""
    velocity_cutoff: float | None = None  # [Hz]
    """Cut-off [Hz] of the first-order low-pass on the difference of measured angles (None: the raw
    difference), below the Nyquist frequency 1 / (2 dt)."""
    delay: int = 0  # [ticks]
    """Whole control ticks between a measurement and the controller's use of it."""
    actuator_lag: float = 0.0  # [s]
    """Time constant [s] of the drives' first-order torque lag (0: none)."""
    seed: int = 0
    """Seed of the noise generator (an integer from 0 to 2^64 - 1)."""

    def __post_init__(self) -> None:
        if self.counts is not None:
            object.__setattr__(
                self, "counts", _check_integer("counts", self.counts, 2, MAX_COUNTS, "2**53")
            )
        if self.counts_per_metre is not None:
            cpm = self.counts_per_metre
            if not (is_real(cpm) and is_finite(cpm) and 0 < cpm <= 1e15):
                raise ConfigError(
                    "counts_per_metre",
                    cpm,
                    "must be a number > 0 (at most 1e15 "
                    "[1/m]: a femtometre step), or None for no rounding",
                )
            object.__setattr__(self, "counts_per_metre", float(cpm))
        for name, cap, unit in (("noise", MAX_NOISE, "rad or m"), ("actuator_lag", MAX_LAG, "s")):
            value = getattr(self, name)
            if not (is_real(value) and is_finite(value) and 0 <= value <= cap):
                raise ConfigError(name, value, f"must be a number from 0 to {cap:g} [{unit}]")
            object.__setattr__(self, name, float(value))
        fc = self.velocity_cutoff
        if fc is not None:
            if not (is_real(fc) and is_finite(fc) and fc > 0):
                raise ConfigError(
                    "velocity_cutoff",
                    fc,
                    "must be a finite number > 0 [Hz], or None for the raw difference",
                )
            object.__setattr__(self, "velocity_cutoff", float(fc))
        object.__setattr__(self, "delay", _check_integer("delay", self.delay, 0, MAX_DELAY))
        object.__setattr__(
            self, "seed", _check_integer("seed", self.seed, 0, MAX_SEED, "2**64 - 1")
        )

    @classmethod
    def realistic(cls) -> SensorConfig:
        """A mid-range industrial servo drive, the arena's preset:

        - ``counts = 2**16``: a 16-bit absolute encoder on the joint (a step of 9.6e-5
          rad, 0.0055 deg), the middle of what arms carry (from 2500-line incremental
          encoders, 1e4 counts after quadrature, to 2^20 and more on collaborative arms);
        - ``counts_per_metre = 1e6``: a 1 um linear scale, the common resolution of
          optical linear encoders (0.1 to 5 um);
        - ``noise = 2e-5`` rad: about a fifth of a count of that encoder, the
          interpolation and electrical jitter of a good one (its standard deviation; on
          a prismatic joint 20 um);
        - ``velocity_cutoff = 200`` Hz: a servo drive's velocity filter, well above the
          tracking bandwidth (the references move at about 1 Hz, the observers at 80
          rad/s) and below the Nyquist frequency (1 kHz at dt = 0.5 ms);
        - ``delay = 1`` tick: the one-sample computation delay of a digital controller
          (the torque computed from the sample at t_k goes out one period later);
        - ``actuator_lag = 1e-3`` s: a current (torque) loop of about 160 Hz bandwidth
          (1 / (2 pi T)), what a drive and its motor's electrical time constant give;
        - ``seed = 0``.
        """
        return cls(
            counts=2**16,
            counts_per_metre=1e6,
            noise=2e-5,
            velocity_cutoff=200.0,
            delay=1,
            actuator_lag=1e-3,
            seed=0,
        )

    def replace(self, **changes) -> SensorConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def check_period(self, dt: float, name: str = "velocity_cutoff") -> None:
        """Refuse a cut-off at or above the Nyquist frequency 1 / (2 dt) of period dt [s]."""
        nyquist = 1.0 / (2.0 * dt)
        if self.velocity_cutoff is not None and not self.velocity_cutoff < nyquist:
            raise ConfigError(
                name,
                self.velocity_cutoff,
                f"must be below the Nyquist frequency 1 / (2 dt) = {nyquist:g} Hz at dt = {dt:g} s",
            )

    def record(self) -> dict:
        """The settings as plain data (a result's ``meta["sensor"]``, metrics.json)."""
        return dataclasses.asdict(self)


# --------------------------------------------------------------------------- the noise

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


@njit(cache=True)
def splitmix64(x):
    """Steele, Lea and Flood's SplitMix64 output of the 64-bit word x (a bijection that
    mixes every bit: the hash of a counter-based generator)."""
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True)
def gaussian(seed, k, j):
    """A standard normal draw that depends on the seed (uint64), the tick k and the joint
    j alone (no generator state: a run's noise does not depend on what else ran, or in
    which order): two words hashed from (seed, k, j), two uniforms, Box-Muller."""
    h = splitmix64(splitmix64(splitmix64(seed) ^ np.uint64(k)) ^ np.uint64(j))
    g = splitmix64(h)
    u1 = (np.float64(h >> _S11) + 1.0) * 2.0**-53  # (0, 1]: the logarithm is finite
    u2 = np.float64(g >> _S11) * 2.0**-53  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


# --------------------------------------------------------------------------- the laws


@njit(cache=True)
def _row(P, r, nv):
    return P[N_SCALARS + r * nv : N_SCALARS + (r + 1) * nv]


@njit(cache=True)
def sense(P, X, k, y, v):
    """Tick k's measurement of the true joint coordinates y and velocity v (used at k = 0
    only, to start the filter): encoder, velocity filter, then the delay line; what the
    controller reads is left in rows X_Q and X_V of X. Calling it again for the same k
    (k = 0 at a reset) gives the same values."""
    nv = y.shape[0]
    delta, wrap = _row(P, R_DELTA, nv), _row(P, R_WRAP, nv)
    dt, alpha, noise = P[P_DT], P[P_ALPHA], P[P_NOISE]
    seed = (np.uint64(P[P_SEED_HI]) << np.uint64(32)) | np.uint64(P[P_SEED_LO])
    for j in range(nv):
        x = y[j]
        if noise > 0.0:
            x += noise * gaussian(seed, k, j)
        if delta[j] > 0.0:
            x = delta[j] * np.rint(x / delta[j])
        if k == 0:
            vf = v[j]
        else:
            dy = x - X[X_LAST, j]
            if wrap[j] > 0.0:  # a continuous joint: the shorter way round
                dy -= TWO_PI * np.rint(dy / TWO_PI)
            raw = dy / dt
            vf = raw if alpha >= 1.0 else X[X_VF, j] + alpha * (raw - X[X_VF, j])
        X[X_LAST, j] = x
        X[X_VF, j] = vf
    slots = int(P[P_DELAY]) + 1
    line = X[N_STATE_ROWS:]
    for s in range(slots if k == 0 else 1):  # at k = 0 the whole line holds the first one
        at = 2 * (s if k == 0 else k % slots)
        for j in range(nv):
            line[at, j] = X[X_LAST, j]
            line[at + 1, j] = X[X_VF, j]
    read = 2 * ((k + 1) % slots)  # the slot of tick k - delay (k + 1 = k - delay mod slots)
    for j in range(nv):
        X[X_Q, j] = line[read, j]
        X[X_V, j] = line[read + 1, j]


@njit(cache=True)
def actuate(P, X, k, u):
    """Tick k's applied torque from the command u: the first-order lag (the first command
    as it is), left in row X_TAU of X and returned (a view)."""
    beta = P[P_BETA]
    tau = X[X_TAU]
    for j in range(u.shape[0]):
        if k == 0 or beta >= 1.0:
            tau[j] = u[j]
        else:
            tau[j] += beta * (u[j] - tau[j])
    return tau


# --------------------------------------------------------------------------- one run's model


def encoder_steps(arm, config: SensorConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per velocity coordinate of ``arm``: the encoder's step (2 pi / counts [rad] on a
    revolute or continuous joint, 1 / counts_per_metre [m] on a prismatic one; 0 where
    the count is None) and whether the joint is continuous (its angle wraps at +-pi).
    Refuses a joint an encoder does not read (neither revolute nor prismatic)."""
    model = arm.model
    prismatic = arm.prismatic_mask()
    step, wrap = np.zeros(arm.nv), np.zeros(arm.nv)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        kind = joint.shortname()
        at = slice(joint.idx_v, joint.idx_v + joint.nv)
        if prismatic[joint.idx_v] and joint.nv == 1:
            step[at] = 0.0 if config.counts_per_metre is None else 1.0 / config.counts_per_metre
        elif joint.nv == 1 and (kind.startswith("JointModelR") or "Revolute" in kind):
            step[at] = 0.0 if config.counts is None else TWO_PI / config.counts
            wrap[at] = 1.0 if joint.nq == 2 else 0.0
        else:
            raise ConfigError(
                "sensor",
                config,
                f"reads revolute, continuous and prismatic "
                f"joints; {shown(model.names[jid])} is a {kind}",
            )
    return step, wrap


class SensorModel:
    """The compiled sensor and actuator model of one run: a :class:`SensorConfig` on an
    arm's joints at the control period ``dt`` [s].

    ``P`` holds the parameters, ``X`` the state (see the layout constants); the loop calls
    :func:`sense` and :func:`actuate` on them. ``q`` and ``v`` are what the controller
    reads after :meth:`measure` (views: the measured joint coordinates, delayed), ``tau``
    the torque the drives apply after :meth:`actuate`.
    """

    def __init__(self, config: SensorConfig, arm, dt: float) -> None:
        if not isinstance(config, SensorConfig):
            raise ConfigError("sensor", config, "must be a SensorConfig (or None: no sensor model)")
        config.check_period(dt)
        self.config, self.dt, self.nv = config, float(dt), arm.nv
        step, wrap = encoder_steps(arm, config)
        P = np.zeros(N_SCALARS + N_ROWS * arm.nv)
        P[P_DT] = dt
        fc, lag = config.velocity_cutoff, config.actuator_lag
        P[P_ALPHA] = 1.0 if fc is None else -math.expm1(-TWO_PI * fc * dt)
        P[P_BETA] = 1.0 if lag == 0 else -math.expm1(-dt / lag)
        P[P_DELAY], P[P_NOISE] = config.delay, config.noise
        P[P_SEED_HI], P[P_SEED_LO] = config.seed >> 32, config.seed & 0xFFFFFFFF
        P[N_SCALARS + R_DELTA * arm.nv : N_SCALARS + (R_DELTA + 1) * arm.nv] = step
        P[N_SCALARS + R_WRAP * arm.nv : N_SCALARS + (R_WRAP + 1) * arm.nv] = wrap
        self.P = P
        self.X = np.zeros((N_STATE_ROWS + 2 * (config.delay + 1), arm.nv))
        self.q, self.v, self.tau = self.X[X_Q], self.X[X_V], self.X[X_TAU]

    @property
    def alpha(self) -> float:
        """The velocity filter's gain per tick, 1 - exp(-2 pi fc dt) (1: no filter)."""
        return float(self.P[P_ALPHA])

    @property
    def beta(self) -> float:
        """The actuator lag's gain per tick, 1 - exp(-dt / T) (1: no lag)."""
        return float(self.P[P_BETA])

    @property
    def steps(self) -> np.ndarray:
        """The encoder's step per joint [rad or m] (0: not rounded)."""
        return self.P[N_SCALARS + R_DELTA * self.nv : N_SCALARS + (R_DELTA + 1) * self.nv].copy()

    def measure(self, k: int, y: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tick k's measurement of the true joint coordinates ``y`` (and velocity ``v``,
        read at k = 0): what the controller reads, (q, v) (views)."""
        sense(self.P, self.X, int(k), np.asarray(y, dtype=float), np.asarray(v, dtype=float))
        return self.q, self.v

    def actuate(self, k: int, u: np.ndarray) -> np.ndarray:
        """Tick k's applied torque for the command ``u`` (a view)."""
        return actuate(self.P, self.X, int(k), np.asarray(u, dtype=float))

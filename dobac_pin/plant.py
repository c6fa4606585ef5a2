"""The true plant: the arm's URDF plus everything the controller does not know.

    M(q) v' + C(q, v) v + G(q) + F(v) + tau_d(t) = tau

integrated with Pinocchio's ABA on the true model (the URDF with payloads attached),
with friction F and disturbance tau_d entering as joint torques. The torque is held
constant over each control period (zero-order hold); the state advances with a fixed-step
integrator (RK4 by default; the configuration through ``pin.integrate``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin
from numba import njit

from .arm import Arm, symmetrize
from .config import Vector, _as_vector, _check_positive, broadcast
from .exceptions import ConfigError


@dataclass(frozen=True)
class Friction:
    """Joint friction F(v) = viscous * v + coulomb * tanh(v / smoothing)."""

    viscous: Vector = (0.0,)  # [N m s / rad]
    coulomb: Vector = (0.0,)  # [N m]
    smoothing: float = 0.01  # [rad/s]: velocity over which Coulomb friction builds up

    def __post_init__(self) -> None:
        object.__setattr__(self, "viscous", _as_vector("viscous", self.viscous, True, True))
        object.__setattr__(self, "coulomb", _as_vector("coulomb", self.coulomb, True, True))
        object.__setattr__(self, "smoothing", _check_positive("smoothing", self.smoothing))


@dataclass(frozen=True)
class SinusoidalDisturbance:
    """tau_d(t) = amplitude * sin(omega t + phase) + offset, per joint [N m]."""

    amplitude: Vector = (0.0,)  # [N m]
    omega: Vector = (1.0,)  # [rad/s]
    phase: Vector = (0.0,)  # [rad]
    offset: Vector = (0.0,)  # [N m]

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "offset"):
            object.__setattr__(self, name, _as_vector(name, getattr(self, name), positive=False))

    def scaled(self, factor: float) -> SinusoidalDisturbance:
        return SinusoidalDisturbance(
            tuple(factor * a for a in self.amplitude), self.omega, self.phase,
            tuple(factor * o for o in self.offset),
        )  # fmt: skip


def _fixed_vector(value, n):
    """value as a tuple of n finite floats, or None."""
    try:
        values = tuple(float(x) for x in value)
    except (TypeError, ValueError, OverflowError):
        return None
    if len(values) != n or not all(math.isfinite(x) for x in values):
        return None
    return values


@dataclass(frozen=True)
class Payload:
    """A rigid payload fixed at a frame of the URDF.

    ``mass`` [kg] at ``offset`` [m] from the frame origin (in the frame's axes), with
    rotational inertia ``inertia`` = (ixx, iyy, izz, ixy, ixz, iyz) about its centre of
    mass [kg m^2] (a point mass by default).
    """

    mass: float
    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", _check_positive("payload mass", self.mass, True))
        if not isinstance(self.frame, str):
            raise ConfigError("payload frame", self.frame, "must be a frame name")
        offset = _fixed_vector(self.offset, 3)
        if offset is None:
            raise ConfigError("payload offset", self.offset, "must be 3 finite numbers [m]")
        inertia = _fixed_vector(self.inertia, 6)
        if inertia is None:
            raise ConfigError("payload inertia", self.inertia, "must be 6 finite numbers")
        ixx, iyy, izz, ixy, ixz, iyz = inertia
        rot = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if np.linalg.eigvalsh(rot).min() < -1e-12 * max(1.0, np.abs(rot).max()):
            raise ConfigError("payload inertia", self.inertia, "must be positive semi-definite")
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "inertia", inertia)

    def spatial_inertia(self) -> pin.Inertia:
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        rot = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        return pin.Inertia(self.mass, np.asarray(self.offset, dtype=float), rot)


@dataclass(frozen=True)
class PlantConfig:
    """What the true plant adds to the URDF, and how it is integrated."""

    friction: Friction = field(default_factory=Friction)
    disturbance: SinusoidalDisturbance | None = None
    payloads: tuple[Payload, ...] = ()
    integrator: Literal["rk4", "euler"] = "rk4"
    substeps: int = 1  # integrator steps per control period
    torque_limits: bool = False  # saturate tau at the URDF's effort limits

    def __post_init__(self) -> None:
        if self.integrator not in ("rk4", "euler"):
            raise ConfigError("integrator", self.integrator, "must be 'rk4' or 'euler'")
        if (
            not isinstance(self.substeps, int)
            or isinstance(self.substeps, bool)
            or self.substeps < 1
        ):
            raise ConfigError("substeps", self.substeps, "must be a positive integer")
        if not isinstance(self.friction, Friction):
            raise ConfigError("friction", self.friction, "must be a Friction")
        if self.disturbance is not None and not isinstance(self.disturbance, SinusoidalDisturbance):
            raise ConfigError("disturbance", self.disturbance, "must be a SinusoidalDisturbance")
        if isinstance(self.payloads, str | bytes) or not hasattr(self.payloads, "__iter__"):
            raise ConfigError("payloads", self.payloads, "must be a sequence of Payloads")
        object.__setattr__(self, "payloads", tuple(self.payloads))
        for p in self.payloads:
            if not isinstance(p, Payload):
                raise ConfigError("payloads", self.payloads, "must be a sequence of Payloads")


# Rows of the plant's per-joint parameter matrix E: friction, disturbance, the Coulomb
# smoothing velocity and the torque limit the actuators saturate at (inf: none).
E_VISCOUS, E_COULOMB, E_AMP, E_OMEGA, E_PHASE, E_OFFSET, E_SMOOTH, E_LIMIT, E_ROWS = range(9)
RK4_NODES = (0.0, 0.5, 0.5, 1.0)


@njit(cache=True)
def external_torque(t, v, E, out):
    """F(v) + tau_d(t) into out: viscous v + coulomb tanh(v / smoothing) + A sin(w t + p) + c."""
    for j in range(v.shape[0]):
        out[j] = (
            E[E_VISCOUS, j] * v[j] + E[E_COULOMB, j] * np.tanh(v[j] / E[E_SMOOTH, j])
            + E[E_AMP, j] * np.sin(E[E_OMEGA, j] * t + E[E_PHASE, j]) + E[E_OFFSET, j]
        )  # fmt: skip


@njit(cache=True)
def rk4_finish(h, B, a):
    """RK4's last step (stage 4 of :func:`rk4_stage`): a = the fourth stage's
    acceleration; (q, v) in rows 0 and 1 of B advanced over h."""
    for j in range(B.shape[1]):
        B[5, j] += a[j]
        B[0, j] += (h / 6.0) * B[4, j]
        B[1, j] += (h / 6.0) * B[5, j]


@njit(cache=True)
def rk4_stage(i, h, t, B, a, E):
    """Prepare stage i of classical RK4 for a model whose configuration space is R^n.

    B rows: 0 q, 1 v, 2 q_i, 3 v_i, 4 sum w_i v_i, 5 sum w_i a_i, 6 tau, 7 tau_eff.
    ``a`` is the previous stage's acceleration (unused for i = 0). Writes the stage state
    (q_i, v_i) and the torque ABA must see there, tau - F(v_i) - tau_d(t_i); i = 4
    finishes the step into rows 0 and 1. Returns nothing: everything is in B.
    """
    w_prev = (1.0, 2.0, 2.0, 1.0)
    nv = B.shape[1]
    if i == 4:
        rk4_finish(h, B, a)
        return
    if i > 0:
        for j in range(nv):
            B[5, j] += w_prev[i - 1] * a[j]
    c = 0.0 if i == 0 else (0.5 if i < 3 else 1.0)
    for j in range(nv):
        if i == 0:
            B[2, j] = B[0, j]
            B[3, j] = B[1, j]
            B[4, j] = 0.0
            B[5, j] = 0.0
        else:
            B[2, j] = B[0, j] + c * h * B[3, j]  # q_i = q + c h v_{i-1}
            B[3, j] = B[1, j] + c * h * a[j]  # v_i = v + c h a_{i-1}
        B[4, j] += w_prev[i] * B[3, j]
    external_torque(t + c * h, B[3], E, B[7])
    for j in range(nv):
        B[7, j] = B[6, j] - B[7, j]


@njit(cache=True)
def rk4_start(h, t, B, q, v, tau, E):
    """Load (q, v, tau) into B and prepare stage 0 (see :func:`rk4_stage`)."""
    for j in range(q.shape[0]):
        B[0, j] = q[j]
        B[1, j] = v[j]
        B[6, j] = tau[j]
    rk4_stage(0, h, t, B, q, E)


def attach_payload(model: pin.Model, payload: Payload, frame_id: int) -> None:
    """Add the payload's inertia to the body of the joint that carries the frame."""
    frame = model.frames[frame_id]
    model.appendBodyToJoint(frame.parentJoint, payload.spatial_inertia(), frame.placement)


class Plant:
    """The true arm: its own Pinocchio model (payloads attached) and data."""

    def __init__(
        self,
        arm: Arm,
        config: PlantConfig | None = None,
        disturbance: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        self.arm = arm
        self._disturbance_fn = disturbance
        self.config = config or PlantConfig()

    @property
    def config(self) -> PlantConfig:
        """What the plant adds to the URDF. Assigning a new config rebuilds the plant
        (model with payloads, the compiled code's parameters E), so nothing goes stale."""
        return self._config

    @config.setter
    def config(self, config: PlantConfig) -> None:
        if not isinstance(config, PlantConfig):
            raise ConfigError("config", config, "must be a PlantConfig")
        arm = self.arm
        self._config = config
        self.model = arm.model.copy()
        for payload in config.payloads:
            attach_payload(self.model, payload, arm.frame_id(payload.frame))
        self.data = self.model.createData()
        nv = self.model.nv
        fr = config.friction
        dist = config.disturbance or SinusoidalDisturbance()
        E = np.zeros((E_ROWS, nv))
        E[E_VISCOUS] = broadcast(fr.viscous, nv, "viscous")
        E[E_COULOMB] = broadcast(fr.coulomb, nv, "coulomb")
        for row, key in ((E_AMP, "amplitude"), (E_OMEGA, "omega"), (E_PHASE, "phase"),
                         (E_OFFSET, "offset")):  # fmt: skip
            E[row] = broadcast(getattr(dist, key), nv, key)
        E[E_SMOOTH] = fr.smoothing
        # Configuration space R^n (revolute and prismatic joints only): pin.integrate is
        # q + v dt there, and the compiled RK4 adds directly; otherwise pin.integrate.
        self.vector_space = self.model.nq == self.model.nv and all(
            self.model.joints[j].shortname() != "JointModelSpherical"
            and "Composite" not in self.model.joints[j].shortname()
            for j in range(1, self.model.njoints)
        )
        self._B = np.zeros((8, nv))
        # Effort limits as the URDF gives them; a missing (0) or absurd one means no limit.
        effort = np.asarray(self.model.effortLimit, dtype=float).copy()
        self._effort_limit = np.where((effort > 0) & (effort < 1e6), effort, np.inf)
        E[E_LIMIT] = self._effort_limit if config.torque_limits else np.inf
        self.E = E  # what the compiled code reads
        self._zero = np.zeros(nv)

    # Read-only views of the config's numbers: to change them, assign a new config.
    @property
    def viscous(self) -> np.ndarray:
        """Viscous friction coefficients per joint [N m s/rad or N s/m]."""
        return self.E[E_VISCOUS].copy()

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb friction levels per joint [N m or N]."""
        return self.E[E_COULOMB].copy()

    @property
    def smoothing(self) -> float:
        """Velocity scale of the Coulomb term's tanh [rad/s or m/s]."""
        return self.config.friction.smoothing

    @property
    def saturate(self) -> bool:
        """Whether the actuators saturate at the effort limits."""
        return self.config.torque_limits

    @property
    def effort_limit(self) -> np.ndarray:
        """The URDF's effort limits (inf where it gives none), saturating or not."""
        return self._effort_limit.copy()

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    # --- Torques the controller does not know ------------------------------------------
    def friction(self, v: np.ndarray) -> np.ndarray:
        """F(v) [N m]."""
        E = self.E.copy()
        E[[E_AMP, E_OFFSET]] = 0.0
        out = np.empty(self.nv)
        external_torque(0.0, np.asarray(v, dtype=float), E, out)
        return out

    def disturbance(self, t: float) -> np.ndarray:
        """tau_d(t) [N m]."""
        E = self.E.copy()
        E[[E_VISCOUS, E_COULOMB]] = 0.0
        d = np.empty(self.nv)
        external_torque(float(t), self._zero, E, d)
        if self._disturbance_fn is not None:
            d = d + np.asarray(self._disturbance_fn(t), dtype=float)
        return d

    def external(self, t: float, v: np.ndarray) -> np.ndarray:
        """F(v) + tau_d(t) [N m]."""
        out = np.empty(self.nv)
        external_torque(float(t), np.asarray(v, dtype=float), self.E, out)
        if self._disturbance_fn is not None:
            out += np.asarray(self._disturbance_fn(t), dtype=float)
        return out

    def applied_torque(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators deliver (saturated at the effort limits if asked)."""
        if self.config.torque_limits:
            return np.clip(tau, -self.E[E_LIMIT], self.E[E_LIMIT])
        return tau

    # --- Dynamics ------------------------------------------------------------------------
    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """v' from ABA on the true model, friction and disturbance as joint torques."""
        return pin.aba(self.model, self.data, q, v, tau - self.external(t, v))

    def inverse_dynamics(self, t: float, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The torque that produces v' = a: RNEA on the true model plus F and tau_d."""
        return pin.rnea(self.model, self.data, q, v, a) + self.external(t, v)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return symmetrize(pin.crba(self.model, self.data, q))

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance (q, v) over dt under the held torque tau.

        Returns (q_next, v_next, a0) where a0 is the acceleration at (t, q, v): the
        ground truth the simulation logs.
        """
        h = dt / self.config.substeps
        a0 = None
        for i in range(self.config.substeps):
            ti = t + i * h
            if (
                self.config.integrator == "rk4"
                and self.vector_space
                and self._disturbance_fn is None
            ):
                q, v, a = self._rk4_compiled(ti, q, v, tau, h)
            elif self.config.integrator == "rk4":
                q, v, a = self._rk4(ti, q, v, tau, h)
            else:
                a = self.acceleration(ti, q, v, tau)
                q, v = pin.integrate(self.model, q, v * h), v + a * h
            if a0 is None:
                a0 = a
        return q, v, a0

    def _rk4_compiled(self, t, q, v, tau, h):
        """The same RK4 as :meth:`_rk4` with the stage algebra compiled (R^n only)."""
        B = self._B  # no views kept between calls: a deep copy of the plant stays whole
        qs, vs, tau_eff = B[2], B[3], B[7]
        model, data, E = self.model, self.data, self.E
        rk4_start(h, t, B, q, v, tau, E)
        a1 = pin.aba(model, data, qs, vs, tau_eff)
        rk4_stage(1, h, t, B, a1, E)
        a = pin.aba(model, data, qs, vs, tau_eff)
        rk4_stage(2, h, t, B, a, E)
        a = pin.aba(model, data, qs, vs, tau_eff)
        rk4_stage(3, h, t, B, a, E)
        a = pin.aba(model, data, qs, vs, tau_eff)
        rk4_stage(4, h, t, B, a, E)
        return B[0].copy(), B[1].copy(), a1

    def stepper(self, dt: float):
        """The fastest exact way to advance one control period: a function
        ``(t, q, v, tau) -> (q_next, v_next, a0)`` equal to ``step(t, q, v, tau, dt)``."""
        if (
            self.config.substeps == 1
            and self.config.integrator == "rk4"
            and (self.vector_space and self._disturbance_fn is None)
        ):
            rk4 = self._rk4_compiled
            return lambda t, q, v, tau: rk4(t, q, v, tau, dt)
        return lambda t, q, v, tau: self.step(t, q, v, tau, dt)

    def _rk4(self, t, q, v, tau, h):
        model = self.model
        a1 = self.acceleration(t, q, v, tau)
        v2 = v + 0.5 * h * a1
        a2 = self.acceleration(t + 0.5 * h, pin.integrate(model, q, 0.5 * h * v), v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = self.acceleration(t + 0.5 * h, pin.integrate(model, q, 0.5 * h * v2), v3, tau)
        v4 = v + h * a3
        a4 = self.acceleration(t + h, pin.integrate(model, q, h * v3), v4, tau)
        q_next = pin.integrate(model, q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
        v_next = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_next, v_next, a1

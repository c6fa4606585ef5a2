"""What the true plant adds to the URDF, and how it is integrated.

The controller knows none of this: friction F(v), a disturbance tau_d(t) and payloads
enter the true plant only (:class:`dobac_pin.plant.Plant`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from .._validation import Vector, as_vector, check_count, check_positive
from ..exceptions import ConfigError
from ..model.validate import MAX_INERTIA, MAX_LENGTH, MAX_MASS

# The largest torque (or force) a friction or disturbance term may give [N m or N]: far
# beyond any actuator (a large industrial arm's joint gives ~1e4 N m), small enough that the
# plant's sums and the RK4 stages cannot overflow to inf or NaN at the first tick.
MAX_TORQUE = 1e9  # [N m] Coulomb friction, disturbance amplitude and offset
MAX_VISCOUS = 1e9  # [N m s / rad] viscous friction


def _capped(name: str, values: Vector, cap: float, unit: str) -> Vector:
    """``values`` (finite, from as_vector), refused if an entry's magnitude exceeds ``cap``."""
    if max(abs(x) for x in values) > cap:
        raise ConfigError(name, values, f"every entry must be within +-{cap:g} {unit}")
    return values


@dataclass(frozen=True)
class Friction:
    """Joint friction F(v) = viscous * v + coulomb * tanh(v / smoothing)."""

    viscous: Vector = (0.0,)  # [N m s / rad]
    """Viscous coefficient per joint [N m s/rad] (one value: every joint)."""
    coulomb: Vector = (0.0,)  # [N m]
    """Coulomb torque per joint [N m] (one value: every joint)."""
    smoothing: float = 0.01  # [rad/s]: velocity over which Coulomb friction builds up
    """Velocity [rad/s] over which the Coulomb torque builds up (the tanh's width)."""

    def __post_init__(self) -> None:
        for name, cap, unit in (
            ("viscous", MAX_VISCOUS, "N m s/rad"),
            ("coulomb", MAX_TORQUE, "N m"),
        ):
            values = as_vector(name, getattr(self, name), True, True)
            object.__setattr__(self, name, _capped(name, values, cap, unit))
        object.__setattr__(self, "smoothing", check_positive("smoothing", self.smoothing))


@dataclass(frozen=True)
class SinusoidalDisturbance:
    """tau_d(t) = amplitude * sin(omega t + phase) + offset, per joint [N m]."""

    amplitude: Vector = (0.0,)  # [N m]
    """Amplitude per joint [N m]."""
    omega: Vector = (1.0,)  # [rad/s]
    """Angular frequency per joint [rad/s]."""
    phase: Vector = (0.0,)  # [rad]
    """Phase per joint [rad]."""
    offset: Vector = (0.0,)  # [N m]
    """Constant part per joint [N m]."""

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "offset"):
            values = as_vector(name, getattr(self, name), positive=False)
            if name in ("amplitude", "offset"):
                values = _capped(name, values, MAX_TORQUE, "N m")
            object.__setattr__(self, name, values)

    def scaled(self, factor: float) -> SinusoidalDisturbance:
        return SinusoidalDisturbance(
            tuple(factor * a for a in self.amplitude),
            self.omega,
            self.phase,
            tuple(factor * o for o in self.offset),
        )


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
    """Mass [kg], at most 1e4."""
    frame: str
    """The URDF frame it is fixed to (a link or a frame's name)."""
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of mass from the frame's origin, in the frame's axes [m]."""
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    """Rotational inertia (ixx, iyy, izz, ixy, ixz, iyz) about the centre of mass [kg m^2]; zeros:
    a point mass."""

    def __post_init__(self) -> None:
        mass = check_positive("payload mass", self.mass, True)
        if mass > MAX_MASS:
            raise ConfigError("payload mass", self.mass, f"must be <= {MAX_MASS:g} kg")
        object.__setattr__(self, "mass", mass)
        if not isinstance(self.frame, str):
            raise ConfigError("payload frame", self.frame, "must be a frame name")
        offset = _fixed_vector(self.offset, 3)
        if offset is None:
            raise ConfigError("payload offset", self.offset, "must be 3 finite numbers [m]")
        _capped("payload offset", offset, MAX_LENGTH, "m")
        inertia = _fixed_vector(self.inertia, 6)
        if inertia is None:
            raise ConfigError("payload inertia", self.inertia, "must be 6 finite numbers")
        _capped("payload inertia", inertia, MAX_INERTIA, "kg m^2")
        object.__setattr__(self, "inertia", inertia)
        if min(inertia[:3]) < 0.0:  # a moment of inertia about an axis is never negative
            raise ConfigError(
                "payload inertia",
                inertia,
                "has a negative moment (ixx, iyy, izz must be >= 0) [kg m^2]",
            )
        moments, _ = self.principal_inertia()
        if moments[0] < -1e-12 * max(1.0, float(np.abs(self.rotational_inertia()).max())):
            raise ConfigError("payload inertia", inertia, "must be positive semi-definite")
        # A rigid body's principal moments satisfy A + B >= C (each is a sum of two of
        # its mass's second moments): MuJoCo refuses any other, and the Pinocchio plant
        # would integrate a body that cannot exist, so both engines refuse it here alike.
        a, b, c = (max(float(x), 0.0) for x in moments)
        if a + b < c * (1 - 1e-12):
            shown = ", ".join(f"{x:.12g}" for x in (a, b, c))
            raise ConfigError(
                "payload inertia",
                inertia,
                f"is not a rigid body's: its principal "
                f"moments (A, B, C) = ({shown}) kg m^2 must satisfy A + B >= C",
            )
        object.__setattr__(self, "offset", offset)

    def rotational_inertia(self) -> np.ndarray:
        """The 3 x 3 inertia about the centre of mass [kg m^2], in the frame's axes."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])

    def principal_inertia(self) -> tuple[np.ndarray, np.ndarray]:
        """The principal moments (ascending) [kg m^2] and axes (columns, in the frame's
        axes) of the inertia about the centre of mass."""
        return np.linalg.eigh(self.rotational_inertia())

    def spatial_inertia(self) -> pin.Inertia:
        try:
            return pin.Inertia(
                self.mass, np.asarray(self.offset, dtype=float), self.rotational_inertia()
            )
        except RuntimeError as exc:  # Pinocchio's own check, stricter than round-off
            raise ConfigError("payload inertia", self.inertia, str(exc)) from None


@dataclass(frozen=True)
class PlantConfig:
    """What the true plant adds to the URDF, and how it is integrated."""

    friction: Friction = field(default_factory=Friction)
    """Joint friction of the true plant (none by default)."""
    disturbance: SinusoidalDisturbance | None = None
    """External sinusoidal torque on the joints (None: none)."""
    payloads: tuple[Payload, ...] = ()
    """Rigid payloads added to the URDF's links."""
    integrator: Literal["rk4", "euler"] = "rk4"
    """How the true plant is integrated over a control period: "rk4" or "euler"."""
    substeps: int = 1  # integrator steps per control period
    """Integrator steps per control period."""
    torque_limits: bool = True  # the actuators saturate at the URDF's effort limits
    """The actuators saturate at the URDF's effort limits."""

    def __post_init__(self) -> None:
        if self.integrator not in ("rk4", "euler"):
            raise ConfigError("integrator", self.integrator, "must be 'rk4' or 'euler'")
        object.__setattr__(self, "substeps", check_count("substeps", self.substeps))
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

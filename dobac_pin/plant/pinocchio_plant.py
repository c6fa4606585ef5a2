"""The true plant: the arm's URDF plus everything the controller does not know.

    M(q) v' + C(q, v) v + G(q) + F(v) + tau_d(t) = tau

integrated with Pinocchio's ABA on the true model (the URDF with payloads attached),
with friction F and disturbance tau_d entering as joint torques. The torque is held
constant over each control period (zero-order hold); the state advances with a fixed-step
integrator (RK4 by default, :mod:`dobac_pin.plant.rk4`; the configuration through
``pin.integrate`` where it is not R^n).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..model.arm import Arm
from ..model.limits import effort_limits, saturate
from ..model.linalg import symmetrize
from .config import Payload, PlantConfig
from .rk4 import EulerStepper, Rk4Stepper
from .unknowns import (
    E_AMP,
    E_COULOMB,
    E_LIMIT,
    E_OFFSET,
    E_VISCOUS,
    external_torque,
    unknowns_matrix,
)


def attach_payload(model: pin.Model, payload: Payload, frame_id: int) -> None:
    """Add the payload's inertia to the body of the joint that carries the frame."""
    frame = model.frames[frame_id]
    model.appendBodyToJoint(frame.parentJoint, payload.spatial_inertia(), frame.placement)


class Plant:
    """The true arm: its own Pinocchio model (payloads attached) and data.

    ``disturbance``: an extra tau_d(t) as a Python function of time [N m], added to the
    config's sinusoid (evaluated at every RK4 stage).

    Args:
        arm: The arm (:func:`~dobac_pin.load_arm`); the plant copies its model and
            attaches the config's payloads to the copy.
        config: What the plant adds to the URDF (:class:`~dobac_pin.plant.PlantConfig`:
            friction, disturbance, payloads, torque limits, integrator); None: none of
            it. Fixed at construction.
        disturbance: An extra disturbance torque tau_d(t) [N m, or N], a function of
            time, added to the config's.

    Raises:
        ConfigError: ``config`` is not a PlantConfig, or a payload's frame is not the
            arm's.
    """

    engine = "pinocchio"  # the physics engine that integrates it (dobac_pin.plant.engines)
    # How far the dynamics integrated are from ``model``'s (the largest relative difference
    # of M and the bias forces; 0: integrated from it), and whether ``model`` is their truth
    # (what the oracle reads; an MJCF MuJoCo plant may be another arm).
    model_gap = 0.0
    model_is_truth = True

    def __init__(
        self,
        arm: Arm,
        config: PlantConfig | None = None,
        disturbance: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        config = PlantConfig() if config is None else config
        if not isinstance(config, PlantConfig):
            raise ConfigError("config", config, "must be a PlantConfig")
        self.arm = arm
        self._disturbance_fn = disturbance
        self._config = config
        self.model = arm.model.copy()
        for payload in config.payloads:
            attach_payload(self.model, payload, arm.frame_id(payload.frame))
        self.data = self.model.createData()
        self._effort_limit = effort_limits(self.model)
        limit = self._effort_limit if config.torque_limits else np.full(self.model.nv, np.inf)
        self.E = unknowns_matrix(config, self.model.nv, limit)  # what the compiled code reads
        self.vector_space = arm.vector_space

    @property
    def config(self) -> PlantConfig:
        """What the plant adds to the URDF, fixed at construction (its model with the
        payloads and the compiled code's parameters E are built from it): for another,
        build another plant, ``Plant(arm, dataclasses.replace(plant.config, ...))``."""
        return self._config

    @config.setter
    def config(self, config: PlantConfig) -> None:
        raise AttributeError(
            f"{type(self).__name__}.config is fixed at construction (the plant's model and "
            "parameters are built from it); build a new plant, e.g. "
            "Plant(arm, dataclasses.replace(plant.config, ...))"
        )

    # Read-only views of the config's numbers: to change them, build a plant of another config.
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
    def disturbance_function(self) -> Callable[[float], np.ndarray] | None:
        """The extra tau_d(t) given as a Python function, if any."""
        return self._disturbance_fn

    @property
    def unknowns_compiled(self) -> bool:
        """Whether F(v) + tau_d(t) is all in the compiled law of E (no Python tau_d(t), no
        subclass with its own :meth:`external`): then RK4 evaluates it in compiled code;
        otherwise it calls :meth:`external` at every stage."""
        return self._disturbance_fn is None and type(self).external is Plant.external

    @property
    def engine_meta(self) -> dict:
        """What a result's meta records of the engine."""
        return {"engine": self.engine}

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    # --- Torques the controller does not know ------------------------------------------
    def _external(self, t: float, v: np.ndarray, E: np.ndarray) -> np.ndarray:
        out = np.empty(self.nv)
        external_torque(float(t), np.asarray(v, dtype=float), E, out)
        return out

    def friction(self, v: np.ndarray) -> np.ndarray:
        """F(v) [N m]."""
        E = self.E.copy()
        E[[E_AMP, E_OFFSET]] = 0.0
        return self._external(0.0, v, E)

    def disturbance(self, t: float) -> np.ndarray:
        """tau_d(t) [N m]."""
        E = self.E.copy()
        E[[E_VISCOUS, E_COULOMB]] = 0.0
        d = self._external(t, np.zeros(self.nv), E)
        if self._disturbance_fn is not None:
            d = d + np.asarray(self._disturbance_fn(t), dtype=float)
        return d

    def external(self, t: float, v: np.ndarray) -> np.ndarray:
        """F(v) + tau_d(t) [N m]."""
        out = self._external(t, v, self.E)
        if self._disturbance_fn is not None:
            out += np.asarray(self._disturbance_fn(t), dtype=float)
        return out

    def applied_torque(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators deliver (saturated at the effort limits if asked)."""
        out = np.empty(self.nv)
        saturate(np.asarray(tau, dtype=float), self.E[E_LIMIT], out)
        return out

    # --- Dynamics ------------------------------------------------------------------------
    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """v' from ABA on the true model, friction and disturbance as joint torques."""
        return pin.aba(self.model, self.data, q, v, tau - self.external(t, v))

    def inverse_dynamics(self, t: float, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The torque that produces v' = a: RNEA on the true model plus F and tau_d."""
        return pin.rnea(self.model, self.data, q, v, a) + self.external(t, v)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return symmetrize(pin.crba(self.model, self.data, q))

    def stepper(self, dt: float) -> Rk4Stepper:
        """An integrator of this plant over periods of ``dt``, with its own state buffer
        (RK4 or Euler, ``config.substeps`` steps per period)."""
        cls = Rk4Stepper if self.config.integrator == "rk4" else EulerStepper
        return cls(self, dt)

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance (q, v) over dt under the held torque tau (saturated if the config asks).

        Returns (q_next, v_next, a0) where a0 is the acceleration at (t, q, v): the
        ground truth the simulation logs.
        """
        stepper = self.stepper(dt)
        stepper.load(q, v)
        a0 = stepper.advance(t, np.asarray(tau, dtype=float))
        return stepper.q.copy(), stepper.v.copy(), a0

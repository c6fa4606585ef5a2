"""The true plant in MuJoCo: the same arm and the same unknowns, another physics engine.

The parts live in modules of their own: the model builder (:mod:`.mujoco_model`, MuJoCo
compiled once, in :func:`~dobac_pin.plant.mujoco_model.build_model`), the joint layout
(:mod:`.mujoco_layout`), MuJoCo's process-wide control callback and notes
(:mod:`.mujoco_callback`) and the stepper (:mod:`.mujoco_stepper`); this module is the
plant and re-exports them.

:class:`MujocoPlant` loads the arm's URDF with MuJoCo's own URDF compiler (``MjSpec``) and
integrates it with MuJoCo's integrators (``mj_forward`` then ``mj_RungeKutta``,
``mj_Euler`` or ``mj_implicit``, as ``mj_step`` does), behind the interface of
:class:`~dobac_pin.plant.Plant`: ``stepper(dt)`` returns an object with ``load(q, v)``,
``q``, ``v``, ``tau`` and ``advance(t, u)`` (the acceleration at the tick start), so the
simulation loop drives it as any plant. The controller's nominal model stays Pinocchio;
``model`` is the true arm as Pinocchio sees it (payloads attached), which the oracle reads,
and the plant refuses to build unless MuJoCo's mass matrix and bias forces equal
Pinocchio's on it (:data:`SAME_ARM_TOLERANCE`).

What the MuJoCo model is made of, and why (docs/engines.md has the full table):

- the URDF, compiled with ``inertiafromgeom = false`` (the URDF's inertials only, as
  Pinocchio), ``balanceinertia = false`` (the inertias as given), ``fusestatic = false``
  (every link a body, so locked joints and payloads are placed by frame), each joint's
  ``armature`` Pinocchio's (0 from a URDF; example-robot-data's Talos sets rotor inertias
  from its SRDF, which Pinocchio's CRBA and ABA include), ``damping = 0`` and
  ``frictionloss = 0`` before the plant's own are set (MuJoCo reads the URDF's
  ``<dynamics>``, which Pinocchio's ABA ignores), no stiffness;
- no geoms: the collision and visual meshes are removed before compiling (contacts are off,
  as the Pinocchio plant has none; Meshcat draws Pinocchio's visual model);
- gravity from the Pinocchio model, ``timestep = dt / substeps``, the integrator named by
  ``integrator`` (RK4 to compare with Pinocchio's RK4, ``implicitfast`` as MuJoCo users
  run arms);
- viscous friction as each joint's ``damping`` (integrated implicitly by ``implicitfast``
  and ``Euler``, explicitly at every stage by RK4); the smoothed Coulomb friction
  ``coulomb tanh(v / smoothing)`` and the disturbance ``tau_d(t)`` as ``qfrc_applied``,
  written by MuJoCo's control callback at every evaluation of the dynamics (each RK4
  stage, at that stage's velocity and time), the same law as the Pinocchio plant's; not
  ``frictionloss``, which is a dry-friction constraint solved by MuJoCo's solver, another
  law (its force is not tanh(v / smoothing)), so the two engines could not be compared;
- the torque on motor actuators (gear 1, one per joint), limited by each joint's
  ``actuatorfrcrange`` at the plant's effort limits (MuJoCo's own saturation, the same
  numbers the Pinocchio plant clips at), unlimited with ``torque_limits = False``;
- joint position limits are MuJoCo's own (``range`` from the URDF, a soft constraint when a
  joint leaves it). The Pinocchio plant has none (ABA ignores the URDF's limits): the two
  engines agree while the joints stay within their limits;
- payloads as bodies welded at the payload's frame (its placement on the joint that carries
  it, as :func:`~dobac_pin.plant.attach_payload` puts it on Pinocchio's);
- joints locked at load (``lock=``, Panda's fingers) deleted from the MuJoCo model, their
  links welded where Pinocchio's reduced model has them; continuous joints (Pinocchio's
  (cos, sin), nq = 2) are MuJoCo hinges (one angle), mapped both ways.

Or from an MJCF file the user gives (``mjcf=``, :func:`mjcf_spec`): an independent model of
the arm, whose joints are matched to the arm's by name. The user's physics is kept
(compiler settings, inertias, geoms, armature, joint ranges, gravity, solver, equalities)
except what the comparison needs, the same as on the URDF path: the actuators (one motor
per joint at the arm's effort limits), the passive forces (the config's viscous friction
only), the unknown torques, payloads, contacts (off), timestep and integrator. Its M(q) and
bias forces may differ from the Pinocchio model's: the difference is measured
(:attr:`MujocoPlant.model_gap`), recorded in the results' meta and warned about
(:class:`MujocoModelGapWarning`) above :data:`GAP_WARNING`; the oracle, which reads the
Pinocchio model, refuses a plant whose gap exceeds :data:`SAME_ARM_TOLERANCE`.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin

from ..model.arm import Arm
from .config import PlantConfig
from .engine_choice import check_engine
from .mujoco_callback import MAX_CTRL, UnknownsCallback, ctrl_torque, noted, register
from .mujoco_layout import JointLayout
from .mujoco_model import (
    GAP_STATES,
    GAP_WARNING,
    INTEGRATORS,
    SAME_ARM_TOLERANCE,
    MujocoModelError,
    MujocoModelGapWarning,
    build_model,
    mjcf_spec,
    mujoco_spec,
)
from .mujoco_stepper import MujocoStepper
from .pinocchio_plant import Plant
from .unknowns import E_AMP, E_COULOMB, E_LIMIT, E_OFFSET

__all__ = [
    "GAP_STATES",
    "GAP_WARNING",
    "INTEGRATORS",
    "MAX_CTRL",
    "SAME_ARM_TOLERANCE",
    "MujocoModelError",
    "MujocoModelGapWarning",
    "MujocoPlant",
    "MujocoStepper",
    "mjcf_spec",
    "mujoco_spec",
]


class MujocoPlant(Plant):
    """The true arm in MuJoCo (see the module's docstring): the same unknowns as
    :class:`~dobac_pin.plant.Plant` (whose ``model``, ``external`` and friction,
    disturbance and saturation accessors it shares), MuJoCo's dynamics and integrators.

    ``integrator``: MuJoCo's, by its MJCF name (:data:`INTEGRATORS`); the config's
    ``substeps`` set ``timestep = dt / substeps``; the config's own ``integrator`` (the
    Pinocchio plant's) must stay "rk4". The config is fixed at construction, as the
    Pinocchio plant's (MuJoCo's model is compiled once, from it). ``mjcf``: an MJCF file
    of the arm to build from instead of its URDF (:func:`mjcf_spec`); ``model_gap`` says
    how far its M(q) and bias forces are from ``model``'s (relative, the largest over
    :data:`GAP_STATES` random states; on the URDF path at most
    :data:`SAME_ARM_TOLERANCE`, or the plant is refused).
    """

    engine = "mujoco"

    def __init__(
        self,
        arm: Arm,
        config: PlantConfig | None = None,
        integrator: str = "RK4",
        disturbance: Callable[[float], np.ndarray] | None = None,
        mjcf: str | os.PathLike | None = None,
    ) -> None:
        check_engine("mujoco", integrator, config if isinstance(config, PlantConfig) else None)
        self.integrator = integrator
        self.mujoco_model = None if mjcf is None else os.fspath(mjcf)
        super().__init__(arm, config, disturbance)  # the Pinocchio model, E
        # MuJoCo's model, compiled once; its notes: MuJoCo's warnings on the URDF, parse,
        # compile and dynamics (the steppers' too).
        self.mj_model, self.mujoco_notes = build_model(
            arm, self.config, self.E, integrator, self.mujoco_model
        )
        self.layout = JointLayout(arm, self.mj_model)
        self._data = mujoco.MjData(self.mj_model)  # for acceleration() and friends
        register(self, self._data, self.unknowns_handler())
        if self.mujoco_model is None:
            self._check_same_arm()
        else:
            self._measure_gap()

    @property
    def engine_meta(self) -> dict:
        """What a result's meta records of the engine (and of the MJCF file, if any)."""
        meta = {
            "engine": "mujoco",
            "mujoco_integrator": self.integrator,
            "mujoco_version": mujoco.__version__,
        }
        if self.mujoco_model is not None:
            meta.update(mujoco_model=self.mujoco_model, mujoco_model_gap=self.model_gap)
        return meta

    @property
    def model_is_truth(self) -> bool:
        """Whether ``model`` (Pinocchio's, what the oracle reads) is the arm MuJoCo
        integrates, to :data:`SAME_ARM_TOLERANCE`."""
        return self.model_gap <= SAME_ARM_TOLERANCE

    def unknowns_handler(self) -> UnknownsCallback | None:
        """The control callback's law for one MjData of this plant, or None when there is
        nothing but viscous friction (all of it MuJoCo's joint damping)."""
        E = self.E
        if self._disturbance_fn is None and not np.any(E[[E_COULOMB, E_AMP, E_OFFSET]]):
            return None
        return UnknownsCallback(E, self.layout.dofs, self._disturbance_fn)

    def _forward(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> mujoco.MjData:
        """mj_forward at (t, q, v) under ``tau`` (MuJoCo's warnings into the notes); qacc
        NaN for a torque MuJoCo would zero
        (:func:`~dobac_pin.plant.mujoco_callback.ctrl_torque`), as Pinocchio's ABA gives."""
        d, layout = self._data, self.layout
        layout.to_mujoco(np.asarray(q, dtype=float), np.asarray(v, dtype=float), d)
        d.time = float(t)
        u = np.empty(self.nv)
        good = ctrl_torque(np.asarray(tau, dtype=float), self.E[E_LIMIT], u)
        d.ctrl[layout.ctrl] = u if good else 0.0
        with noted(self.mujoco_notes):
            mujoco.mj_forward(self.mj_model, d)
        if not good:
            d.qacc[:] = np.nan
        return d

    def gap(self, states: int = 1) -> tuple[float, str, str]:
        """The largest relative difference (to the largest entry) between MuJoCo's mass
        matrix and bias forces and Pinocchio's on the plant's model (payloads attached),
        over ``states`` seeded random states about home, with the joint and the quantity
        ("mass matrix" or "bias forces") where it is largest."""
        model, nv = self.model, self.nv
        rng = np.random.default_rng(0)
        worst = (0.0, self.arm.joint_names[0], "mass matrix")
        for _ in range(states):
            q = pin.integrate(model, self.arm.q_home, rng.uniform(-0.3, 0.3, nv))
            v = rng.uniform(-1.0, 1.0, nv)
            d = self._forward(0.0, q, v, np.zeros(nv))
            M = np.zeros((self.mj_model.nv, self.mj_model.nv))
            mujoco.mj_fullM(self.mj_model, d, M)
            dofs = self.layout.dofs
            bias_mj = self.layout.velocity(d.qfrc_bias)
            M_pin = Plant.mass_matrix(self, q)  # crba on the plant's Pinocchio model
            bias_pin = pin.rnea(model, self.data, q, v, np.zeros(nv))
            for what, a, b in (
                ("mass matrix", M[np.ix_(dofs, dofs)], M_pin),
                ("bias forces", bias_mj, bias_pin),
            ):
                err = np.abs(a - b) / max(float(np.abs(b).max()), 1e-300)
                if err.max() > worst[0]:
                    i = int(np.unravel_index(err.argmax(), err.shape)[0])
                    worst = (float(err.max()), self.arm.joint_names[i], what)
        return worst

    def _check_same_arm(self) -> None:
        """Refuse a MuJoCo model whose M(q) and bias forces differ from Pinocchio's on the
        plant's model (payloads attached) at a test state: then it is another arm, and
        neither the comparison nor the oracle would hold."""
        self.model_gap, joint, what = self.gap()
        if self.model_gap > SAME_ARM_TOLERANCE:
            raise MujocoModelError(
                f"joint {joint!r}",
                f"{self.model_gap:.3g}",
                f"MuJoCo's {what} of {self.arm.name} differs from Pinocchio's by this much "
                f"(relative, at most {SAME_ARM_TOLERANCE:g}): its URDF compiler reads "
                "another arm",
            )

    def _measure_gap(self) -> None:
        """An MJCF model may be another arm than the controller's: measure by how much,
        and warn above :data:`GAP_WARNING`."""
        self.model_gap, joint, what = self.gap(GAP_STATES)
        if self.model_gap > GAP_WARNING:
            warnings.warn(
                f"the MJCF model {self.mujoco_model} is not {self.arm.name}'s Pinocchio model: "
                f"their {what} differ by {self.model_gap:.3g} relative (largest at joint "
                f"{joint!r}); the controller's nominal model and the oracle's truth are "
                "Pinocchio's",
                MujocoModelGapWarning,
                stacklevel=4,
            )

    # --- Dynamics, from MuJoCo ---------------------------------------------------------------
    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """v' from MuJoCo's mj_forward: the torque through the actuators (saturated at
        their force range), friction and tau_d(t) as in the simulation, joint limits."""
        return self.layout.velocity(self._forward(t, q, v, tau).qacc).copy()

    def inverse_dynamics(self, t: float, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The torque that produces v' = a (MuJoCo's mj_inverse, plus the unknown torques
        the control callback applies), ignoring the actuators' force range."""
        d = self._forward(t, q, v, np.zeros(self.nv))
        d.qacc[self.layout.dofs] = a
        mujoco.mj_inverse(self.mj_model, d)
        return self.layout.velocity(d.qfrc_inverse - d.qfrc_applied)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) from MuJoCo (mj_fullM), in Pinocchio's joint order."""
        d = self._forward(0.0, q, np.zeros(self.nv), np.zeros(self.nv))
        M = np.zeros((self.mj_model.nv, self.mj_model.nv))
        mujoco.mj_fullM(self.mj_model, d, M)
        return M[np.ix_(self.layout.dofs, self.layout.dofs)]

    def stepper(self, dt: float) -> MujocoStepper:
        """MuJoCo's integrator over periods of ``dt`` (``config.substeps`` steps of
        ``dt / substeps``), with its own MjData."""
        return MujocoStepper(self, dt)

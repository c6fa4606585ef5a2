"""The true plant: the arm as it really is, integrated with Pinocchio's ABA.

- :class:`Plant`: the URDF with payloads attached, friction and a disturbance as joint
  torques, torques saturating at the effort limits; :meth:`Plant.stepper` integrates it.
- :class:`PlantConfig`, :class:`Friction`, :class:`SinusoidalDisturbance`,
  :class:`Payload`: what the plant adds to the URDF (the controller knows none of it).
- :mod:`.rk4`: the one RK4 (compiled stages); :mod:`.unknowns`: the friction and
  disturbance law.
- :class:`SensorConfig`, :class:`SensorModel` (:mod:`.sensors`): the encoders, velocity
  filter, delay and actuator lag between the plant and the controller (off by default).
- :class:`MujocoPlant` (:mod:`.mujoco_plant`, imported on first use: MuJoCo is optional):
  the same plant in MuJoCo; :func:`make_plant` builds either by engine name (:mod:`.engines`).
"""

from .config import Friction, Payload, PlantConfig, SinusoidalDisturbance
from .engines import ENGINES, MUJOCO_INTEGRATORS, make_plant
from .pinocchio_plant import Plant, attach_payload
from .rk4 import EulerStepper, Rk4Stepper
from .sensors import SensorConfig, SensorModel

__all__ = [
    "Friction",
    "Payload",
    "PlantConfig",
    "SinusoidalDisturbance",
    "Plant",
    "attach_payload",
    "EulerStepper",
    "Rk4Stepper",
    "SensorConfig",
    "SensorModel",
    "ENGINES",
    "MUJOCO_INTEGRATORS",
    "make_plant",
    "MujocoPlant",
]


def __getattr__(name: str):
    if name == "MujocoPlant":  # MuJoCo is imported when the MuJoCo plant is asked for
        from .mujoco_plant import MujocoPlant

        return MujocoPlant
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

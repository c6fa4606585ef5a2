"""The true plant: the arm as it really is, integrated with Pinocchio's ABA.

- :class:`Plant`: the URDF with payloads attached, friction and a disturbance as joint
  torques, torques saturating at the effort limits; :meth:`Plant.stepper` integrates it.
- :class:`PlantConfig`, :class:`Friction`, :class:`SinusoidalDisturbance`,
  :class:`Payload`: what the plant adds to the URDF (the controller knows none of it).
- :mod:`.rk4`: the one RK4 (compiled stages); :mod:`.unknowns`: the friction and
  disturbance law.
- :class:`SensorConfig`, :class:`SensorModel` (:mod:`.sensors`): the encoders, velocity
  filter, delay and actuator lag between the plant and the controller (off by default).
"""

from .config import Friction, Payload, PlantConfig, SinusoidalDisturbance
from .pinocchio_plant import Plant, attach_payload
from .rk4 import EulerStepper, Rk4Stepper
from .sensors import SensorConfig, SensorModel

__all__ = [
    "Friction", "Payload", "PlantConfig", "SinusoidalDisturbance", "Plant", "attach_payload",
    "EulerStepper", "Rk4Stepper", "SensorConfig", "SensorModel",
]  # fmt: skip

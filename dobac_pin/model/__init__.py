"""The arm as the controller knows it: the nominal Pinocchio model and how to load one.

- :class:`Arm`: a fixed-base Pinocchio model with its home configuration and tool frame.
- :func:`load_arm`: any arm from a URDF file or string, a shipped arm or an
  example-robot-data name, with joints locked on request.
- :func:`list_fixed_base_arms`: the example-robot-data models that load as arms.
- :func:`spd_solve`, :func:`saturate`: the compiled linear solve on ``pin.crba``'s upper
  triangle and the one torque-saturation law, shared by controllers and plants.
- :class:`NominalError`, :func:`nominal_arm` (:mod:`.perturb`): a controller's arm whose
  inertias are off the true arm's by a seeded relative amount.
"""

from .arm import Arm
from .catalog import list_fixed_base_arms
from .limits import effort_limits, saturate
from .linalg import NOT_FINITE, NOT_POSITIVE_DEFINITE, SOLVED, spd_solve, symmetrize
from .loader import (
    BUILTIN_URDFS,
    builtin_urdf,
    check_mass_matrix,
    example_robot_names,
    fixed_base_candidates,
    load_arm,
    load_builtin,
    load_urdf,
)
from .perturb import NominalError, nominal_arm

__all__ = [
    "Arm",
    "list_fixed_base_arms",
    "effort_limits",
    "saturate",
    "NOT_FINITE",
    "NOT_POSITIVE_DEFINITE",
    "SOLVED",
    "spd_solve",
    "symmetrize",
    "BUILTIN_URDFS",
    "builtin_urdf",
    "check_mass_matrix",
    "example_robot_names",
    "fixed_base_candidates",
    "load_arm",
    "load_builtin",
    "load_urdf",
    "NominalError",
    "nominal_arm",
]

"""dobac_pin: disturbance-observer-based actor-critic learning control (DOBAC) on Pinocchio.

Liang, Yao, Ge and Yao, "Disturbance observer based actor-critic learning control for
uncertain nonlinear systems", Chinese Journal of Aeronautics 36(11), 2023.
"""

from . import progress, report
from .arm import Arm, builtin_urdf, load_builtin, load_urdf
from .config import DobacConfig, RbfConfig
from .controllers import (
    DobacController,
    OracleController,
    PdController,
    TrackingController,
    make_controller,
)
from .exceptions import (
    ConfigError,
    ControllerNotFound,
    DivergenceError,
    DobacError,
    FloatingBaseError,
    FrameNotFound,
    JointNotFound,
    ModelError,
    RobotNotFound,
)
from .metrics import estimate_rel_rms, summary, tracking_indices
from .plant import Friction, Payload, Plant, PlantConfig, SinusoidalDisturbance
from .presets import Study, paper_payload, paper_simulation
from .reference import (
    CallableReference,
    MinimumJerk,
    RampedSine,
    ReferenceSample,
    SampledReference,
)
from .result import SimulationResult
from .simulation import simulate

__version__ = "0.1.0"

__all__ = [
    "progress",
    "report",
    "Arm", "builtin_urdf", "load_builtin", "load_urdf", "DobacConfig", "RbfConfig",
    "DobacController", "OracleController", "PdController", "TrackingController",
    "make_controller", "ConfigError", "ControllerNotFound", "DivergenceError", "DobacError",
    "FloatingBaseError", "FrameNotFound", "JointNotFound", "ModelError", "RobotNotFound",
    "estimate_rel_rms", "summary", "tracking_indices", "Friction", "Payload", "Plant",
    "PlantConfig", "SinusoidalDisturbance", "Study", "paper_payload", "paper_simulation",
    "CallableReference", "MinimumJerk", "RampedSine", "ReferenceSample", "SampledReference",
    "SimulationResult", "simulate",
]  # fmt: skip

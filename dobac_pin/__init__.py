"""dobac_pin: disturbance-observer-based actor-critic learning control (DOBAC) on Pinocchio.

Liang, Yao, Ge and Yao, "Disturbance observer based actor-critic learning control for
uncertain nonlinear systems", Chinese Journal of Aeronautics 36(11), 2023.

The package is layered by role, each layer importing only those below it:

    cli        the dobac-pin command line
    studies    what to run (RunSpec, the paper's studies, defaults, sweeps) | viz (figures,
               playback, report)
    sim        the closed loop, batches, results, metrics
    control    the controllers | plant (the true arm)
    reference  target trajectories
    model      the arm as the controller knows it

Everything below is re-exported here; :mod:`dobac_pin.viz` and :mod:`dobac_pin.cli` are
imported on their own (they pull matplotlib and Meshcat), and :func:`tune` on its first
use (it pulls Optuna and SQLAlchemy, a third of the import time, which a run never needs).
"""

from . import _numba_cache  # first: it points numba's cache at the package's folder
from .control import (
    ALIASES,
    CONTROLLERS,
    REGISTRY,
    AdrcController,
    AdrcGains,
    ComputedTorqueController,
    DobacController,
    DobacGains,
    DobController,
    DobGains,
    GainSpec,
    LawConfig,
    MobGains,
    MomentumObserverController,
    OracleController,
    PdController,
    RbfConfig,
    TrackingController,
    canonical_name,
    gain_specs,
    make_controller,
)
from .exceptions import (
    ConfigError,
    ControllerNotFound,
    DivergenceError,
    DobacError,
    FileFormatError,
    FloatingBaseError,
    FrameNotFound,
    GainNotFound,
    JointNotFound,
    ModelError,
    ResultFileError,
    RobotNotFound,
    SweepFileError,
)
from .model import Arm, builtin_urdf, list_fixed_base_arms, load_arm, load_builtin, load_urdf
from .plant import Friction, Payload, Plant, PlantConfig, SinusoidalDisturbance
from .reference import (
    CallableReference,
    MinimumJerk,
    RampedSine,
    Reference,
    ReferenceSample,
    SampledReference,
)
from .sim import (
    SimOptions,
    SimulationResult,
    estimate_rel_rms,
    simulate,
    simulate_batch,
    summary,
    tracking_indices,
)
from .studies import (
    ArmSource,
    ReferenceSpec,
    RunOutcome,
    RunSpec,
    apply_toml,
    defaults_for,
    load_toml,
    paper_payload,
    paper_point,
    paper_simulation,
    run,
    spec_for,
    sweep,
)

_numba_cache.leave()  # a user's own compiled functions cache where they would have

__version__ = "0.2.0"


def __getattr__(name: str):
    """``tune``, imported (with Optuna) on first use: see the module's docstring."""
    if name == "tune":
        from .studies.tuning import tune  # here, not at the top: Optuna only when tuning

        return tune
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ALIASES",
    "CONTROLLERS",
    "REGISTRY",
    "LawConfig",
    "DobacGains",
    "DobGains",
    "MobGains",
    "AdrcGains",
    "GainSpec",
    "gain_specs",
    "DobacController",
    "OracleController",
    "PdController",
    "RbfConfig",
    "TrackingController",
    "canonical_name",
    "make_controller",
    "DobController",
    "ComputedTorqueController",
    "MomentumObserverController",
    "AdrcController",
    "ConfigError",
    "ControllerNotFound",
    "GainNotFound",
    "DivergenceError",
    "DobacError",
    "FloatingBaseError",
    "FileFormatError",
    "FrameNotFound",
    "JointNotFound",
    "ModelError",
    "ResultFileError",
    "RobotNotFound",
    "SweepFileError",
    "Arm",
    "builtin_urdf",
    "list_fixed_base_arms",
    "load_arm",
    "load_builtin",
    "load_urdf",
    "Friction",
    "Payload",
    "Plant",
    "PlantConfig",
    "SinusoidalDisturbance",
    "CallableReference",
    "MinimumJerk",
    "RampedSine",
    "Reference",
    "ReferenceSample",
    "SampledReference",
    "SimOptions",
    "SimulationResult",
    "estimate_rel_rms",
    "simulate",
    "simulate_batch",
    "summary",
    "tracking_indices",
    "ArmSource",
    "ReferenceSpec",
    "RunOutcome",
    "RunSpec",
    "apply_toml",
    "defaults_for",
    "load_toml",
    "paper_payload",
    "paper_point",
    "paper_simulation",
    "run",
    "spec_for",
    "sweep",
    "tune",
]

"""What to run: run specifications, the paper's studies, defaults for any arm, sweeps.

- :class:`RunSpec` (and :class:`ArmSource`): everything a run needs, as one type.
- :func:`paper_simulation`, :func:`paper_payload`: the paper's two studies.
- :func:`defaults_for`: a specification derived from any arm's model;
  :func:`spec_for`: the paper's study when the user asked for the paper's arm by name.
- :func:`apply_toml`, :func:`load_toml`: a TOML file over a specification; :func:`gains_toml`
  writes gains as the `[gains.NAME]` tables it reads back.
- :func:`run` (and :func:`run_batch`): a specification's runs through the one loop.
- :func:`run_episodes`, :class:`Learning`, :func:`transfer`: a task run again from what
  the controller learned (episodes), and a trained state on another reference.
- :func:`sweep`: parameter sets on any executor, streamed and resumable;
  :func:`paper_point`, :func:`run_point`: what one grid point runs.
- :func:`tune` (:mod:`.tuning`): each controller's gains tuned under one roughness
  budget on Optuna, resumable, validated on held-out seeds. It is imported on first use
  (``dobac_pin.studies.tune``, ``from dobac_pin.studies import tune``): Optuna and
  SQLAlchemy are a third of the package's import time, which a run does not need.
- :mod:`.arena`: the controller arena (every controller, four arms, three conditions),
  its cells as sweep points and their table.
"""

from .defaults import (
    TorqueLimitWarning,
    defaults_for,
    gains_for_arm,
    joints_over_effort,
    law_for_arm,
    plant_for_arm,
    spec_for,
    torque_scale,
)
from .episodes import Learning, run_episodes, transfer
from .presets import PAPER_CONTROLLERS, STUDIES, paper_payload, paper_simulation
from .references import (
    ReferenceLimitWarning,
    ReferenceSpec,
    check_reference_limits,
    joint_swing,
    minjerk_for_arm,
    sine_for_arm,
)
from .runner import RunOutcome, build_run, run, run_batch
from .spec import ArmSource, RunSpec
from .sweep import (
    GRID_NAMES,
    paper_point,
    params_key,
    point_spec,
    read_records,
    run_point,
    run_points,
    sweep,
)
from .toml import apply_toml, gains_toml, load_toml


def __getattr__(name: str):
    """``tune``, imported (with Optuna) on first use: see the module's docstring."""
    if name == "tune":
        from .tuning import tune  # here, not at the top: Optuna only when tuning

        return tune
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "TorqueLimitWarning",
    "gains_for_arm",
    "law_for_arm",
    "defaults_for",
    "joints_over_effort",
    "plant_for_arm",
    "spec_for",
    "torque_scale",
    "PAPER_CONTROLLERS",
    "STUDIES",
    "paper_payload",
    "paper_simulation",
    "ReferenceLimitWarning",
    "ReferenceSpec",
    "check_reference_limits",
    "joint_swing",
    "minjerk_for_arm",
    "sine_for_arm",
    "RunOutcome",
    "build_run",
    "run",
    "run_batch",
    "ArmSource",
    "RunSpec",
    "GRID_NAMES",
    "paper_point",
    "params_key",
    "point_spec",
    "read_records",
    "run_point",
    "run_points",
    "sweep",
    "apply_toml",
    "gains_toml",
    "load_toml",
    "Learning",
    "run_episodes",
    "transfer",
    "tune",
]

"""The closed loop and what it produces.

- :func:`simulate`: one run of a controller against a plant (its options one
  :class:`SimOptions`), tick by tick through :func:`run_loop` (the one loop) and the one
  tick (:mod:`.tick`, put together from its parts); :func:`simulate_batch`: many runs
  advanced together.
- :class:`SimulationResult`: the typed record of a run (saved and loaded losslessly),
  built in one place (:func:`build_result`).
- :mod:`.metrics`: the paper's tracking indices and the rest (the torque's RMS and total
  variation, its roughness, the actor's share, the tick cost), as plain functions.
"""

from .batch import simulate_batch
from .loop import SimOptions, run_loop, simulate
from .metrics import (
    actor_share,
    estimate_rel_rms,
    roughness,
    roughness_ratio,
    run_record,
    saturated_fraction,
    summary,
    torque_max,
    torque_rms,
    torque_tv,
    tracking_indices,
    window_mask,
    with_tick_cost,
)
from .result import ARRAYS, SimulationResult, build_result, log_layout

__all__ = [
    "simulate_batch",
    "run_loop",
    "simulate",
    "SimOptions",
    "actor_share",
    "estimate_rel_rms",
    "roughness",
    "roughness_ratio",
    "run_record",
    "saturated_fraction",
    "summary",
    "torque_max",
    "torque_rms",
    "torque_tv",
    "tracking_indices",
    "window_mask",
    "with_tick_cost",
    "ARRAYS",
    "SimulationResult",
    "build_result",
    "log_layout",
]

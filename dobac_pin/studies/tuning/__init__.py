"""Every controller at its best under one stated budget: ``dobac_pin.tune`` on Optuna.

- :func:`tune`: one constrained study per controller, persisted and resumable, then the
  best of each on held-out noise seeds and a second reference (docs/tuning.md).
- :mod:`.space`: what a study searches for each controller, and how its point becomes a
  run specification (:func:`search_space`, :func:`apply`).
- :mod:`.study`: the study's sampler, constraint, trial loop and figures of merit;
  :mod:`.storage`: where it persists; :mod:`.evaluate`: a trial's run;
  :mod:`.validate`: the held-out runs; :mod:`.toml_out`: tuned.toml.
"""

from .space import Dimension, apply, gains_of, learns, search_space, tunable_controllers
from .tune import TUNED, TUNING, controller_list, load_tuning, tune

__all__ = [
    "Dimension",
    "apply",
    "gains_of",
    "learns",
    "search_space",
    "tunable_controllers",
    "TUNED",
    "TUNING",
    "controller_list",
    "load_tuning",
    "tune",
]

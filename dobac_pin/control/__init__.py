"""Controllers: the tracking law and what each controller adds to it, all compiled.

- :class:`DobacConfig`, :class:`RbfConfig`: every gain of the paper and every open choice.
- :class:`TrackingController`: the one extension point (the law of Eqs. 3 and 8 around
  a compiled estimate of the unknown term); :class:`DobacController` (Controllers 1
  and 2, and model-aware DOBAC), :class:`PdController`, :class:`OracleController`.
- The baselines of the controller arena (docs/controllers.md), all on the same law and
  gains: :class:`ComputedTorqueController` (``ctc``), :class:`MomentumObserverController`
  (``mob``), :class:`AdrcController` (``adrc``), :class:`DobController` (``dob``).
- :func:`make_controller` and :data:`REGISTRY`: every controller by name.
- :class:`ControllerState`: a controller's learned state, as a file (:mod:`.state_file`).
- The equations on their own: :mod:`.rbf`, :mod:`.actor`, :mod:`.critic`,
  :mod:`.observer`, :mod:`.estimator`, :mod:`.law`; the named array layouts: :mod:`.layout`.
"""

from .adrc import AdrcController
from .base import TrackingController
from .config import DobacConfig, RbfConfig
from .ctc import ComputedTorqueController
from .dob import DobController
from .dobac import DobacController, actor_normalisation
from .layout import Layout, OutLayout
from .mob import MomentumObserverController
from .oracle import OracleController, TrueDynamics
from .pd import PdController
from .registry import (
    ALIASES,
    CONTROLLERS,
    REGISTRY,
    ControllerEntry,
    canonical_name,
    make_controller,
)
from .state_file import ControllerState

__all__ = [
    "TrackingController",
    "DobacConfig",
    "RbfConfig",
    "DobacController",
    "actor_normalisation",
    "Layout",
    "OutLayout",
    "OracleController",
    "TrueDynamics",
    "PdController",
    "ALIASES",
    "CONTROLLERS",
    "REGISTRY",
    "ControllerEntry",
    "canonical_name",
    "make_controller",
    "ComputedTorqueController",
    "MomentumObserverController",
    "AdrcController",
    "DobController",
    "ControllerState",
]

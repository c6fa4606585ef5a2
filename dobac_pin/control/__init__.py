"""Controllers: the tracking law and what each controller adds to it, all compiled.

- :class:`LawConfig`: the law's k1, k2, period and torque limits, shared by every controller.
- Each controller's gains (:mod:`.gains`: :func:`gain_specs` lists them, with units,
  meanings, default rules, search and stable ranges): :class:`DobacGains` (with
  :class:`RbfConfig`, every gain of the paper and every open choice), :class:`DobGains`,
  :class:`MobGains`, :class:`AdrcGains`, and the empty ones of pd, ctc and the oracle.
- :class:`TrackingController`: the one extension point (the law of Eqs. 3 and 8 around
  a compiled estimate of the unknown term); :class:`DobacController` (Controllers 1
  and 2, and model-aware DOBAC), :class:`PdController`, :class:`OracleController`.
- The baselines of the controller arena (docs/controllers.md), all on the same law and
  gains: :class:`ComputedTorqueController` (``ctc``), :class:`MomentumObserverController`
  (``mob``), :class:`AdrcController` (``adrc``), :class:`DobController` (``dob``).
- Iterative learning control over episodes (:mod:`.ilc`): :class:`IlcController`
  (``ilc``, through the reference on ADRC) and :class:`IlcPdController` (``ilc_pd``, a
  torque on the law alone), with :class:`IlcGains` and :class:`IlcPdGains`; the hook they
  use (:class:`Schedule`, ``TrackingController.set_feedforward``) is any controller's.
- :func:`make_controller` and :data:`REGISTRY`: every controller by name.
- :class:`ControllerState`: a controller's learned state, as a file (:mod:`.state_file`).
- The equations on their own: :mod:`.rbf`, :mod:`.actor`, :mod:`.critic`,
  :mod:`.observer`, :mod:`.estimator`, :mod:`.law`; the named array layouts: :mod:`.layout`.
"""

from .adrc import AdrcController, AdrcGains
from .base import Schedule, TrackingController
from .config import DobacGains, LawConfig, RbfConfig
from .ctc import ComputedTorqueController, CtcGains
from .dob import DobController, DobGains
from .dobac import DobacController, actor_normalisation
from .gains import Gains, GainSpec, gain, gain_specs, set_gains
from .ilc import IlcController, IlcGains, IlcPdController, IlcPdGains
from .layout import Layout, OutLayout
from .mob import MobGains, MomentumObserverController
from .oracle import OracleController, OracleGains, TrueDynamics
from .pd import PdController, PdGains
from .registry import (
    ALIASES,
    CONTROLLERS,
    REGISTRY,
    ControllerEntry,
    canonical_name,
    make_controller,
    split_gain_name,
)
from .state_file import ControllerState

__all__ = [
    "TrackingController",
    "LawConfig",
    "DobacGains",
    "RbfConfig",
    "Gains",
    "GainSpec",
    "gain",
    "gain_specs",
    "set_gains",
    "split_gain_name",
    "AdrcGains",
    "CtcGains",
    "DobGains",
    "MobGains",
    "OracleGains",
    "PdGains",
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
    "IlcController",
    "IlcGains",
    "IlcPdController",
    "IlcPdGains",
    "Schedule",
    "ControllerState",
]

"""The plant and the controller of one run of a specification."""

from __future__ import annotations

from ..control.registry import make_controller
from ..model.arm import Arm
from ..model.perturb import nominal_arm
from .spec import RunSpec


def build_run(spec: RunSpec, name: str, arm: Arm, reference=None):
    """The plant and controller of one run of ``spec`` (the controller named ``name``):
    the plant from the true ``arm``, the controller from its nominal copy (``arm`` itself
    unless ``spec.model_error``, :func:`dobac_pin.model.perturb.nominal_arm`). An oracle
    still reads the truth of the plant."""
    reference = reference if reference is not None else spec.build_reference(arm)
    plant = spec.build_plant(arm)
    nominal = nominal_arm(arm, spec.model_error)
    controller = make_controller(
        name,
        nominal,
        spec.law,
        reference,
        spec.duration,
        plant=plant,
        gains=spec.gains_for(name, nominal),
    )
    return plant, controller, reference

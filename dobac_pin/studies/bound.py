"""A run specification bound to an arm: checked once, trusted above.

:func:`bind` (``RunSpec.bind(arm)``) runs every check of a specification that needs the
arm, in one place, before anything runs or is allocated: the payloads' frames, the
per-joint settings' lengths, the memory and work the runs take, the plant on its engine
(an arm MuJoCo cannot build, an oracle whose truth the engine plant is not), the
reference and its end. The layers above (the command line, :func:`dobac_pin.studies.run`)
take the :class:`BoundSpec` it returns as checked. The checks that need no arm run when
the specification is made (``RunSpec.__post_init__``: the controllers named once, the
sensor's cut-off below Nyquist at dt, a whole number of control periods).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, NamedTuple

from ..control.oracle import check_truth
from ..control.registry import canonical_name
from ..model.arm import Arm
from ..reference.base import Reference
from .references import check_reference_end

if TYPE_CHECKING:  # (a type only: spec.py imports this module for RunSpec.bind)
    from .spec import RunSpec


class BoundSpec(NamedTuple):
    """A specification checked on its arm (:func:`bind`), with its reference built.

    Attributes:
        arm: The true arm.
        spec: The specification.
        reference: The reference, built for the arm and checked to cover the run.
    """

    arm: Arm
    spec: RunSpec
    reference: Reference


def check_engine_plant(spec: RunSpec, arm: Arm, controllers=None) -> None:
    """Build the true plant of a run on another engine than Pinocchio, so that an arm the
    engine cannot build, or an oracle (among ``controllers``, default the spec's) whose
    truth it is not, is refused before anything runs."""
    if spec.engine == "pinocchio":
        return
    with warnings.catch_warnings():  # a check: the runs say what the plant warns of
        warnings.simplefilter("ignore")
        plant = spec.build_plant(arm)
    if any(canonical_name(c) == "oracle" for c in controllers or spec.controllers):
        check_truth(plant)


def bind(spec: RunSpec, arm: Arm) -> BoundSpec:
    """``spec`` checked on ``arm`` (see the module's docstring), with its reference.

    Args:
        spec: The run specification.
        arm: The true arm it runs on.

    Returns:
        The :class:`BoundSpec` (arm, spec, reference) the layers above trust.

    Raises:
        ConfigError: a setting that does not fit the arm (a frame it lacks, a per-joint
            setting of another length, a run over the memory budget, ...).
    """
    for payload in spec.plant.payloads:
        arm.frame_id(payload.frame)
    spec.check_joint_vectors(arm)
    spec.check_size(arm)  # before the reference's table or anything else is allocated
    check_engine_plant(spec, arm)
    reference = spec.build_reference(arm)
    check_reference_end(reference, spec.duration)
    return BoundSpec(arm, spec, reference)

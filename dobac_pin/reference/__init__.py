"""References: the target trajectory, as a tangent vector about the home configuration.

- :class:`ReferenceSample`: s, s', s'' at one time; :class:`Reference`: what a reference
  offers (``nv`` and ``sample(t)``).
- :class:`RampedSine`: the paper's sinusoid ramped up from rest (compiled).
- :class:`MinimumJerk`: point-to-point moves through waypoints.
- :class:`SampledReference` (a CSV file through a C2 spline) and
  :class:`CallableReference` (your own function with its exact derivatives); a run
  longer than the samples is refused unless they ``hold`` (:class:`ReferenceHoldWarning`).
"""

from .base import Reference, ReferenceSample, reference_range, sample_table
from .minjerk import MinimumJerk, minimum_jerk_profile
from .sampled import CallableReference, ReferenceHoldWarning, SampledReference
from .sine import RampedSine
from .task_space import TaskSpace

__all__ = [
    "Reference",
    "ReferenceSample",
    "reference_range",
    "sample_table",
    "MinimumJerk",
    "minimum_jerk_profile",
    "CallableReference",
    "ReferenceHoldWarning",
    "SampledReference",
    "RampedSine",
    "TaskSpace",
]

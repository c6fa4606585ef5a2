"""Actuator torque limits: read once from the model, applied by one compiled law.

The controller (clipping its own command at its nominal model's limits) and the plant
(its actuators saturating) both use :func:`saturate`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

# An effort limit of 0 (not given) or at least this much [N m or N] means no limit.
NO_LIMIT_ABOVE = 1e6


def effort_limits(model: pin.Model, enabled: bool = True) -> np.ndarray:
    """Per velocity coordinate, the URDF's effort limit; inf where it gives none (0 or
    absurdly large), and everywhere when ``enabled`` is False. Read-only."""
    effort = np.asarray(model.effortLimit, dtype=float).copy()
    limited = (effort > 0) & (effort < NO_LIMIT_ABOVE) if enabled else np.zeros(model.nv, bool)
    out = np.where(limited, effort, np.inf)
    out.flags.writeable = False
    return out


@njit(cache=True)
def saturate(u, limit, out):
    """out = u clipped to [-limit, limit] per entry (out may be u); returns whether any
    entry was clipped. A NaN stays NaN (so a diverging run is seen as such)."""
    clipped = False
    for j in range(u.shape[0]):
        x = u[j]
        if x > limit[j]:
            x = limit[j]
            clipped = True
        elif x < -limit[j]:
            x = -limit[j]
            clipped = True
        out[j] = x
    return clipped

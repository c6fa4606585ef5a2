"""The torques the controller does not know, as one compiled law:

    F(v) + tau_d(t) = viscous v + coulomb tanh(v / smoothing) + A sin(w t + phase) + offset

per joint, with every coefficient a row of the plant's parameter matrix E (rows E_*).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._validation import broadcast
from .config import PlantConfig, SinusoidalDisturbance

# Rows of E: friction, disturbance, the Coulomb smoothing velocity and the torque limit
# the actuators saturate at (inf: none).
E_VISCOUS, E_COULOMB, E_AMP, E_OMEGA, E_PHASE, E_OFFSET, E_SMOOTH, E_LIMIT, E_ROWS = range(9)


@njit(cache=True, inline="always")
def external_torque(t, v, E, out):
    """F(v) + tau_d(t) into out: viscous v + coulomb tanh(v / smoothing) + A sin(w t + p) + c."""
    for j in range(v.shape[0]):
        out[j] = (
            E[E_VISCOUS, j] * v[j]
            + E[E_COULOMB, j] * np.tanh(v[j] / E[E_SMOOTH, j])
            + E[E_AMP, j] * np.sin(E[E_OMEGA, j] * t + E[E_PHASE, j])
            + E[E_OFFSET, j]
        )


def unknowns_matrix(config: PlantConfig, nv: int, limit: np.ndarray) -> np.ndarray:
    """E for a plant of nv joints: the config's friction and disturbance per joint, and
    the actuators' torque limit (``limit``, inf where none)."""
    fr = config.friction
    dist = config.disturbance or SinusoidalDisturbance()
    E = np.zeros((E_ROWS, nv))
    E[E_VISCOUS] = broadcast(fr.viscous, nv, "viscous")
    E[E_COULOMB] = broadcast(fr.coulomb, nv, "coulomb")
    for row, key in (
        (E_AMP, "amplitude"),
        (E_OMEGA, "omega"),
        (E_PHASE, "phase"),
        (E_OFFSET, "offset"),
    ):
        E[row] = broadcast(getattr(dist, key), nv, key)
    E[E_SMOOTH] = fr.smoothing
    E[E_LIMIT] = limit
    return E

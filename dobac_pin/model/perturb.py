"""The nominal model's error: the arm as the controller believes it to be, its inertial
parameters off the true (URDF) arm's by a seeded relative amount.

:class:`NominalError` says how much (``relative``) and which draw (``seed``);
:func:`nominal_arm` makes the controller's copy of an arm. Each body of the Pinocchio
model (a joint's body: the links rigidly attached to it, merged by the URDF parser, with
the joints locked at load time) gets

    m' = (1 + e_m) m,   c'_i = (1 + e_c,i) c_i (i = x, y, z),   I'_c = (1 + e_I) I_c

with m the mass, c the centre of mass in the joint's frame and I_c the rotational
inertia about the centre of mass; the five e_* are drawn uniform in [-relative,
relative] from ``numpy.random.Generator(PCG64(seed))``, body after body in joint order.
One factor scales the whole I_c, so that it stays positive definite and keeps the
triangle inequality of its principal moments (a physically valid body); the centre of
mass moves along each axis. The true plant keeps the URDF's values: the error is the
controller's alone.
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._validation import is_bool, is_finite, is_real
from ..exceptions import ConfigError
from .arm import Arm

MAX_RELATIVE = 0.9  # beyond, a mass could be scaled to a tenth or less: no longer a model of it
# The factors of one body, in the order they are drawn.
FACTORS = ("mass", "com_x", "com_y", "com_z", "inertia")


@dataclass(frozen=True)
class NominalError:
    """A seeded relative error of every body's mass, centre of mass and rotational
    inertia in the controller's nominal model (see the module's docstring).

    ``relative``: the largest relative error, from 0 to 0.9 (0.2: up to +-20 %);
    ``seed``: the draw (an integer >= 0).
    """

    relative: float = 0.2
    seed: int = 0

    def __post_init__(self) -> None:
        r = self.relative
        if not (is_real(r) and is_finite(r) and 0 <= r <= MAX_RELATIVE):
            raise ConfigError(
                "relative",
                r,
                f"must be a number from 0 to {MAX_RELATIVE} (a "
                "relative error: 0.2 is up to +-20 %)",
            )
        if not isinstance(self.seed, numbers.Integral) or is_bool(self.seed) or self.seed < 0:
            raise ConfigError("seed", self.seed, "must be an integer >= 0")
        object.__setattr__(self, "relative", float(r))
        object.__setattr__(self, "seed", int(self.seed))

    def factors(self, model: pin.Model) -> np.ndarray:
        """The relative errors e of each body, (njoints - 1, 5) in :data:`FACTORS` order."""
        rng = np.random.Generator(np.random.PCG64(self.seed))
        return rng.uniform(-self.relative, self.relative, size=(model.njoints - 1, len(FACTORS)))

    def replace(self, **changes) -> NominalError:
        return dataclasses.replace(self, **changes)

    def record(self) -> dict:
        """The settings as plain data (a result's ``meta["model_error"]``)."""
        return dataclasses.asdict(self)


def perturbed_model(model: pin.Model, error: NominalError) -> pin.Model:
    """A copy of ``model`` with each body's inertial parameters scaled by ``error``'s
    factors (the kinematics, limits and frames as they are)."""
    nominal = model.copy()
    for jid, e in enumerate(error.factors(model), start=1):
        body = model.inertias[jid]
        nominal.inertias[jid] = pin.Inertia(
            body.mass * (1.0 + e[0]), body.lever * (1.0 + e[1:4]), body.inertia * (1.0 + e[4])
        )
    return nominal


def nominal_arm(arm: Arm, error: NominalError | None) -> Arm:
    """The arm as a controller with ``error`` knows it: a copy whose model has the
    perturbed inertias and everything else of ``arm`` (name, home, tool frame, URDF path,
    visuals, mesh folders), with its own ``pin.Data``. ``arm`` itself when ``error`` is
    None."""
    if error is None:
        return arm
    if not isinstance(error, NominalError):
        raise ConfigError("model_error", error, "must be a NominalError (or None)")
    return dataclasses.replace(arm, model=perturbed_model(arm.model, error))

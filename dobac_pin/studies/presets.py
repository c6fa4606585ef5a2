"""The paper's two studies as named run specifications: arm, gains, plant, reference, timing.

``paper_simulation()`` is Sec. 4.1 (2-DOF horizontal arm); ``paper_payload(mp)`` is
Sec. 4.2 (single-link rig with a payload of mp kg at the tip). Every number the paper
prints is here or in the presets of :class:`dobac_pin.control.LawConfig` and
:class:`dobac_pin.control.DobacGains` (Controllers 1 and 2, model-aware DOBAC, and dob,
DOBAC's observer alone, at the paper's observer gain); what it does not
print is marked as our choice. The duration (40 s) is not printed in the paper either;
the indices are over its "last 20 s".
"""

from __future__ import annotations

import math

from ..control.config import DobacGains, LawConfig
from ..control.dob import DobGains
from ..plant.config import Friction, Payload, PlantConfig, SinusoidalDisturbance
from ..reference.sine import RampedSine
from .spec import ArmSource, RunSpec

PAPER_CONTROLLERS = ("controller1", "controller2", "pd", "oracle")


def paper_gains(dobac: DobacGains) -> dict:
    """The paper's gains for DOBAC's controllers, each its own instance, and for dob (its
    observer alone, at the paper's a); the other controllers run at their defaults."""
    return {
        "controller1": dobac,
        "controller2": dobac.replace(),
        "dobac_model": dobac.replace(),
        "dob": DobGains(observer_bandwidth=dobac.observer_bandwidth),
    }


def paper_simulation() -> RunSpec:
    """Sec. 4.1: the 2-DOF arm, F(v) = diag(5.3, 1.1) v, tau_d = [3 sin t, 0.2 sin t]."""
    return RunSpec(
        study="paper_simulation",
        arm=ArmSource("two_link_planar"),
        law=LawConfig.paper_simulation(),
        gains=paper_gains(DobacGains.paper_simulation()),
        plant=PlantConfig(
            friction=Friction(viscous=(5.3, 1.1)),  # fd1, fd2 [N m s]
            disturbance=SinusoidalDisturbance(amplitude=(3.0, 0.2), omega=(1.0,)),  # [N m]
        ),
        reference=RampedSine(amplitude=(0.6, 0.8), omega=(3.14,)),  # [rad]
        duration=40.0,
        window=20.0,
        controllers=PAPER_CONTROLLERS,
        paper={
            "Mz": {"controller1": [0.0009, 0.0058], "controller2": [0.0021, 0.0103]},
            "unit": "rad",
            # what the paper's Mz is over: the last 20 s of a 40 s run [s]
            "duration_s": 40.0,
            "window_s": 20.0,
        },
    )


# The single-link rig's unknown effects (Sec. 4.2), which the paper does not quantify.
# Our choices, for a servo joint of this size (Jr = 0.3 kg m^2 is far above a motor
# rotor's own inertia, so the joint carries a heavy hub or gear stage; the URDF's effort
# limit is 30 N m, the motion itself needs about 2.6 N m at no load):
#  - viscous friction 0.3 N m s/rad: ~0.16 N m at the reference's peak rate (0.55 rad/s);
#  - Coulomb friction 0.8 N m (2.7 % of the effort limit, ~30 % of the no-load torque:
#    bearings, seals and gear mesh of a geared or hub-loaded joint), smoothed by tanh over
#    0.01 rad/s so the plant stays smooth for RK4;
#  - disturbance 0.2 sin(2 t) + 0.05 N m: a small periodic load (cable drag, cogging).
# How much the payload hurts Controller 1 depends on how large these are: see
# docs/reproduction.md.
SINGLE_LINK_FRICTION = Friction(viscous=(0.3,), coulomb=(0.8,), smoothing=0.01)
SINGLE_LINK_DISTURBANCE = SinusoidalDisturbance(amplitude=(0.2,), omega=(2.0,), offset=(0.05,))


def paper_payload(payload_kg: float = 0.0) -> RunSpec:
    """Sec. 4.2: the single-link rig with a point payload of ``payload_kg`` at the tip.

    The reference is ``10 [1 - cos(3.14 t)] [1 - exp(-t)]`` read in degrees (the paper prints
    no unit; 10 rad would be 3 turns, far outside a link's range, and the rig's encoder
    counts in degrees): a 0-20 degree swing, bias = A = 10 deg, phase = -pi/2.
    """
    amp = math.radians(10.0)
    payloads = (Payload(payload_kg, "tip"),) if payload_kg > 0 else ()
    return RunSpec(
        study="paper_payload",
        arm=ArmSource("single_link"),
        law=LawConfig.paper_payload(),
        gains=paper_gains(DobacGains.paper_payload()),
        plant=PlantConfig(
            friction=SINGLE_LINK_FRICTION, disturbance=SINGLE_LINK_DISTURBANCE, payloads=payloads
        ),
        reference=RampedSine(amplitude=(amp,), omega=(3.14,), phase=(-math.pi / 2,), bias=(amp,)),
        duration=40.0,
        window=20.0,
        controllers=PAPER_CONTROLLERS,
        paper={
            "Mz_growth": {
                "controller1": {"0.5": 0.016, "1.0": 0.055},
                "controller2": {"0.5": 2.0, "1.0": 2.3},
            }
        },
    )


STUDIES = {"paper_simulation": paper_simulation, "paper_payload": paper_payload}

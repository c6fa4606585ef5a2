"""Which physics engine integrates the true plant: Pinocchio (default) or MuJoCo.

The names are checked here, without importing MuJoCo (an optional dependency: ``pip
install 'dobac-pin[mujoco]'``); :func:`make_plant` imports it when a MuJoCo plant is built.
docs/engines.md says what is the same on both engines and what differs.
"""

from __future__ import annotations

from ..exceptions import ConfigError
from ..model.arm import Arm
from .config import PlantConfig
from .pinocchio_plant import Plant

ENGINES = ("pinocchio", "mujoco")
# MuJoCo's integrators, by their MJCF names: RK4 (the one to compare with Pinocchio's
# RK4), Euler (semi-implicit, damping implicit), implicit and implicitfast (implicit in
# the velocity-dependent forces; what MuJoCo recommends for arms).
MUJOCO_INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


def check_engine(engine: str, integrator: str = "RK4", config: PlantConfig | None = None) -> None:
    """Refuse an unknown engine or MuJoCo integrator, and the combinations that mean
    nothing: a MuJoCo integrator on the Pinocchio engine, the Pinocchio plant's Euler
    (``config.integrator``) on MuJoCo."""
    if engine not in ENGINES:
        raise ConfigError("engine", engine, f"must be one of {', '.join(ENGINES)}")
    if integrator not in MUJOCO_INTEGRATORS:
        raise ConfigError("mujoco_integrator", integrator,
                          f"must be one of {', '.join(MUJOCO_INTEGRATORS)}")  # fmt: skip
    if engine == "pinocchio" and integrator != "RK4":
        raise ConfigError("mujoco_integrator", integrator, "applies to engine = 'mujoco' only "
                          "(this run's engine is 'pinocchio')")  # fmt: skip
    if engine == "mujoco" and config is not None and config.integrator != "rk4":
        raise ConfigError("plant.integrator", config.integrator,
                          "is the Pinocchio plant's integrator: with engine = 'mujoco' give "
                          "MuJoCo's (mujoco_integrator = 'Euler')")  # fmt: skip


def make_plant(arm: Arm, config: PlantConfig, engine: str = "pinocchio",
               integrator: str = "RK4") -> Plant:  # fmt: skip
    """The true plant of ``arm`` on ``engine`` (``integrator``: MuJoCo's, by name)."""
    check_engine(engine, integrator, config)
    if engine == "pinocchio":
        return Plant(arm, config)
    try:
        from .mujoco_plant import MujocoPlant  # MuJoCo: imported when asked for
    except ImportError:
        raise ConfigError("engine", engine,
                          "needs MuJoCo: pip install 'dobac-pin[mujoco]'") from None  # fmt: skip
    return MujocoPlant(arm, config, integrator)

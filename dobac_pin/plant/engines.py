"""Which physics engine integrates the true plant: Pinocchio (default) or MuJoCo.

The names are checked without importing MuJoCo (an optional dependency: ``pip install
'dobac-pin[mujoco]'``, :mod:`dobac_pin.plant.engine_choice`); :func:`make_plant` imports
the MuJoCo plant, and with it MuJoCo, only when one is built.
docs/engines.md says what is the same on both engines and what differs.
"""

from __future__ import annotations

from ..exceptions import ConfigError
from ..model.arm import Arm
from .config import PlantConfig
from .engine_choice import ENGINES, MUJOCO_INTEGRATORS, check_engine, check_mujoco_model
from .pinocchio_plant import Plant

__all__ = [
    "ENGINES",
    "MUJOCO_INTEGRATORS",
    "check_engine",
    "check_mujoco_model",
    "engine_record",
    "engine_text",
    "make_plant",
]


def make_plant(
    arm: Arm,
    config: PlantConfig,
    engine: str = "pinocchio",
    integrator: str = "RK4",
    mujoco_model: str | None = None,
) -> Plant:
    """The true plant of ``arm`` on ``engine`` (``integrator``: MuJoCo's, by name;
    ``mujoco_model``: an MJCF file to build MuJoCo's model from instead of the URDF)."""
    check_engine(engine, integrator, config)
    check_mujoco_model(mujoco_model, engine)
    if engine == "pinocchio":
        return Plant(arm, config)
    try:
        from .mujoco_plant import MujocoPlant  # MuJoCo, optional: imported when asked for
    except ImportError:
        raise ConfigError(
            "engine", engine, "needs MuJoCo: pip install 'dobac-pin[mujoco]'"
        ) from None
    return MujocoPlant(arm, config, integrator, mjcf=mujoco_model)


def engine_record(
    engine: str = "pinocchio",
    integrator: str = "RK4",
    config: PlantConfig | None = None,
    mujoco_model: str | None = None,
    model_gap: float | None = None,
) -> dict:
    """What an output (metrics.json, the arena's files) records of the engine that
    integrated the true plant, so that a reader can tell a MuJoCo run from a Pinocchio
    one: ``name``, ``integrator`` (MuJoCo's by its MJCF name, or the Pinocchio plant's
    ``config.integrator``), ``version`` and ``substeps``; for an MJCF plant its ``model``
    file and ``model_gap`` (relative, :attr:`MujocoPlant.model_gap`, when measured)."""
    config = config or PlantConfig()
    if engine == "mujoco":
        import mujoco  # (installed: the plant was built on it)

        record = {"name": "mujoco", "integrator": integrator, "version": mujoco.__version__}
        if mujoco_model is not None:
            record["model"] = mujoco_model
            if model_gap is not None:
                record["model_gap"] = float(model_gap)
    else:
        import pinocchio

        record = {
            "name": "pinocchio",
            "integrator": config.integrator,
            "version": pinocchio.__version__,
        }
    record["substeps"] = config.substeps
    return record


def engine_text(record: dict) -> str:
    """One line of :func:`engine_record`'s record, for a facts line: "engine mujoco 4.1.0,
    integrator RK4, model arm.xml (gap 0.012)"."""
    text = f"engine {record['name']} {record['version']}, integrator {record['integrator']}"
    if record.get("substeps", 1) != 1:
        text += f" ({record['substeps']} substeps)"
    if "model" in record:
        gap = f" (gap {record['model_gap']:.3g})" if "model_gap" in record else ""
        text += f", model {record['model']}{gap}"
    return text

"""Which physics engine integrates the true plant: Pinocchio (default) or MuJoCo.

The names are checked here, without importing MuJoCo (an optional dependency: ``pip
install 'dobac-pin[mujoco]'``); :func:`make_plant` imports it when a MuJoCo plant is built.
docs/engines.md says what is the same on both engines and what differs.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ..exceptions import ConfigError, shown
from ..model.arm import Arm
from ..model.validate import MAX_URDF_BYTES
from .config import PlantConfig
from .mjcf_files import check_mjcf_files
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
        raise ConfigError(
            "mujoco_integrator", integrator, f"must be one of {', '.join(MUJOCO_INTEGRATORS)}"
        )
    if engine == "pinocchio" and integrator != "RK4":
        raise ConfigError(
            "mujoco_integrator",
            integrator,
            "applies to engine = 'mujoco' only (this run's engine is 'pinocchio')",
        )
    if engine == "mujoco" and config is not None and config.integrator != "rk4":
        raise ConfigError(
            "plant.integrator",
            config.integrator,
            "is the Pinocchio plant's integrator: with engine = 'mujoco' give "
            "MuJoCo's (mujoco_integrator = 'Euler')",
        )


def check_mujoco_model(path, engine: str = "mujoco") -> str | None:
    """Refuse an MJCF file (the MuJoCo plant's model instead of the arm's URDF) on another
    engine than MuJoCo, that is no file, larger than a URDF may be (``MAX_URDF_BYTES``) or
    not MJCF (its root element is not ``<mujoco>``: MuJoCo would read a URDF given here as
    one, silently); returns the path as a string (None for None)."""
    if path is None:
        return None
    if not isinstance(path, str | os.PathLike) or not os.fspath(path):
        raise ConfigError("mujoco_model", path, "must be the path of an MJCF (.xml) file")
    text = os.fspath(path)
    if engine != "mujoco":
        raise ConfigError(
            "mujoco_model",
            text,
            f"applies to engine = 'mujoco' only (this run's engine is {shown(engine)})",
        )
    file = Path(text)
    if not file.is_file():
        what = (
            "is a folder"
            if file.is_dir()
            else "is not a regular file (a FIFO, a device)"
            if file.exists()
            else "does not exist"
        )
        raise ConfigError("mujoco_model", text, f"{what}: give an MJCF file")
    if file.stat().st_size > MAX_URDF_BYTES:
        raise ConfigError(
            "mujoco_model",
            text,
            f"is larger than the {MAX_URDF_BYTES >> 20} MiB a robot model may have here",
        )
    try:
        _, root = next(ET.iterparse(text, events=("start",)))
    except (ET.ParseError, StopIteration, OSError, UnicodeError) as exc:
        raise ConfigError("mujoco_model", text, f"is not an XML file ({exc})") from None
    if root.tag != "mujoco":
        raise ConfigError(
            "mujoco_model",
            text,
            f"is not MJCF: its root element is <{root.tag}>, MJCF's is <mujoco>",
        )
    check_mjcf_files(text)  # what it includes and loads, before MuJoCo opens any of it
    return text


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
        from .mujoco_plant import MujocoPlant  # MuJoCo: imported when asked for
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

"""The physics engines' names and the checks of an engine choice, without MuJoCo.

Which engines integrate the true plant (Pinocchio, the default, or MuJoCo), MuJoCo's
integrators by their MJCF names, and the checks of a choice of them and of an MJCF file:
checked here without importing MuJoCo (an optional dependency). The plants themselves
are built by :func:`dobac_pin.plant.engines.make_plant`.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ..exceptions import ConfigError, shown
from ..model.validate import MAX_URDF_BYTES
from .config import PlantConfig
from .mjcf_files import check_mjcf_files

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

"""The files a simulating command reads, which no output of it may overwrite
(:func:`dobac_pin._validation.check_paths`)."""

from __future__ import annotations

import argparse

from .._validation import PathRole
from ..model.arm import Arm
from ..studies.references import ReferenceSpec
from ..studies.spec import RunSpec


def run_inputs(args: argparse.Namespace, arm: Arm, spec: RunSpec) -> list[PathRole]:
    """Every file a simulating command reads (what :func:`~dobac_pin._validation.
    check_paths` keeps its outputs off): the arm's URDF, the TOML file, a CSV reference,
    the MJCF file and the learned states it starts from."""
    reference = spec.reference
    csv = (
        reference.params.get("file")
        if isinstance(reference, ReferenceSpec) and reference.kind == "csv"
        else None
    )
    found = [
        ("--robot", arm.urdf, "the arm's URDF"),
        ("--config", getattr(args, "config", None), "the TOML file"),
        ("--reference", csv, "the CSV reference"),
        ("--mjcf", spec.mujoco_model, "the MJCF file"),
    ]
    found += [("--initial-state", p, "a learned state") for p in getattr(args, "initial_state", [])]
    return found

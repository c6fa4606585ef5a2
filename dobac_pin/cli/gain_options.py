"""The command line's ``--gain CONTROLLER.GAIN=VALUE``: one controller's gain, read in
its own type (``dobac_pin.control.gains.parse_gain``), the same dotted names as TOML's
``[gains.NAME]`` tables and sweep grids."""

from __future__ import annotations

import argparse

from ..control.gains import parse_gain
from ..control.registry import canonical_name, split_gain_name
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..studies.spec import RunSpec
from .arg_types import case_insensitive


def gain_setting(text: str) -> tuple[str, str]:
    """An argparse type: ``CONTROLLER.GAIN=VALUE`` (the name and the value's text, which
    the gain's own type reads, :func:`gain_changes`)."""
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    head, dot, rest = name.partition(".")
    name = case_insensitive([head])[0] + dot + rest  # (ADRC.bandwidth is adrc's)
    if not sep or "." not in name or not value:
        raise argparse.ArgumentTypeError(
            f"--gain takes CONTROLLER.GAIN=VALUE (e.g. adrc.bandwidth=320), got {text!r}"
        )
    return name, value


def gain_changes(spec: RunSpec, arm: Arm, settings) -> dict:
    """``--gain`` settings (name, text) as dotted gain values, each read in its gain's
    type (an unknown controller or gain: ControllerNotFound / GainNotFound, did-you-mean)."""
    changes: dict = {}
    for dotted, text in settings:
        name, gain = split_gain_name(dotted)
        key = f"{name}.{gain}"
        if key in changes:
            raise ConfigError(f"--gain {dotted}", text, "is given twice: give each gain once")
        changes[key] = parse_gain(spec.gains_for(name, arm), gain, text, name)
    return changes


def check_gains_run(settings, controllers) -> None:
    """Refuse a ``--gain`` of a controller the command does not run (it would do nothing)."""
    running = {canonical_name(c) for c in controllers}
    for dotted, text in settings:
        name, _ = split_gain_name(dotted)
        if name not in running:
            raise ConfigError(
                f"--gain {dotted}",
                text,
                f"sets a gain of {name}, which this run does not run "
                f"(--controllers {','.join(controllers)})",
            )


def add_gain_option(p: argparse.ArgumentParser) -> None:
    """``--gain``, repeatable (every command that simulates takes it)."""
    p.add_argument(
        "--gain",
        type=gain_setting,
        action="append",
        default=[],
        metavar="CONTROLLER.GAIN=VALUE",
        help="set one controller's gain, e.g. adrc.bandwidth=320 or dobac.actor_rbf.width=3 "
        "(repeatable; docs/controllers.md lists every gain)",
    )

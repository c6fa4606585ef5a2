"""The command line's argument types: numbers, names, payloads, folders checked as argparse
reads them (each a one-line usage error), and the option given once."""

from __future__ import annotations

import argparse
import math
import weakref
from pathlib import Path

from ..control.registry import REGISTRY
from ..exceptions import shown
from ..plant.config import Payload


class StoreOnce(argparse.Action):
    """argparse's ``store``, refusing an option given twice (``--lock a --lock b`` would
    silently lock b only, ``--duration 1 --duration 5`` run 5 s): a usage error. What was
    given is tracked per namespace, outside it (the namespace holds only the options)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._given: weakref.WeakValueDictionary = weakref.WeakValueDictionary()

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if self._given.get(id(namespace)) is namespace:
            name = option_string or self.dest
            parser.error(
                f"{name} is given twice ({_shown(getattr(namespace, self.dest))}, "
                f"then {_shown(values)}): give it once"
            )
        self._given[id(namespace)] = namespace
        setattr(namespace, self.dest, values)


def _shown(value) -> str:
    if isinstance(value, list | tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def refuse_repeats(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make every single-value option ``parser`` is given from now on (action ``store``,
    the default; its argument groups share the registry) a :class:`StoreOnce`."""
    parser.register("action", None, StoreOnce)
    parser.register("action", "store", StoreOnce)
    return parser


def positive_float(name: str, allow_inf: bool = False):
    """An argparse type: a number > 0 (finite unless ``allow_inf``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a number, got {shown(text)}"
            ) from None
        if not value > 0 or (value == float("inf") and not allow_inf):
            limit = "> 0 (inf: no waiting)" if allow_inf else "finite and > 0"
            raise argparse.ArgumentTypeError(f"{name} must be {limit}, got {shown(text)}")
        return value

    return parse


def positive_int(name: str):
    """An argparse type: an integer >= 1."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1, got {shown(text)}")
        return value

    return parse


def number(name: str, integer: bool = False):
    """An argparse type: a finite number (an integer if ``integer``); its range is the
    setting's own check (a ConfigError naming the flag, see :func:`sensor_setting`)."""

    def parse(text: str) -> float | int:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{name} must be {kind}, got {shown(text)}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {shown(text)}")
        return value

    return parse


def names(text: str) -> list[str]:
    """An argparse type: comma-separated names."""
    return [x.strip() for x in text.split(",") if x.strip()]


def q_home(text: str) -> str | tuple[float, ...]:
    """An argparse type: ``mid`` or comma-separated finite numbers."""
    if text.strip().lower() == "mid":
        return "mid"
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(x) for x in values):
        raise argparse.ArgumentTypeError(
            "--q-home takes mid or comma-separated finite numbers (one per joint), got "
            f"{shown(text)}"
        )
    return values


def folder(name: str):
    """An argparse type: the path of an existing folder (a typo is refused, not ignored;
    ``name`` says what the folder is for)."""

    def parse(text: str) -> str:
        if not Path(text).is_dir():
            what = "is a file" if Path(text).exists() else "does not exist"
            raise argparse.ArgumentTypeError(
                f"{shown(text)} {what}: give an existing {name} folder"
            )
        return text

    return parse


def payload(text: str) -> Payload:
    mass, sep, frame = text.partition("@")
    try:
        m = float(mass)
    except ValueError:
        m = float("nan")
    if not sep or not frame or not (m >= 0 and m < float("inf")):
        raise argparse.ArgumentTypeError(
            f"--payload takes KG@FRAME (e.g. 1.5@tool0), got {shown(text)}"
        )
    return Payload(m, frame)


def case_insensitive(names) -> list[str]:
    """Controller names as the registry spells them where only their case differs
    (``--controllers PD`` is pd); others as given (refused later, with a did-you-mean)."""
    spelled = [*REGISTRY, *(a for e in REGISTRY.values() for a in e.aliases)]
    known = {n.lower(): n for n in spelled}
    return [n if n in spelled else known.get(n.lower(), n) for n in names]

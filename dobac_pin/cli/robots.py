"""``dobac-pin robots``: the example-robot-data models that load as fixed-base models,
arms first, then the other ones (hands, upper bodies, mobile manipulators)."""

from __future__ import annotations

import sys

from ..model.catalog import list_fixed_base_models
from ..progress import ProgressBar

_ROW = "  {:<28} {:>6} {:>4} {:>4}  {}"


def add_robots_parser(subparsers) -> None:
    rob = subparsers.add_parser(
        "robots",
        help="list the example-robot-data arms that load as fixed-base arms",
        description="List the example-robot-data models that load as fixed-base models, with "
        "their joint counts: the arms (a serial chain ending in one end effector), "
        "then the other fixed-base models (hands, upper bodies, ...). The first "
        "call loads every model (tens of seconds); the list is then cached.",
    )
    rob.add_argument("--refresh", action="store_true", help="rebuild the cached list")
    rob.set_defaults(func=cmd_robots)


def _section(title: str, models: list[dict], last: str) -> None:
    print(title)
    print(_ROW.format("robot", "joints", "nq", "nv", last))
    for m in models:
        lock = f"  --lock {','.join(m['lock'])}" if m.get("lock") else ""
        print(_ROW.format(m["name"], m["joints"], m["nq"], m["nv"], m.get("why", "") + lock))


def cmd_robots(args) -> int:
    # The first call loads every model: a bar on a terminal's stderr, stdout keeps the list.
    bar = ProgressBar("loading robot models", enabled=sys.stderr.isatty())
    models = list_fixed_base_models(refresh=args.refresh, progress=bar)
    arms = [m for m in models if m.get("kind", "arm") == "arm"]
    other = [m for m in models if m.get("kind", "arm") != "arm"]
    _section("arms (load any with --robot NAME):", arms, "shape")
    print()
    _section("other fixed-base models (they load, but are not one arm):", other, "why")
    print(f"{len(arms)} arms, {len(other)} other fixed-base models")
    return 0

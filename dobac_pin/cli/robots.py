"""``dobac-pin robots``: the example-robot-data models that load as fixed-base arms."""

from __future__ import annotations

from ..model.catalog import list_fixed_base_arms


def add_robots_parser(subparsers) -> None:
    rob = subparsers.add_parser(
        "robots", help="list the example-robot-data arms that load as fixed-base arms",
        description="List the example-robot-data models that load as usable fixed-base arms, "
                    "with their joint counts.",
    )  # fmt: skip
    rob.add_argument("--refresh", action="store_true", help="rebuild the cached list")
    rob.set_defaults(func=cmd_robots)


def cmd_robots(args) -> int:
    arms = list_fixed_base_arms(refresh=args.refresh)
    print(f"{'robot':<28} {'joints':>6} {'nq':>4} {'nv':>4}")
    for a in arms:
        lock = f"  --lock {','.join(a['lock'])}" if a.get("lock") else ""
        print(f"{a['name']:<28} {a['joints']:>6} {a['nq']:>4} {a['nv']:>4}{lock}")
    print(f"{len(arms)} fixed-base arms (load any with --robot NAME)")
    return 0

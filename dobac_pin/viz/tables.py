"""Text tables of a run's metrics, as the command line and the scenarios print them.

Joint and run names are printed whole up to :data:`NAME_CHARS` characters (a longer
one is cut in the middle: :func:`~dobac_pin.exceptions.elide`): a table with a column per
joint when it fits in :data:`WIDTH` characters, else a row per joint (a column per
run). Each joint carries its own unit (rad, or m for a prismatic joint), read from the
records' ``units``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from ..exceptions import elide

INDICES = ("Mz", "mu", "sigma")
# Printed after the indices where the records have them: the torque's roughness per joint
# (dobac_pin.sim.metrics.roughness), then its worst joint over pd's (roughness_ratio).
ROUGHNESS = "roughness"
WIDTH = 100  # [characters] widest table with a column per joint
NAME_CHARS = 48  # [characters] the longest joint or run name a table prints whole


def fmt_vector(values: Iterable[float], spec: str = ".4g") -> str:
    return "(" + ", ".join(format(x, spec) for x in values) + ")"


def _joints(first: Mapping, nv: int, joints: Iterable[str] | None) -> list[str]:
    names = list(joints) if joints is not None else list(first.get("joints") or [])
    names = [elide(n, NAME_CHARS) for n in names]
    return names if len(names) == nv else [f"joint {j + 1}" for j in range(nv)]


def _units(first: Mapping, key: str, nv: int) -> list[str]:
    units = list((first.get("units") or {}).get(key) or [])
    return units if len(units) == nv else ["rad"] * nv


def metrics_table(
    runs: Mapping[str, dict],
    paper: Mapping[str, Iterable[float]] | None = None,
    joints: Iterable[str] | None = None,
) -> str:
    """Mz, mu and sigma per joint, one block each, and the torque's roughness where every
    record has it; the paper's Mz beside (``paper``: Mz by controller). A column per joint
    when the table fits in :data:`WIDTH` characters, else a row per joint and a column per
    run; names over :data:`NAME_CHARS` cut in the middle. Where the records carry
    ``roughness_ratio`` (pd ran beside them), a last line gives each run's."""
    runs = {elide(k, NAME_CHARS): r for k, r in runs.items()}
    first = next(iter(runs.values()))
    nv = len(first["Mz"])
    names = _joints(first, nv, joints)
    keys = INDICES + ((ROUGHNESS,) if all(ROUGHNESS in r for r in runs.values()) else ())
    blocks = [_by_joint_column(runs, key, names, _units(first, key, nv), paper) for key in keys]
    if max(len(line) for block in blocks for line in block) > WIDTH:
        blocks = [_by_joint_row(runs, key, names, _units(first, key, nv), paper) for key in keys]
    ratios = {k: r["roughness_ratio"] for k, r in runs.items() if "roughness_ratio" in r}
    if ratios:
        shown = ", ".join(f"{k} {v:.3g}" for k, v in ratios.items())
        blocks.append([f"roughness ratio (worst joint over pd's): {shown}"])
    return "\n\n".join("\n".join(block) for block in blocks)


def _paper_for(paper, rec: Mapping):
    return paper.get(rec.get("controller")) if paper else None


def _by_joint_column(runs, key, names, units, paper) -> list[str]:
    """A row per run, a column per joint (the unit in the title when all joints share it)."""
    same = len(set(units)) == 1
    heads = names if same else [f"{n} [{u}]" for n, u in zip(names, units, strict=True)]
    col = max(12, *(len(h) + 2 for h in heads))
    title = f"{key} [{units[0]}]" if same else key
    width = max(len(title) + 2, *(len(k) + 2 for k in runs))
    head = f"{title:<{width}}" + "".join(f"{h:>{col}}" for h in heads)
    lines = [head, "-" * len(head)]
    for name, rec in runs.items():
        row = f"{name:<{width}}" + "".join(f"{x:>{col}.4g}" for x in rec[key])
        ref = _paper_for(paper, rec) if key == "Mz" else None
        if ref is not None:
            row += "   paper " + fmt_vector(ref)
        lines.append(row)
    return lines


def _by_joint_row(runs, key, names, units, paper) -> list[str]:
    """A row per joint (its name and unit), a column per run, then the paper's Mz."""
    labels = [f"{n} [{u}]" for n, u in zip(names, units, strict=True)]
    refs = {k: _paper_for(paper, r) for k, r in runs.items()} if key == "Mz" else {}
    refs = {k: v for k, v in refs.items() if v is not None}
    cols = list(runs) + [f"paper {runs[k].get('controller', k)}" for k in refs]
    width = max(len(key) + 2, *(len(s) + 2 for s in labels))
    col = max(11, *(len(c) + 2 for c in cols))
    head = f"{key:<{width}}" + "".join(f"{c:>{col}}" for c in cols)
    lines = [head, "-" * len(head)]
    for j, label in enumerate(labels):
        values = [rec[key][j] for rec in runs.values()] + [ref[j] for ref in refs.values()]
        lines.append(f"{label:<{width}}" + "".join(f"{x:>{col}.4g}" for x in values))
    return lines

"""The controller arena's records as a table: each cell's figures (:func:`cell_figures`),
the controllers by (arm, condition) with every Mz over pd's in the same column
(:class:`ArenaTable`, :func:`assemble`), and the encoder study's series
(:func:`encoder_series`). :mod:`dobac_pin.studies.arena` makes and runs the cells."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

BASELINE = "pd"  # the controller every cell's Mz is compared with

# The figures of a cell, each the worst over the arm's joints (all four arms' joints are
# revolute: Mz in rad, torques in N m).
CELL_FIELDS = ("Mz", "torque_rms", "torque_tv", "tick_cost_us", "actor_share", "saturated_fraction")
FIELD_UNITS = {
    "Mz": "rad",
    "Mz_ratio_pd": "1",
    "torque_rms": "N m",
    "torque_tv": "N m/s",
    "tick_cost_us": "us",
    "actor_share": "1",
    "saturated_fraction": "1",
}


def cell_figures(record: Mapping) -> dict:
    """A cell's figures from its sweep record: Mz, the RMS torque and the torque's total
    variation per second, each the largest over the joints, the tick cost [us], the
    actor's share and the saturated share; NaN for each of them and the ``error`` for a
    cell that diverged or failed, with its ``status`` ("diverged" for a run the divergence
    check stopped, "failed" for any other error; "" for a cell that ran)."""
    if "result" not in record:
        status = "diverged" if "divergence" in record else "failed"
        return {
            **dict.fromkeys(CELL_FIELDS, math.nan),
            "error": str(record.get("error", "")),
            "status": status,
        }
    res = record["result"]
    worst = lambda key: max(res[key]) if key in res else math.nan  # noqa: E731
    return {
        "Mz": worst("Mz"),
        "torque_rms": worst("torque_rms"),
        "torque_tv": worst("torque_tv"),
        "tick_cost_us": float(res.get("tick_cost_us", math.nan)),
        "actor_share": float(res.get("actor_share", math.nan)),
        "saturated_fraction": float(res.get("saturated_fraction", math.nan)),
        "error": "",
        "status": "",
    }


@dataclass
class ArenaTable:
    """The arena's cells as a table: a row per controller, a column per (arm, condition),
    in the order the cells came. ``cells[(controller, arm, condition)]`` holds the cell's
    figures (:func:`cell_figures`) and ``Mz_ratio_pd``, its Mz over pd's in the same
    column (NaN where either is missing or diverged)."""

    controllers: list[str]
    columns: list[tuple[str, str]]
    cells: dict[tuple[str, str, str], dict]

    def get(self, field_name: str, controller: str, arm: str, condition: str) -> float:
        cell = self.cells.get((controller, arm, condition))
        return math.nan if cell is None else cell[field_name]

    def matrix(self, field_name: str) -> list[list[float]]:
        """``field_name`` of every cell, a row per controller, a column per (arm, condition)."""
        return [[self.get(field_name, c, a, k) for a, k in self.columns] for c in self.controllers]

    def errors(self) -> list[list[str]]:
        """The error of every cell ("" where it ran; "not run" where it is missing)."""
        return [
            [
                self.cells[(c, a, k)]["error"] if (c, a, k) in self.cells else "not run"
                for a, k in self.columns
            ]
            for c in self.controllers
        ]

    def labels(self) -> list[list[str]]:
        """What every cell that has no figures shows instead: "diverged", "failed" or
        "not run" (missing); "" where it ran."""
        return [
            [
                self.cells[(c, a, k)]["status"] if (c, a, k) in self.cells else "not run"
                for a, k in self.columns
            ]
            for c in self.controllers
        ]

    def rows(self) -> list[dict]:
        """One flat row per cell (controller, arm, condition, then the figures, the ratio
        to pd and the error): the table in long form, as arena.csv holds it."""
        return [
            {"controller": c, "arm": a, "condition": k, **self.cells[(c, a, k)]}
            for a, k in self.columns
            for c in self.controllers
            if (c, a, k) in self.cells
        ]

    def worst(self) -> dict[str, dict]:
        """For each controller its worst cell: one that diverged or failed if there is
        one, else the one with the highest Mz over pd's (else the highest Mz)."""
        out = {}
        for c in self.controllers:
            mine = [
                (a, k, self.cells[(c, a, k)]) for a, k in self.columns if (c, a, k) in self.cells
            ]
            if not mine:
                continue
            failed = [m for m in mine if m[2]["error"]]

            def badness(m):
                ratio, mz = m[2]["Mz_ratio_pd"], m[2]["Mz"]
                return (
                    0 if math.isnan(ratio) else 1,
                    -math.inf if math.isnan(ratio) else ratio,
                    -math.inf if math.isnan(mz) else mz,
                )

            a, k, cell = failed[0] if failed else max(mine, key=badness)
            out[c] = {"arm": a, "condition": k, **cell}
        return out


def assemble(records: Iterable[Mapping]) -> ArenaTable:
    """The arena table of sweep records of :func:`arena_cells`' cells (encoder cells,
    those with a ``sensor`` change, are left out: see :func:`encoder_series`)."""
    controllers: dict[str, None] = {}
    columns: dict[tuple[str, str], None] = {}
    cells: dict[tuple[str, str, str], dict] = {}
    for rec in records:
        p = rec["params"]
        if p.get("sensor"):
            continue
        key = (p["controller"], p["arm"], p["condition"])
        controllers[key[0]] = None
        columns[key[1:]] = None
        cells[key] = cell_figures(rec)
    for (_, a, k), cell in cells.items():
        base = cells.get((BASELINE, a, k), {}).get("Mz", math.nan)
        cell["Mz_ratio_pd"] = cell["Mz"] / base if base > 0 else math.nan
    return ArenaTable(list(controllers), list(columns), cells)


def encoder_series(records: Iterable[Mapping]) -> dict[str, dict]:
    """The encoder study's results by the sensor setting it changes: ``{"counts": {"x":
    [...], "Mz": [...], "error": [...]}, "delay": {...}}``, each sorted by x, with the
    controller's name (``"controller"``); Mz NaN (and the error) for a cell that diverged."""
    series: dict[str, dict] = {}
    for rec in records:
        change = rec["params"].get("sensor") or {}
        if len(change) != 1:
            continue
        ((setting, x),) = change.items()
        s = series.setdefault(
            setting,
            {
                "x": [],
                "Mz": [],
                "torque_tv": [],
                "error": [],
                "status": [],
                "controller": rec["params"]["controller"],
            },
        )
        figures = cell_figures(rec)
        s["x"].append(x)
        for key in ("Mz", "torque_tv", "error", "status"):
            s[key].append(figures[key])
    for s in series.values():
        order = sorted(range(len(s["x"])), key=lambda i: s["x"][i])
        for key in ("x", "Mz", "torque_tv", "error", "status"):
            s[key] = [s[key][i] for i in order]
    return series

"""dobac_pin.viz.tables: joint names are printed whole and stay distinguishable, each
joint with its own unit; a row per joint when a column per joint does not fit."""

from __future__ import annotations

import pytest

from dobac_pin.viz.tables import WIDTH, metrics_table

PANDA = [f"panda_joint{j}" for j in range(1, 8)]
UR5 = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]


def record(controller: str, nv: int, units: list[str] | None = None, scale: float = 1.0) -> dict:
    units = units or ["rad"] * nv
    values = [scale * (j + 1) * 1e-3 for j in range(nv)]
    return {
        "controller": controller,
        "Mz": values,
        "mu": [v / 2 for v in values],
        "sigma": [v / 4 for v in values],
        "units": {k: units for k in ("Mz", "mu", "sigma")},
    }


def four_runs(nv: int, units: list[str] | None = None) -> dict:
    return {
        name: record(name, nv, units, scale=i + 1)
        for i, name in enumerate(("dobac", "ac", "pd", "oracle"))
    }


@pytest.mark.parametrize("names", [PANDA, UR5], ids=["panda", "ur5"])
def test_long_names_get_a_row_each_and_stay_whole(names):
    table = metrics_table(four_runs(len(names)), joints=names)
    lines = table.splitlines()
    for name in names:
        rows = [line for line in lines if line.startswith(f"{name} [rad]")]
        assert len(rows) == 3, name  # one row in each of the Mz, mu and sigma blocks
    assert all(len(line) <= WIDTH for line in lines)
    header = lines[0].split()
    assert header == ["Mz", "dobac", "ac", "pd", "oracle"]


def test_a_row_per_joint_holds_each_runs_value():
    runs = four_runs(7)
    lines = metrics_table(runs, joints=PANDA).splitlines()
    row = next(line for line in lines if line.startswith("panda_joint4 [rad]"))
    values = [float(x) for x in row.split()[2:]]
    assert values == pytest.approx([runs[k]["Mz"][3] for k in runs], rel=1e-3)


def test_few_short_names_get_a_column_each_with_the_paper_beside():
    runs = {"controller1": record("controller1", 2), "pd": record("pd", 2)}
    table = metrics_table(
        runs, paper={"controller1": [0.0009, 0.0058]}, joints=["joint1", "joint2"]
    )
    lines = table.splitlines()
    assert lines[0].split() == ["Mz", "[rad]", "joint1", "joint2"]
    c1 = next(line for line in lines if line.startswith("controller1"))
    assert "paper (0.0009, 0.0058)" in c1
    assert sum(line.startswith("pd ") for line in lines) == 3


def test_joint_names_come_from_the_records_when_not_given():
    runs = four_runs(2)
    for rec in runs.values():
        rec["joints"] = ["base_yaw", "slide"]
    table = metrics_table(runs)
    assert "base_yaw" in table and "slide" in table and "joint 1" not in table


def test_names_sharing_their_first_eleven_characters_stay_apart():
    names = ["shoulder_pan_joint", "shoulder_lift_joint"]
    table = metrics_table(four_runs(2), joints=names)
    assert all(name in table for name in names)
    assert "shoulder_p." not in table


@pytest.mark.parametrize(
    "names", [["yaw", "slide"], PANDA[:6] + ["finger_joint"]], ids=["columns", "rows"]
)
def test_a_prismatic_joint_is_shown_in_metres(names):
    units = ["rad"] * (len(names) - 1) + ["m"]
    table = metrics_table(four_runs(len(names), units), joints=names)
    assert f"{names[-1]} [m]" in table
    assert f"{names[0]} [rad]" in table
    assert f"{names[-1]} [rad]" not in table

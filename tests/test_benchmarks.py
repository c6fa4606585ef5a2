"""The benchmark suite runs (quick mode) and writes valid JSON; no timing is asserted."""

import json
import subprocess
import sys
from pathlib import Path

from dobac_pin.control import CONTROLLERS

ROOT = Path(__file__).resolve().parents[1]


def test_benchmarks_quick_writes_valid_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    for arm in ("single_link", "two_link_planar", "ur5", "panda"):
        assert data["controller_step_us"][arm] > 0
        assert data["reference_us"][arm]["aba"] > 0
        assert data["rtf"][arm] > 0
    assert data["rtf"]["paper_simulation"] > 0
    assert [r["nv"] for r in data["scaling"]["joints"]] == [1, 2, 6, 12]
    assert [r["nv"] for r in data["scaling"]["robots"]] == [29]
    assert data["machine"]["pin"]
    assert [b["runs"] for b in data["batch"]] == [1, 16, 256, 1024]
    assert all(b["run_seconds_per_s"] > 0 for b in data["batch"])
    assert set(data["targets"]) == {
        "ur5_step_over_aba",
        "panda_step_over_aba",
        "paper_simulation_rtf",
        "batch_1024x40s_wall_s",
        "paper_tick_over_pinocchio",
        "paper_tick_over_pinocchio_in_loop",  # the compiled loop is on (tests/test_native.py)
        *(
            f"{arm}_{name}_step_over_aba{yardstick}"
            for arm in ("ur5", "panda")
            for name in data["step_targets"]
            for yardstick in ("", "_in_loop")
        ),
    }
    for arm in ("ur5", "panda"):  # each controller's target row holds its measured ratio
        for name, target in data["step_targets"].items():
            row = data["targets"][f"{arm}_{name}_step_over_aba"]
            assert (row["value"], row["target"]) == (data["step_over_aba"][arm][name], target)
    for row in data["targets"].values():  # consistent, whatever this machine measured
        assert row["ratio"] == row["value"] / row["target"]
        assert row["met"] == (row["ratio"] <= 1 if row["kind"] == "max" else row["ratio"] >= 1)
    assert set(data["reference_sample_us"]) == {"ramped_sine", "minimum_jerk"}
    assert set(data["tick_us"]) == set(CONTROLLERS)  # every registered controller
    assert all(v > 0 for v in data["tick_us"].values())
    assert set(data["step_over_aba"]) == {"ur5", "panda"}
    for ratios in data["step_over_aba"].values():
        assert set(ratios) == set(CONTROLLERS) and all(r > 0 for r in ratios.values())
    assert set(data["step_targets"]) <= set(CONTROLLERS)
    for arm, ratios in data["step_over_aba_in_loop"].items():  # the compiled loop's steps
        assert all(data["step_us"][arm][name]["path"] == "compiled" for name in ratios)
        assert "oracle" not in ratios and all(r > 0 for r in ratios.values())
    tick = data["tick_over_pinocchio"]
    assert tick["tick_us"] > 0 and tick["pinocchio_us"] > 0 and tick["ratio"] > 0
    assert tick["path"] == "compiled" and tick["pinocchio_in_loop_us"] > 0


def test_controller_benchmark_quick_writes_valid_json(tmp_path):
    """benchmarks/controllers.py: every registered controller's tick on UR5 against aba."""
    out = tmp_path / "controllers.json"
    script = ROOT / "benchmarks" / "controllers.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["arm"] == "ur5" and data["nv"] == 6 and data["aba_us"] > 0
    assert set(data["controllers"]) == set(CONTROLLERS)
    for name, row in data["controllers"].items():
        assert row["tick_us"] > 0 and row["crba_us"] > 0 and row["aba_us"] > 0, name
        assert ("met" in row) == (name in ("ctc", "mob", "adrc", "dob", "dobac_model")), name
        if "met" in row:  # consistent, whatever this machine measured
            assert row["met"] == (row["ratio_to_aba"] <= row["target"])
    missed = [n for n, row in data["controllers"].items() if row.get("met") is False]
    assert len(data["notes"]) == len(missed)

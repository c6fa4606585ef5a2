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
    assert set(data["targets"]) == {"ur5_step_over_aba", "panda_step_over_aba",
                                    "paper_simulation_rtf", "batch_1024x40s_wall_s"}  # fmt: skip
    for row in data["targets"].values():  # consistent, whatever this machine measured
        assert row["ratio"] == row["value"] / row["target"]
        assert row["met"] == (row["ratio"] <= 1 if row["kind"] == "max" else row["ratio"] >= 1)
    assert set(data["reference_sample_us"]) == {"ramped_sine", "minimum_jerk"}
    assert set(data["tick_us"]) == set(CONTROLLERS)  # every registered controller
    assert all(v > 0 for v in data["tick_us"].values())

"""Every scenario script, run end to end at a short duration."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

import dobac_pin as dp

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def load(name):
    spec = importlib.util.spec_from_file_location(name, SCENARIOS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses defined in the script look themselves up here
    spec.loader.exec_module(module)
    return module


def test_paper_simulation_end_to_end(tmp_path, capsys):
    argv = [
        "--out",
        str(tmp_path),
        "--duration",
        "2",
        "--no-show",
        "--quiet",
        "--html",
        str(tmp_path / "play"),
    ]
    assert load("paper_simulation").main(argv) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["scenario"] == "paper_simulation"
    assert metrics["window_s"] == 1.0
    assert set(metrics["runs"]) == {"controller1", "controller2", "pd", "oracle"}
    for name, run in metrics["runs"].items():
        assert run["controller"] == name
        for key in ("Mz", "mu", "sigma", "tau_max", "estimate_rel_rms"):
            assert len(run[key]) == 2 and all(np.isfinite(run[key]))
        result = dp.SimulationResult.load(tmp_path / run["file"])
        assert result.saved_every == 10  # every 10th tick (5 ms) saved; the metrics use all
        mz = dp.tracking_indices(result, 1.0)["Mz"]  # over fewer samples: at most the metrics'
        assert np.all(mz <= np.asarray(run["Mz"])) and np.all(mz >= 0.9 * np.asarray(run["Mz"]))
        for array in ("t", "q", "v", "tau", "q_ref", "lumped_true", "lumped_hat"):
            assert getattr(result, array).shape[0] == 400
    assert metrics["paper"]["Mz"]["controller1"] == [0.0009, 0.0058]
    for png in ("tracking", "errors", "estimate", "inputs", "learning"):
        assert (tmp_path / f"{png}.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "controller1" in out and "0.0058" in out
    # One playback page of the four runs (the meshes once), listing them.
    assert [p.name for p in (tmp_path / "play").iterdir()] == ["playback.html"]
    page = (tmp_path / "play" / "playback.html").read_text()
    meta = json.loads(page.split('id="dobac-playback" type="application/json">')[1].split("<")[0])
    assert [r["name"] for r in meta["runs"]] == ["controller1", "controller2", "pd", "oracle"]
    report = (tmp_path / "report.html").read_text()
    assert "controller1" in report and "play/playback.html" in report


def test_paper_payload_end_to_end(tmp_path, capsys):
    assert (
        load("paper_payload").main(
            ["--out", str(tmp_path), "--duration", "1", "--no-show", "--quiet"]
        )
        == 0
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["scenario"] == "paper_payload"
    runs = metrics["runs"]
    assert len(runs) == 12
    assert {r["payload_kg"] for r in runs.values()} == {0.0, 0.5, 1.0}
    assert {r["controller"] for r in runs.values()} == {
        "controller1",
        "controller2",
        "pd",
        "oracle",
    }
    for run in runs.values():
        result = dp.SimulationResult.load(tmp_path / run["file"])
        # The control period really is 0.5 ms; the file keeps every 10th tick.
        assert result.meta["control_dt"] == 5e-4 and result.saved_every == 10
        np.testing.assert_allclose(np.diff(result.t), 5e-3, rtol=0, atol=1e-12)
        assert result.dt == 5e-3
    for png in ("errors_mp0", "errors_mp0.5", "errors_mp1", "estimate", "mz_vs_payload"):
        assert (tmp_path / f"{png}.png").is_file()
    assert "Mz growth" in capsys.readouterr().out


def test_any_arm_end_to_end(tmp_path, capsys):
    assert load("any_arm").main(["--out", str(tmp_path), "--duration", "1", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics["arms"]) == {"ur5", "panda"}
    assert len(metrics["arms"]["panda"]["joints"]) == 7  # fingers locked
    for rec in metrics["arms"].values():
        assert set(rec["runs"]) == {"dobac", "pd"}
        for run in rec["runs"].values():
            result = dp.SimulationResult.load(tmp_path / run["file"])
            assert np.all(np.isfinite(result.q))
    assert "dobac/pd" in capsys.readouterr().out


def test_controller2_sensitivity_end_to_end(tmp_path, capsys):
    module = load("controller2_sensitivity")
    assert module.main(["--out", str(tmp_path), "--duration", "0.5", "--quick"]) in (0, None)
    data = json.loads((tmp_path / "sensitivity.json").read_text())
    assert data
    assert "C2" in capsys.readouterr().out


def test_payload_map_end_to_end(tmp_path, capsys):
    argv = ["--out", str(tmp_path), "--duration", "0.4", "--quiet", "--workers", "2"]
    assert load("payload_map").main(argv) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    c1, c2 = (np.array(metrics["max_Mz"][c]) for c in ("controller1", "controller2"))
    assert c1.shape == c2.shape == (4, 4)
    assert np.all(c1 < c2)  # the observer helps at every grid point
    assert np.all(np.diff(c2[:, 0]) > 0)  # payloads hurt Controller 2
    assert (tmp_path / "payload_map.png").stat().st_size > 10_000
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 32


def test_task_space_circle_end_to_end(tmp_path, capsys):
    scenario = load("task_space_circle")
    assert scenario.main(["--out", str(tmp_path), "--duration", "2", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics["arms"]) == {"ur5", "panda"}
    for rec in metrics["arms"].values():
        # the reference is the IK's circle; the drawn one within a few mm at 2 s
        assert abs(rec["reference"]["mean_radius_m"] - scenario.RADIUS) < 1e-6
        assert rec["reference"]["out_of_plane_max_m"] < 1e-6
        assert rec["drawn"]["radial_max_m"] < 0.02
    assert "out of plane" in capsys.readouterr().out

"""The controller arena: its grid, its cells against direct runs, the table of its records,
the new metrics against hand computations, the tick clock, the command line (files,
refusals, resuming) and its scenario script."""

from __future__ import annotations

import csv
import importlib.util
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from records import timeless

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.exceptions import ConfigError
from dobac_pin.sim.metrics import actor_share, summary, torque_rms, torque_tv, with_tick_cost
from dobac_pin.sim.result import ARRAYS
from dobac_pin.studies import arena, arena_table
from dobac_pin.studies.runner import TickClock

SHORT = 0.4  # [s] the cells' runs here
DT = 1e-3  # [s] the synthetic results' sample spacing
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


# --------------------------------------------------------------------------- the grid


def test_the_grid_has_every_cell_once_in_order():
    cells = arena.arena_cells()
    assert len(cells) == 8 * 4 * 3
    keys = [(c["arm"], c["condition"], c["controller"]) for c in cells]
    assert keys == list(itertools.product(arena.ARMS, arena.CONDITIONS, arena.CONTROLLERS))
    assert arena.CONTROLLERS == (
        "pd",
        "ctc",
        "mob",
        "adrc",
        "dob",
        "dobac",
        "dobac_model",
        "oracle",
    )
    assert set(arena.ARMS) == {"two_link_planar", "single_link", "ur5", "panda"}
    assert set(arena.CONDITIONS) == {"ideal", "realistic", "realistic_mismatch"}
    assert all(c["duration"] == 10.0 for c in cells)
    some = arena.arena_cells(2.0, ["ur5"], ["pd", "dobac"], ["ideal"])
    assert some == [
        {"arm": "ur5", "condition": "ideal", "controller": "pd", "duration": 2.0},
        {"arm": "ur5", "condition": "ideal", "controller": "dobac", "duration": 2.0},
    ]


def test_the_encoder_study_is_counts_then_delays_on_the_paper_arm():
    cells = arena.encoder_cells(3.0)
    assert [c["sensor"] for c in cells] == (
        [{"counts": 2**k} for k in range(10, 21)]
        + [{"delay": d} for d in (0, 1, 2, 3, 4, 8, 16, 32, 48, 64)]
    )
    assert {(c["arm"], c["condition"], c["controller"], c["duration"]) for c in cells} == {
        ("two_link_planar", "realistic", "dobac_model", 3.0)
    }
    assert {c["controller"] for c in arena.encoder_cells(controller="dobac")} == {"dobac"}


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"arms": ["ur6"]}, "arms"),
        ({"conditions": ["noisy"]}, "conditions"),
        ({"controllers": ["pd", "pd"]}, "twice"),
        ({"arms": []}, "names none"),
    ],
)
def test_bad_grids_are_refused(kwargs, fragment):
    with pytest.raises(ConfigError, match=fragment):
        arena.arena_cells(**kwargs)


def test_each_arm_runs_its_own_specification():
    assert arena.arm_spec("two_link_planar") == dp.paper_simulation()
    rig = arena.arm_spec("single_link")
    assert rig == dp.paper_payload(1.0) and [p.mass for p in rig.plant.payloads] == [1.0]
    source = dp.studies.ArmSource("ur5")
    assert arena.arm_spec("ur5") == dp.studies.defaults_for(source.load(), source)
    panda = arena.arm_spec("panda")
    assert panda.arm.lock == arena.PANDA_FINGERS and panda.load_arm().nv == 7


def test_one_tuning_rule_every_controller_of_a_column_runs_the_same_specification():
    """A cell's specification depends on its arm and condition, never on its controller."""
    for arm_name in ("two_link_planar", "ur5"):
        runs = [
            arena.cell_run(
                {"arm": arm_name, "condition": "ideal", "controller": c, "duration": 1.0}
            )
            for c in arena.CONTROLLERS
        ]
        assert all(spec == runs[0][0] for spec, _ in runs)
        assert [point for _, point in runs] == [
            {"controller": c, "payload": 0.0} for c in arena.CONTROLLERS
        ]


def test_a_cell_with_a_sensor_change_under_ideal_sensing_is_refused():
    with pytest.raises(ConfigError, match="ideal one has none"):
        arena.condition_spec(dp.paper_simulation(), "ideal", {"counts": 1024})
    with pytest.raises(ConfigError, match="takes"):
        arena.cell_run(
            {"arm": "ur5", "controller": "pd", "condition": "ideal", "duration": 1, "payload": 2.0}
        )


# --------------------------------------------------------------------------- the cells


@pytest.mark.parametrize(
    "arm_name, controller, spec",
    [
        ("two_link_planar", "pd", lambda: dp.paper_simulation()),
        ("single_link", "dobac", lambda: dp.paper_payload(1.0)),
    ],
)
def test_a_cell_record_equals_a_direct_run_of_the_same_spec(arm_name, controller, spec):
    cell = arena.stamped(
        {"arm": arm_name, "condition": "ideal", "controller": controller, "duration": SHORT}
    )
    got = arena.arena_point(cell)
    direct = dp.run(spec().with_duration(SHORT).replace(controllers=(controller,)), workers=1)
    want = direct.records[controller]
    assert timeless(got) == timeless(want)
    assert got["window"] == {"start_s": SHORT / 2, "end_s": SHORT}  # the last half
    assert got["tick_cost_us"] > 0 and got["units"]["tick_cost_us"] == "us"


def test_a_cell_defined_otherwise_is_refused_by_the_worker():
    cell = arena.stamped(
        {"arm": "two_link_planar", "condition": "ideal", "controller": "pd", "duration": SHORT}
    )
    assert len(cell["spec"]) == 16
    other = arena.stamped({**cell, "duration": 2 * SHORT})
    assert other["spec"] != cell["spec"]
    with pytest.raises(ConfigError, match="fingerprint"):
        arena.arena_point({**cell, "spec": other["spec"]})


def test_the_realistic_conditions_add_sensing_payload_and_model_error():
    from dobac_pin.model import NominalError
    from dobac_pin.plant.sensors import SensorConfig

    base = dp.paper_simulation()
    spec, payload = arena.condition_spec(base, "realistic")
    assert spec.sensor == SensorConfig.realistic() and payload == 0.0
    assert spec.replace(sensor=None) == base
    spec, payload = arena.condition_spec(base, "realistic_mismatch")
    assert spec.model_error == NominalError(0.2, seed=0) and payload == 1.0
    spec, _ = arena.condition_spec(base, "realistic", {"delay": 3})
    assert spec.sensor.delay == 3 and spec.sensor.counts == SensorConfig.realistic().counts
    with pytest.raises(ConfigError, match="SensorConfig"):
        arena.condition_spec(base, "realistic", {"nosuch": 1})
    rec = arena.arena_point(
        arena.stamped(
            {
                "arm": "single_link",
                "condition": "realistic_mismatch",
                "controller": "pd",
                "duration": SHORT,
            }
        )
    )
    assert "Mz" in rec or "error" in rec


# --------------------------------------------------------------------------- the table


def record(controller, arm_name, condition, mz=None, error=None, **extra):
    """A sweep record of a cell: its result (Mz per joint, ...) or its error."""
    params = {
        "arm": arm_name,
        "condition": condition,
        "controller": controller,
        "duration": 1.0,
        **extra,
    }
    if error is not None:
        return {"params": params, "error": error, "divergence": {"quantity": "velocity"}}
    return {
        "params": params,
        "result": {
            "Mz": mz,
            "torque_rms": [3.0, 4.0],
            "torque_tv": [10.0, 20.0],
            "tick_cost_us": 12.5,
            "actor_share": 0.25,
            "saturated_fraction": 0.0,
        },
    }


@pytest.fixture
def table():
    records = [
        record("pd", "ur5", "ideal", [0.1, 0.2]),
        record("dobac", "ur5", "ideal", [0.01, 0.05]),
        record("pd", "ur5", "realistic", [0.3, 0.1]),
        record("dobac", "ur5", "realistic", error="DivergenceError: diverged at t = 0.2 s"),
        record("dobac", "panda", "ideal", [0.02, 0.01]),  # no pd in this column
        record("dobac_model", "two_link_planar", "realistic", [0.5, 0.5], sensor={"delay": 1}),
    ]
    return arena_table.assemble(records)


def test_the_table_puts_cells_in_rows_and_columns_with_ratios_to_pd(table):
    assert table.controllers == ["pd", "dobac"]  # the encoder cell is not in the table
    assert table.columns == [("ur5", "ideal"), ("ur5", "realistic"), ("panda", "ideal")]
    mz = table.matrix("Mz")
    assert mz[0][:2] == [0.2, 0.3] and mz[1][0] == 0.05  # the worst joint
    assert math.isnan(mz[1][1]) and math.isnan(mz[0][2])  # diverged; not run
    ratio = table.matrix("Mz_ratio_pd")
    assert ratio[0][:2] == [1.0, 1.0] and ratio[1][0] == pytest.approx(0.25)
    assert math.isnan(ratio[1][1]) and math.isnan(ratio[1][2])  # no pd Mz to divide by
    assert table.matrix("torque_rms")[1][0] == 4.0 and table.matrix("torque_tv")[1][0] == 20.0
    errors = table.errors()
    assert errors[1][1].startswith("DivergenceError") and errors[0][2] == "not run"
    assert errors[0][0] == errors[1][0] == ""
    worst = table.worst()
    assert worst["dobac"]["condition"] == "realistic" and worst["dobac"]["error"]
    assert worst["pd"]["arm"] == "ur5"
    rows = table.rows()
    assert len(rows) == 5 and {r["controller"] for r in rows} == {"pd", "dobac"}


def test_the_table_renders_diverged_cells_in_markdown_and_csv(table):
    from dobac_pin.viz import arena as figures

    text = figures.markdown(table, {"ur5": "UR5"})
    assert "| controller | UR5, ideal | UR5, realistic | panda, ideal |" in text.splitlines()
    dobac_line = next(line for line in text.splitlines() if line.startswith("| dobac | 0.05"))
    assert "diverged" in dobac_line and "not run" not in dobac_line
    rows = list(csv.DictReader(figures.csv_text(table).splitlines()))
    failed = next(r for r in rows if r["controller"] == "dobac" and r["condition"] == "realistic")
    assert failed["Mz [rad]"] == "" and failed["error"].startswith("DivergenceError")
    ok = next(
        r
        for r in rows
        if r["controller"] == "dobac" and r["arm"] == "ur5" and r["condition"] == "ideal"
    )
    assert float(ok["Mz [rad]"]) == 0.05 and float(ok["Mz_ratio_pd"]) == pytest.approx(0.25)


def test_the_encoder_series_are_sorted_with_their_errors():
    records = [
        record("dobac_model", "two_link_planar", "realistic", [m], sensor={"counts": c})
        for c, m in ((4096, 0.02), (1024, 0.04))
    ]
    records.append(
        record("dobac_model", "two_link_planar", "realistic", error="diverged", sensor={"delay": 4})
    )
    records.append(
        record("dobac_model", "two_link_planar", "realistic", [0.01], sensor={"delay": 0})
    )
    records.append(record("pd", "ur5", "ideal", [0.1]))  # not an encoder cell
    series = arena_table.encoder_series(records)
    assert series["counts"]["x"] == [1024, 4096] and series["counts"]["Mz"] == [0.04, 0.02]
    assert len(series["counts"]["torque_tv"]) == 2
    assert series["delay"]["x"] == [0, 4] and series["delay"]["error"] == ["", "diverged"]
    assert math.isnan(series["delay"]["Mz"][1]) and series["delay"]["controller"] == "dobac_model"


def test_the_figures_draw_diverged_cells_and_points(table, tmp_path):
    from dobac_pin.viz import arena as figures

    heat = figures.plot_heatmap(table, tmp_path / "heat.png", {"ur5": "UR5"})
    series = {
        "counts": {
            "x": [1024, 4096],
            "Mz": [0.04, 0.02],
            "torque_tv": [900.0, 300.0],
            "error": ["", ""],
            "controller": "dobac_model",
        },
        "delay": {
            "x": [0, 4],
            "Mz": [0.01, math.nan],
            "torque_tv": [200.0, math.nan],
            "error": ["", "diverged"],
            "controller": "dobac_model",
        },
    }
    enc = figures.plot_encoder(series, tmp_path / "encoder.png")
    assert heat.stat().st_size > 10_000 and enc.stat().st_size > 10_000
    page = figures.write_arena_report(
        tmp_path, table, {"ur5": "UR5"}, ["2 cells"], series, [heat, enc]
    ).read_text()
    assert page.count("data:image/png;base64,") == 2
    assert "DivergenceError: diverged at t = 0.2 s" in page and "<h2>Warnings</h2>" in page


# --------------------------------------------------------------------------- the metrics


def synthetic(tau=None, f_hat=None, xi_hat=None, n=1000, nv=2):
    """A result of n samples DT apart, every array zero unless given."""
    kw = {
        name: np.zeros((n,) if name in ("t", "value", "wa_norm", "wc_norm") else (n, nv))
        for name in ARRAYS
    }
    kw["saturated"] = np.zeros(n, dtype=bool)
    kw["t"] = np.arange(n) * DT
    for name, value in (("tau", tau), ("u", tau), ("f_hat", f_hat), ("xi_hat", xi_hat)):
        if value is not None:
            kw[name] = np.asarray(value, dtype=float)
    kw["lumped_hat"] = kw["f_hat"] + kw["xi_hat"]
    return dp.SimulationResult(
        **kw, dt=DT, joint_names=("a", "b")[:nv], meta={"ticks": n, "control_dt": DT}
    )


def test_torque_rms_and_total_variation_of_known_sequences():
    n = 1000  # 1 s; the window is the last 0.5 s: samples 500..999
    k = np.arange(n)
    tau = np.stack(
        [
            np.where(k % 2 == 0, 1.0, -1.0),  # +-1 every sample: |du| = 2
            0.01 * k,
        ],
        axis=1,
    )  # a ramp: |du| = 0.01
    result = synthetic(tau)
    np.testing.assert_allclose(
        torque_rms(result, 0.5), [1.0, np.sqrt(np.mean((0.01 * k[500:]) ** 2))]
    )
    # 500 samples in the window, 499 differences, over a window of 0.5 s
    np.testing.assert_allclose(torque_tv(result, 0.5), [2.0 * 499 / 0.5, 0.01 * 499 / 0.5])
    smooth = synthetic(np.stack([np.sin(2 * np.pi * k * DT)] * 2, axis=1))
    # a unit sine over one period, sampled at its peaks (k = 250, 750): up 1, down 2, up
    # to its last sample sin(2 pi (1 - DT)), one sample short of the period's end
    np.testing.assert_allclose(torque_tv(smooth, 1.0), 4.0 - np.sin(2 * np.pi * DT), rtol=1e-12)


def test_actor_share_of_known_estimates():
    n = 1000
    ones = np.ones((n, 2))
    assert actor_share(synthetic(), 0.5) == 0.0  # pd: no estimate at all, not NaN
    assert actor_share(synthetic(xi_hat=3 * ones), 0.5) == 0.0  # an observer alone
    assert actor_share(synthetic(f_hat=ones), 0.5) == pytest.approx(1.0)  # the actor alone
    # f_hat = 1 and xi_hat = 3 everywhere: RMS 1 over RMS 4
    assert actor_share(synthetic(f_hat=ones, xi_hat=3 * ones), 0.5) == pytest.approx(0.25)
    # joints pooled: f_hat = (1, 0), lumped = (1, 1): sqrt(1/2) / 1
    f = np.stack([np.ones(n), np.zeros(n)], axis=1)
    assert actor_share(synthetic(f_hat=f, xi_hat=1 - f), 0.5) == pytest.approx(np.sqrt(0.5))
    # only the window counts: an actor that stopped before it
    early = np.where(np.arange(n)[:, None] < 500, 1.0, 0.0) * ones
    assert actor_share(synthetic(f_hat=early, xi_hat=ones), 0.5) == 0.0


def test_the_summary_carries_the_new_metrics_with_their_units():
    result = synthetic(np.ones((1000, 2)))
    result.meta["joint_units"] = ["rad", "m"]
    rec = summary(result, 0.5)
    assert rec["torque_rms"] == [1.0, 1.0] and rec["torque_tv"] == [0.0, 0.0]
    assert rec["actor_share"] == 0.0
    assert rec["units"]["torque_rms"] == ["N m", "N"]
    assert rec["units"]["torque_tv"] == ["N m/s", "N/s"] and rec["units"]["actor_share"] == "1"
    assert with_tick_cost(rec, 7.5)["tick_cost_us"] == 7.5 and rec["units"]["tick_cost_us"] == "us"
    failed = {"controller": "pd", "error": "diverged"}
    assert with_tick_cost(failed, 7.5) == {"controller": "pd", "error": "diverged"}


def test_the_tick_clock_times_the_ticks_after_the_first(monkeypatch):
    times = iter([100.0, 100.5, 100.6, 101.6])  # [s]: start, first report, two more
    monkeypatch.setattr("dobac_pin.studies.runner.time.perf_counter", lambda: next(times))
    seen = []
    clock = TickClock(lambda done, total: seen.append((done, total)))
    clock(1, 2001)  # after the first tick (its one-off costs)
    clock(1001, 2001)
    clock(2001, 2001)
    assert seen == [(1, 2001), (1001, 2001), (2001, 2001)]
    assert clock.cost_us(2001) == pytest.approx(1e6 * 1.1 / 2000)  # 2000 ticks in 1.1 s
    times = iter([5.0, 5.002])
    once = TickClock(lambda done, total: None)
    assert once.cost_us(4) == pytest.approx(1e6 * 0.002 / 4)  # no report: the whole run


# --------------------------------------------------------------------------- the command


def run_cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


TINY = [
    "--duration",
    str(SHORT),
    "--arms",
    "two_link_planar,single_link",
    "--controllers",
    "pd,dobac",
    "--workers",
    "1",
    "--no-show",
    "--quiet",
]


def read_jsonl(path: Path) -> dict[str, dict]:
    return {r["key"]: r for r in map(json.loads, path.read_text().splitlines())}


def test_the_command_writes_every_file_and_resumes(tmp_path, capsys):
    out = tmp_path / "arena"
    code, stdout, err = run_cli(
        ["arena", "--out", str(out), "--conditions", "ideal", "--no-encoder", *TINY], capsys
    )
    assert code == 0, err
    for name in ("arena.jsonl", "arena.md", "arena.csv", "arena_heatmap.png", "report.html"):
        assert (out / name).stat().st_size > 0, name
    first = read_jsonl(out / "arena.jsonl")
    assert len(first) == 4 and all("result" in r for r in first.values())
    assert {r["params"]["controller"] for r in first.values()} == {"pd", "dobac"}
    assert "2-DOF arm (paper), ideal" in stdout and "4 cells, 0 diverged, 0 failed" in stdout
    rows = list(csv.DictReader((out / "arena.csv").read_text().splitlines()))
    assert len(rows) == 4 and all(float(r["tick_cost_us [us]"]) > 0 for r in rows)
    assert "Mz_ratio_pd" in (out / "arena.md").read_text()
    assert "data:image/png;base64," in (out / "report.html").read_text()

    # Again with one more controller: the four cells done are not run again (their
    # records, wall times included, are the same), the two new ones are.
    code, stdout, err = run_cli(
        [
            "arena",
            "--out",
            str(out),
            "--conditions",
            "ideal",
            "--no-encoder",
            *TINY[:4],
            "--controllers",
            "pd,dobac,oracle",
            *TINY[6:],
        ],
        capsys,
    )
    assert code == 0, err
    second = read_jsonl(out / "arena.jsonl")
    assert len(second) == 6 and all(second[k] == first[k] for k in first)
    assert "6 cells" in stdout

    # --force starts over: every cell runs again.
    code, _, err = run_cli(
        ["arena", "--out", str(out), "--conditions", "ideal", "--no-encoder", "--force", *TINY],
        capsys,
    )
    assert code == 0, err
    third = read_jsonl(out / "arena.jsonl")
    assert set(third) == set(first)
    assert all(
        third[k]["result"]["tick_cost_us"] != first[k]["result"]["tick_cost_us"] for k in first
    )


def test_the_command_runs_the_realistic_conditions_and_the_encoder_study(tmp_path, capsys):
    out = tmp_path / "arena"
    code, _, err = run_cli(
        ["arena", "--out", str(out), "--encoder-controller", "dobac", *TINY], capsys
    )
    assert code == 0, err
    for name in (
        "arena.jsonl",
        "arena.md",
        "arena.csv",
        "arena_heatmap.png",
        "encoder.png",
        "report.html",
    ):
        assert (out / name).stat().st_size > 0, name
    records = read_jsonl(out / "arena.jsonl")
    cells = 2 * 3 * 2 + len(arena.ENCODER_COUNTS) + len(arena.ENCODER_DELAYS)
    assert len(records) == cells and len(arena.ENCODER_COUNTS) == 11
    assert "Encoder study" in (out / "arena.md").read_text()


@pytest.mark.parametrize(
    "extra, fragments",
    [
        ({"--arms": "ur6"}, ("--arms", "ur6", "did you mean 'ur5'")),
        ({"--controllers": "pd,nosuch"}, ("nosuch",)),
        ({"--controllers": "dobac,controller1"}, ("--controllers", "'controller1' twice")),
        ({"--conditions": "ideal,ideal"}, ("conditions", "'ideal' twice")),
        ({"--conditions": "sunny"}, ("sunny", "realistic_mismatch")),
        ({"--duration": "0.40001"}, ("duration", "multiple of dt")),
        ({"--duration": "-1"}, ("--duration",)),
        ({"--workers": "0"}, ("--workers",)),
        ({"--executor": "mpi"}, ("--executor",)),
        ({"--encoder-controller": "nosuch"}, ("nosuch",)),
    ],
)
def test_the_command_refuses_bad_input_in_one_line_with_status_2(
    tmp_path, capsys, extra, fragments
):
    out = tmp_path / "arena"
    options = {
        "--out": str(out),
        "--duration": str(SHORT),
        "--arms": "single_link",
        "--controllers": "pd",
        "--conditions": "ideal",
        "--workers": "1",
        **extra,
    }
    encoder = [] if "--encoder-controller" in extra else ["--no-encoder"]
    argv = ["arena", *itertools.chain(*options.items()), *encoder, "--no-show", "--quiet"]
    code, _, err = run_cli(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dobac-pin: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0]
    assert not out.exists()  # refused before anything is made


def test_the_command_refuses_a_folder_of_other_results(tmp_path, capsys):
    (tmp_path / "old.txt").write_text("earlier results")
    code, _, err = run_cli(
        ["arena", "--out", str(tmp_path), "--conditions", "ideal", "--no-encoder", *TINY], capsys
    )
    assert code == 2 and "not empty" in err and not (tmp_path / "arena.jsonl").exists()


def test_the_scenario_script_calls_the_command(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("arena_scenario", SCENARIOS / "arena.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["arena_scenario"] = module
    spec.loader.exec_module(module)
    code = module.main(
        [
            "--out",
            str(tmp_path / "a"),
            "--arms",
            "single_link",
            "--controllers",
            "pd",
            "--conditions",
            "ideal",
            "--no-encoder",
            "--duration",
            str(SHORT),
            "--workers",
            "1",
            "--no-show",
            "--quiet",
        ]
    )
    assert code == 0
    assert (tmp_path / "a" / "report.html").is_file()
    assert "1-DOF rig, 1 kg, ideal" in capsys.readouterr().out


def test_the_arena_runs_on_the_mujoco_plant_with_the_same_numbers(tmp_path, capsys):
    """--engine mujoco: every cell's true plant in MuJoCo (RK4), its Mz equal to the
    Pinocchio plant's to rounding (the same arm, docs/engines.md), its params saying so."""
    by_engine = {}
    for engine in ("pinocchio", "mujoco"):
        out = tmp_path / engine
        extra = ["--engine", engine] if engine == "mujoco" else []
        code, _, err = run_cli(
            [
                "arena",
                "--out",
                str(out),
                "--no-encoder",
                "--conditions",
                "ideal,realistic",
                *extra,
                *TINY,
            ],
            capsys,
        )
        assert code == 0, err
        by_engine[engine] = {
            (r["params"]["arm"], r["params"]["condition"], r["params"]["controller"]): r
            for r in read_jsonl(out / "arena.jsonl").values()
        }
    pin_cells, mj_cells = by_engine["pinocchio"], by_engine["mujoco"]
    assert set(pin_cells) == set(mj_cells) and len(mj_cells) == 2 * 2 * 2
    import mujoco
    import pinocchio

    for engine, integrator, version in (
        ("mujoco", "RK4", mujoco.__version__),
        ("pinocchio", "rk4", pinocchio.__version__),
    ):
        out, said = tmp_path / engine, f"engine {engine} {version}, integrator {integrator}"
        assert said in (out / "arena.md").read_text()  # the facts line
        assert said in (out / "report.html").read_text()  # the page's header
        rows = list(csv.DictReader((out / "arena.csv").read_text().splitlines()))
        assert {(r["engine"], r["integrator"]) for r in rows} == {(engine, integrator)}
    for cell, rec in mj_cells.items():
        assert rec["params"]["engine"] == "mujoco" and "engine" not in pin_cells[cell]["params"]
        np.testing.assert_allclose(
            rec["result"]["Mz"], pin_cells[cell]["result"]["Mz"], rtol=1e-9, err_msg=str(cell)
        )


def test_a_heat_map_of_no_arena_cells_is_refused(tmp_path):
    from dobac_pin.viz import arena as figures

    empty = arena_table.assemble([])
    with pytest.raises(ConfigError, match="no arena cells"):
        figures.plot_heatmap(empty, tmp_path / "heat.png")


def test_an_encoder_controller_is_checked_even_without_the_encoder_study(tmp_path, capsys):
    code, _, err = run_cli(
        [
            "arena",
            "--out",
            str(tmp_path / "a"),
            "--no-encoder",
            "--encoder-controller",
            "nosuch",
            *TINY,
        ],
        capsys,
    )
    assert code == 2 and "nosuch" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a").exists()


def test_an_arena_stopped_before_its_first_cell_leaves_no_folder(tmp_path, capsys, monkeypatch):
    import dobac_pin.cli.arena as command

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "sweep", interrupted)
    out = tmp_path / "arena"
    code, _, err = run_cli(["arena", "--out", str(out), "--no-encoder", *TINY], capsys)
    assert code == 130 and err.strip() == "dobac-pin: interrupted"
    assert not out.exists()


def test_an_arm_outside_the_arena_runs_the_specification_derived_from_its_model(tmp_path):
    """--arms takes any robot name or URDF path: the specification defaults_for gives it."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(dp.builtin_urdf("two_link_planar").read_text())
    cells = arena.arena_cells(SHORT, [str(urdf)], ["pd"], ["ideal"])
    assert [c["arm"] for c in cells] == [str(urdf)]
    spec, _ = arena.cell_run(cells[0])
    source = dp.studies.ArmSource(str(urdf))
    assert spec == dp.studies.defaults_for(source.load(), source).with_duration(SHORT)
    assert arena.arena_arm(str(urdf)).title == "arm"
    with pytest.raises(ConfigError, match="did you mean 'ur5'"):
        arena.arena_cells(SHORT, ["ur55"], ["pd"], ["ideal"])


def test_gains_given_to_the_cells_are_the_runs_gains():
    cells = arena.arena_cells(
        SHORT, ["two_link_planar"], ["adrc", "dob"], ["ideal"], gains={"adrc": {"bandwidth": 321.0}}
    )
    assert cells[0]["gains"] == {"bandwidth": 321.0} and "gains" not in cells[1]
    spec, _ = arena.cell_run(cells[0])
    assert spec.gains_for("adrc", spec.load_arm()).bandwidth == 321.0
    assert arena.stamped(cells[0])["spec"] != arena.stamped({**cells[0], "gains": {}})["spec"]
    with pytest.raises(dp.exceptions.GainNotFound, match="did you mean 'adrc.bandwidth'"):
        arena.cell_run({**cells[0], "gains": {"bandwith": 3.0}})


def test_gains_sized_for_another_arm_are_refused_before_any_cell_runs(tmp_path, capsys):
    """A per-joint gain of a 2-DOF tuning given to a 6-joint arm's cells (arena --gains
    FILE): refused when the cells are built, in one line with status 2, nothing written."""
    cells = arena.arena_cells(
        SHORT, ["ur5"], ["dobac"], ["ideal"], gains={"controller1": {"R": [0.1, 0.1]}}
    )
    with pytest.raises(ConfigError, match="needs 1 or 6 entries"):
        arena.stamped(cells[0])
    table = tmp_path / "dg.toml"
    table.write_text("[gains.controller1]\nR = [0.1, 0.1]\n")
    out = tmp_path / "arena"
    argv = ["arena", "--out", str(out), "--duration", str(SHORT), "--arms", "two_link_planar,ur5"]
    argv += ["--controllers", "pd,dobac", "--conditions", "ideal", "--gains", str(table)]
    code, _, err = run_cli([*argv, "--quiet", "--no-show"], capsys)
    assert code == 2 and "needs 1 or 6 entries" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_the_command_ranks_tuned_controllers_from_a_tuned_toml_and_tune(tmp_path, capsys):
    """arena --gains tuned.toml runs the cells at those gains; --tune tunes and ranks."""
    tuned = tmp_path / "tuned.toml"
    tuned.write_text("[gains.adrc]\nbandwidth = 250.0\n")
    out = tmp_path / "arena"
    argv = ["arena", "--out", str(out), "--duration", str(SHORT), "--arms", "two_link_planar"]
    argv += ["--controllers", "pd,adrc", "--conditions", "realistic", "--no-encoder"]
    argv += ["--gains", str(tuned), "--tune", "--trials", "2", "--budgets", "3", "--no-show"]
    code, printed, err = run_cli([*argv, "--quiet"], capsys)
    assert code == 0, err
    records = [json.loads(line) for line in (out / "arena.jsonl").read_text().splitlines()]
    adrc = next(r for r in records if r.get("params", {}).get("controller") == "adrc")
    assert adrc["params"]["gains"] == {"bandwidth": 250.0}
    text = (out / "tuned.md").read_text()
    assert "ρ ≤ 3" in text and "| 1 |" in text and "adrc" in text
    assert (out / "pareto_two_link_planar.png").is_file()
    assert "At the gains of" in printed and "Tuned: every controller" in printed
    record = json.loads(
        (out / "tuned" / "two_link_planar" / "budget-3" / "tuning.json").read_text()
    )
    assert set(record["controllers"]) == {"pd", "adrc"} and record["budget"] == 3.0


def test_the_arena_tunes_on_its_cells_engine(tmp_path, capsys):
    """arena --tune --engine mujoco tunes on the MuJoCo plant the cells ran on (it tuned
    on Pinocchio's): the tuning's tuned.toml names the engine it was tuned under."""
    out = tmp_path / "arena"
    argv = ["arena", "--out", str(out), "--duration", str(SHORT), "--arms", "two_link_planar"]
    argv += ["--controllers", "pd", "--conditions", "ideal", "--no-encoder", "--engine"]
    argv += ["mujoco", "--tune", "--trials", "1", "--budgets", "3", "--no-show", "--quiet"]
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    toml = (out / "tuned" / "two_link_planar" / "budget-3" / "tuned.toml").read_text()
    assert 'engine = "mujoco"' in toml


def test_a_cell_that_failed_otherwise_is_not_called_diverged():
    """A cell whose run raised something else than a divergence (a refused setting, a
    model MuJoCo cannot build) shows "failed" in the table, the page and the heat map."""
    from dobac_pin.viz import arena as figures

    bad = record("dobac", "ur5", "ideal", error="ConfigError: the gains do not fit")
    del bad["divergence"]
    table = arena_table.assemble([record("pd", "ur5", "ideal", [0.1]), bad])
    assert table.labels() == [[""], ["failed"]]
    dobac_line = next(ln for ln in figures.markdown(table).splitlines() if ln.startswith("| dobac"))
    assert "failed" in dobac_line and "diverged" not in dobac_line
    page = figures._html_table(table, "Mz", ".3g", {})
    assert ">failed</td>" in page and "diverged" not in page

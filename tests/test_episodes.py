"""Episodes: the task run again from the learned state the last episode left (the plant
reset, the observers restarted), the learning curve's records, figure and report table,
the command line's --episodes, and the learning scenario end to end."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.control.state_file import ControllerState
from dobac_pin.exceptions import ConfigError
from dobac_pin.reference import RampedSine
from dobac_pin.sim.metrics import actor_share
from dobac_pin.sim.result import ARRAYS
from dobac_pin.studies.episodes import (
    Learning,
    StateNotSavedWarning,
    actor_of_truth,
    episode_record,
    run_episodes,
    state_paths,
    transfer,
)
from dobac_pin.studies.runner import build_run
from dobac_pin.viz.learning import learning_html, learning_table, plot_learning_curve

D = 0.5  # [s] an episode
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def paper(duration: float = D, **changes) -> dp.RunSpec:
    spec = dp.paper_simulation().with_duration(duration)
    return with_dobac(spec, **changes) if changes else spec


def with_dobac(spec: dp.RunSpec, **changes) -> dp.RunSpec:
    """The specification with DOBAC's gains (every DOBAC controller's) changed."""
    gains = {
        n: g.replace(**changes) if isinstance(g, dp.DobacGains) else g
        for n, g in spec.gains.items()
    }
    return spec.replace(gains=gains)


def episodes_of(name: str, n: int, spec: dp.RunSpec | None = None, **kw):
    spec = spec or paper()
    plant, controller, reference = build_run(spec, name, spec.load_arm())
    return run_episodes(plant, controller, reference, spec.duration, n, **kw), controller


def test_the_first_episode_is_a_run_from_zero():
    spec = paper()
    done, _ = episodes_of("controller1", 1, spec)
    plant, controller, reference = build_run(spec, "controller1", spec.load_arm())
    plain = dp.simulate(plant, controller, reference, D)
    for key in ARRAYS:
        assert np.array_equal(getattr(done.result, key), getattr(plain, key)), key


def test_the_next_episode_starts_from_the_learned_weights_with_the_plant_reset(tmp_path):
    """Episode 2 is a run from the file of episode 1's learned state (its weights), the
    plant on the reference at t = 0 and the observer and estimator restarted: bit for bit."""
    spec = paper()
    done, _ = episodes_of("controller1", 2, spec, keep_results=True)
    first, second = done.results
    assert first.t[0] == second.t[0] == 0.0
    np.testing.assert_array_equal(first.q[0], second.q[0])  # the plant reset
    assert not np.array_equal(first.tau, second.tau)  # ... and another run: what was learned
    path = tmp_path / "after1.npz"
    plant, controller, reference = build_run(spec, "controller1", spec.load_arm())
    dp.simulate(plant, controller, reference, D)
    ControllerState.of(controller).save(path)
    plant, fresh, reference = build_run(spec, "controller1", spec.load_arm())
    ControllerState.load(path).apply(fresh, part="learned")
    again = dp.simulate(plant, fresh, reference, D, keep="learned")
    for key in ARRAYS:
        assert np.array_equal(getattr(again, key), getattr(second, key)), key
    assert [r["episode"] for r in done.records] == [1, 2]
    assert done.state.meta == {"episodes": 2} and done.state.time == D


def test_a_frozen_actor_learns_nothing_so_every_episode_is_the_same_run():
    """ka1 = ka2 = ka3 = 0: Wa stays zero for all time, f_hat = 0, and since the critic
    acts on the plant only through the actor, each episode repeats the first."""
    done, controller = episodes_of(
        "controller1", 3, paper(ka1=0.0, ka2=0.0, ka3=0.0), keep_results=True
    )
    assert not np.any(controller.actor.Wa)
    first = done.results[0]
    for r in done.results[1:]:
        np.testing.assert_array_equal(r.z1, first.z1)
        assert not np.any(r.f_hat)
    for rec in done.records:
        assert rec["actor_share"] == 0.0 and rec["wa_norm"] == 0.0
        assert rec["Mz"] == done.records[0]["Mz"]
    assert done.records[1]["wc_norm"] != done.records[0]["wc_norm"]  # the critic did learn


def test_the_records_hold_the_indices_of_the_window():
    done, _ = episodes_of("controller1", 1, window=0.2)
    rec, result = done.records[0], done.result
    mz = dp.tracking_indices(result, 0.2)["Mz"]
    assert rec["Mz"] == mz.tolist() and rec["Mz_max"] == float(mz.max())
    rel = dp.estimate_rel_rms(result, 0.2)
    assert rec["estimate_rel_rms"] == rel.tolist() and rec["estimate_rel_rms_max"] == rel.max()
    assert rec["wa_norm"] == result.wa_norm[-1] and rec["wc_norm"] == result.wc_norm[-1]
    assert 0 < rec["actor_share"] < 1 and 0 < rec["actor_of_truth"] < 1


def test_the_actor_share_is_the_actor_part_of_the_compensation():
    done, _ = episodes_of("controller1", 1)
    r = done.result
    ones = np.ones_like(r.f_hat)
    half = dataclasses.replace(r, f_hat=ones, xi_hat=ones, lumped_hat=2 * ones)
    assert actor_share(half, D / 2) == pytest.approx(0.5)
    none = dataclasses.replace(r, f_hat=0 * ones, xi_hat=ones, lumped_hat=ones)
    assert actor_share(none, D / 2) == 0.0
    # 3-4-5: RMS |f_hat| = 3 against RMS |f + d| = 5 (per sample norms over the joints)
    three = np.tile([3.0, 0.0], (r.n, 1))
    truth = np.tile([3.0, 4.0], (r.n, 1))
    assert actor_of_truth(dataclasses.replace(r, f_hat=three, lumped_true=truth), D / 2) == 0.6
    no_estimate = dataclasses.replace(r, f_hat=0 * ones, xi_hat=0 * ones, lumped_hat=0 * ones)
    assert actor_share(no_estimate, D / 2) == 0.0


def test_controller2_compensates_with_its_actor_alone():
    done, _ = episodes_of("controller2", 1)
    assert done.records[0]["actor_share"] == pytest.approx(1.0)
    assert done.records[0]["actor_of_truth"] < 0.1  # and that actor is small (README)


def test_a_diverged_episode_ends_the_series():
    done, _ = episodes_of("controller1", 3, max_velocity=1e-3)  # "diverges" as it starts
    assert len(done.records) == 1 and "error" in done.records[0] and done.diverged
    assert done.state.time is None


def test_bad_episode_counts_and_states_are_refused(tmp_path):
    spec = paper()
    plant, controller, reference = build_run(spec, "controller1", spec.load_arm())
    for n in (0, 1.5, "2"):
        with pytest.raises(ConfigError, match="episodes"):
            run_episodes(plant, controller, reference, D, n)
        with pytest.raises(ConfigError, match="episodes"):
            Learning(episodes=n)
    path = ControllerState.of(controller).save(tmp_path / "c1.npz")
    with pytest.raises(ConfigError, match="second state"):
        Learning(initial={"a": path, "b": path})
    learning = Learning(initial={"a": path})
    with pytest.raises(ConfigError, match="does not run"):
        learning.check(spec.replace(controllers=("ac", "pd")), spec.load_arm())
    with pytest.raises(ConfigError, match="does not run"):
        Learning(save={"ac": tmp_path / "x.npz"}).check(
            spec.replace(controllers=("pd",)), spec.load_arm()
        )


def test_state_paths_name_each_controller_by_its_registry_name(tmp_path):
    assert state_paths(tmp_path / "s.npz", ["dobac"]) == {"controller1": tmp_path / "s.npz"}
    assert state_paths(tmp_path / "s.npz", ["dobac", "ac"]) == {
        "controller1": tmp_path / "s.controller1.npz",
        "controller2": tmp_path / "s.controller2.npz",
    }
    assert state_paths(tmp_path / "s", ["dobac", "pd"])["pd"] == tmp_path / "s.pd.npz"


def test_run_with_learning_records_the_curve_and_saves_the_states(tmp_path):
    spec = paper().replace(controllers=("dobac", "ac"))
    learning = Learning(episodes=2, save=state_paths(tmp_path / "s.npz", ["dobac", "ac"]))
    outcome = dp.run(spec, out_dir=tmp_path, learning=learning, workers=1)
    for name, canonical in (("dobac", "controller1"), ("ac", "controller2")):
        rec = outcome.records[name]
        assert [e["episode"] for e in rec["episodes"]] == [1, 2]
        assert rec["Mz"] == rec["episodes"][-1]["Mz"]  # the result is the last episode's
        assert outcome.results[name].meta["episode"] == 2
        state = ControllerState.load(rec["state_file"])
        assert state.controller == canonical and state.meta == {"episodes": 2}
    # the next run starts from them: its first episode is the old series' third
    start = Learning(episodes=1, initial={"x": tmp_path / "s.controller1.npz"})
    again = dp.run(spec, learning=start, workers=1)
    done, _ = episodes_of("controller1", 3, spec)
    assert again.records["dobac"]["episodes"][0]["Mz"] == done.records[2]["Mz"]
    assert again.records["ac"]["episodes"][0]["Mz"] == outcome.records["ac"]["episodes"][0]["Mz"]
    assert again.records["dobac"]["initial_state"] == str(tmp_path / "s.controller1.npz")


def test_transfer_runs_the_other_reference_from_the_trained_state_and_from_zero():
    spec = paper()
    arm = spec.load_arm()
    test = RampedSine(amplitude=(0.4, 0.5), omega=(2.0,))
    trained, _ = episodes_of("controller1", 2, spec)
    out = transfer(spec, "controller1", arm, test, trained.state)
    assert len(out["from_trained"]) == len(out["from_zero"]) == 1
    assert out["from_trained"][0]["Mz"] != out["from_zero"][0]["Mz"]
    plant, controller, _ = build_run(spec, "controller1", arm, test)  # from zero: a plain run
    plain = dp.simulate(plant, controller, test, D)
    assert out["from_zero"][0] == episode_record(plain, D / 2, 1)
    frozen_spec = paper(ka1=0.0, ka2=0.0, ka3=0.0)
    frozen, _ = episodes_of("controller1", 1, frozen_spec)
    out = transfer(frozen_spec, "controller1", arm, test, frozen.state)
    assert out["from_trained"][0]["Mz"] == out["from_zero"][0]["Mz"]  # nothing to transfer


def test_transfer_runs_under_the_specifications_sensor_and_record_every():
    """transfer's runs see what the specification's own runs see: with realistic sensing
    its run from zero is the sensed run (not the ideal one), recorded every k-th tick."""
    spec = paper().replace(sensor=dp.plant.sensors.SensorConfig.realistic(), record_every=5)
    arm = spec.load_arm()
    test = RampedSine(amplitude=(0.4, 0.5), omega=(2.0,))
    trained, _ = episodes_of("controller1", 1, spec, sensor=spec.sensor)
    out = transfer(spec, "controller1", arm, test, trained.state)
    plant, controller, _ = build_run(spec, "controller1", arm, test)
    sensed = dp.simulate(plant, controller, test, D, sensor=spec.sensor, record_every=5)
    assert out["from_zero"][0] == episode_record(sensed, D / 2, 1)
    plant, controller, _ = build_run(spec, "controller1", arm, test)
    ideal = dp.simulate(plant, controller, test, D, record_every=5)
    assert out["from_zero"][0]["Mz"] != episode_record(ideal, D / 2, 1)["Mz"]


def test_the_learning_figure_and_tables(tmp_path):
    done, _ = episodes_of("controller1", 2)
    diverged = [{"episode": 1, "error": "simulation diverged at t = 0.1 s"}]
    curves = {"controller1": done.records, "broken": diverged}
    path = plot_learning_curve(curves, tmp_path / "curve.png")
    assert path.stat().st_size > 10_000
    text = learning_table(curves)
    assert "controller1" in text and "diverged" in text
    assert f"{done.records[1]['Mz_max']:.4g}" in text
    runs = {
        "controller1": {"episodes": done.records, "state_file": "s.npz"},
        "broken": {"episodes": diverged},
        "pd": {"Mz": [0.1]},
    }
    page = learning_html([("ur5", runs)])
    assert "Learning over episodes" in page and "saved to s.npz" in page and "diverged" in page
    assert "<h3>ur5</h3>" in page and "<b>controller1</b>" in page and "<b>pd</b>" not in page
    assert learning_html([("", {"pd": {"Mz": [0.1]}})]) == ""


def test_simulate_episodes_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        str(D),
        "--quiet",
        "--controllers",
        "dobac,pd",
        "--episodes",
        "2",
        "--save-state",
        str(tmp_path / "learned.npz"),
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "learning over 2 episodes" in printed and "learned.controller1.npz" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert [e["episode"] for e in metrics["runs"]["dobac"]["episodes"]] == [1, 2]
    assert (out / "learning_curve.png").stat().st_size > 10_000
    assert "Learning over episodes" in (out / "report.html").read_text()
    state = tmp_path / "learned.controller1.npz"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        str(D),
        "--quiet",
        "--controllers",
        "dobac",
        "--initial-state",
        str(state),
        "--out",
        str(tmp_path / "o2"),
    ]
    assert main(argv) == 0
    rec = json.loads((tmp_path / "o2" / "metrics.json").read_text())["runs"]["dobac"]
    assert rec["initial_state"] == str(state) and len(rec["episodes"]) == 1
    assert not (tmp_path / "o2" / "learning_curve.png").exists()  # one episode: no curve


def test_a_default_simulate_has_no_learning_records(tmp_path):
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        str(D),
        "--quiet",
        "--controllers",
        "dobac",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    rec = json.loads((tmp_path / "metrics.json").read_text())["runs"]["dobac"]
    assert "episodes" not in rec and "state_file" not in rec


def load_scenario(name):
    spec = importlib.util.spec_from_file_location(name, SCENARIOS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_the_learning_scenario_end_to_end(tmp_path, capsys):
    argv = [
        "--out",
        str(tmp_path),
        "--duration",
        "0.5",
        "--episodes",
        "2",
        "--no-show",
        "--quiet",
        "--arms",
        "paper",
    ]
    assert load_scenario("learning").main(argv) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["scenario"] == "learning"
    curves = metrics["arms"]["paper"]["curves"]
    assert {
        "controller1",
        "controller2",
        "controller1 frozen",
        "controller2 frozen",
        "controller1 load-carrying",
        "controller2 load-carrying",
    } <= set(curves)
    assert all(len(c) == 2 for c in curves.values())
    assert set(metrics["arms"]["paper"]["transfer"]) >= {"paper gains", "load-carrying"}
    assert (tmp_path / "learning_curve_paper.png").is_file()
    assert (tmp_path / "report.html").is_file()
    assert "transfer" in capsys.readouterr().out


def test_episodes_beyond_the_work_limit_are_refused_before_anything_runs(tmp_path, capsys):
    """10^8 episodes of a 0.2 s run are 4e10 integrator steps: refused at once (the
    work limit every run has), in Python and as one line with exit 2, nothing written."""
    spec = dp.paper_simulation().with_duration(0.2).replace(controllers=("dobac_model",))
    with pytest.raises(ConfigError, match="episodes.*over the limit"):
        dp.run(spec, learning=Learning(episodes=10**8), workers=1)
    out = tmp_path / "out"
    code = main(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--duration",
            "0.2",
            "--quiet",
            "--controllers",
            "dobac_model",
            "--episodes",
            "100000000",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "episodes" in err
    assert not out.exists()


# --- saving the learned state: what is refused before the run, what is said after it ----


def test_a_state_with_infinite_effort_limits_is_saved_on_the_command_line(tmp_path):
    """--no-torque-limits makes every limit +inf: the state is saved and loads back."""
    state = tmp_path / "s.npz"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "0.2",
        "--quiet",
        "--no-torque-limits",
        "--controllers",
        "dobac,pd",
        "--save-state",
        str(state),
        "--out",
        str(tmp_path / "out"),
    ]
    assert main(argv) == 0
    for name in ("controller1", "pd"):
        loaded = ControllerState.load(tmp_path / f"s.{name}.npz")
        assert np.isinf(loaded.law_params).sum() == 2  # the two joints' limits
    assert (tmp_path / "out" / "metrics.json").is_file()


def test_a_state_path_the_run_writes_is_refused_before_it_runs(tmp_path):
    spec = paper(0.2).replace(controllers=("dobac",))
    out = tmp_path / "out"
    out.mkdir()
    learning = Learning(save={"dobac": out / "dobac.npz"})
    with pytest.raises(ConfigError, match="is where the run also writes the result of dobac"):
        dp.run(spec, out_dir=out, learning=learning, workers=1)
    assert not any(out.iterdir())
    with pytest.raises(ConfigError, match="is a folder"):  # unwritable: refused before too
        dp.run(spec, learning=Learning(save={"dobac": out}), workers=1)


@pytest.mark.parametrize(
    "file, what",
    [
        ("dobac.npz", "the result of dobac"),
        ("metrics.json", "metrics.json"),
        ("report.html", "report.html"),
        ("errors.png", "errors.png"),
        ("play.html", "the playback of dobac"),
    ],
)
def test_the_command_line_refuses_a_state_path_it_writes_in_one_line(tmp_path, capsys, file, what):
    out = tmp_path / "out"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "0.2",
        "--quiet",
        "--controllers",
        "dobac",
        "--save-state",
        str(out / file),
        "--out",
        str(out),
        "--html",
        str(out / "play.html"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("dobac-pin: error: --save-state") and "\n" not in err
    assert f"is where the run also writes {what}" in err
    assert not out.exists()


@pytest.mark.filterwarnings("ignore::dobac_pin.studies.runner.DivergenceWarning")
def test_a_diverged_run_says_its_state_was_not_saved(tmp_path):
    spec = paper(0.2).replace(controllers=("dobac",), max_velocity=1e-3)
    target = tmp_path / "s.npz"
    with pytest.warns(
        StateNotSavedWarning,
        match=r"learned state of controller1 was not "
        r"saved to .*s\.npz': simulation diverged",
    ):
        outcome = dp.run(spec, learning=Learning(save={"dobac": target}), workers=1)
    assert not target.exists() and "state_file" not in outcome.records["dobac"]
    assert "StateNotSavedWarning" in [w["category"] for w in outcome.warnings]


def test_the_command_line_warns_in_one_line_that_a_diverged_state_was_not_saved(
    tmp_path, capsys, monkeypatch
):
    from dobac_pin.cli import simulate as cli_simulate

    prepare = cli_simulate.prepare_run

    def diverging(args):  # the run "diverges" as it starts
        arm, spec, _ = prepare(args)
        return spec.replace(max_velocity=1e-3).bind(arm)

    monkeypatch.setattr(cli_simulate, "prepare_run", diverging)
    target = tmp_path / "s.npz"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "0.2",
        "--quiet",
        "--controllers",
        "dobac",
        "--save-state",
        str(target),
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 1  # a failed run
    lines = [x for x in capsys.readouterr().err.splitlines() if "not saved" in x]
    assert len(lines) == 1 and lines[0].startswith(
        "dobac-pin: warning: the learned state of controller1 was not saved to"
    )
    assert not target.exists() and (tmp_path / "o" / "metrics.json").is_file()


def test_a_stopped_run_removes_the_learned_states_it_wrote(tmp_path, capsys, monkeypatch):
    """The --save-state files are outputs outside --out: stopped after they were written
    (here, by Ctrl-C while the tables are printed), they go with the rest."""
    import dobac_pin.cli.simulate as command

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "metrics_table", stopped)
    out, state = tmp_path / "o", tmp_path / "learned.npz"
    code = main(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--duration",
            "0.2",
            "--quiet",
            "--controllers",
            "dobac",
            "--save-state",
            str(state),
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 130 and not state.exists() and not out.exists()
    assert "removed the 1 learned-state file(s)" in err

"""dobac_pin.tune: the search space, the study's loop (a diverged trial fails, never
crashes), the best and the Pareto front, resuming, refusing a mismatched or damaged
study with the study left as it is, the outputs, and the command line's bad input."""

from __future__ import annotations

import json
import math

import pytest
from optuna.trial import TrialState

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.exceptions import ConfigError, ControllerNotFound, GainNotFound
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.studies.episodes import run_episodes
from dobac_pin.studies.runner import build_run
from dobac_pin.studies.toml import load_toml
from dobac_pin.studies.tuning import apply, controller_list, gains_of, search_space
from dobac_pin.studies.tuning.evaluate import Judge, trial_record
from dobac_pin.studies.tuning.storage import JOURNAL, open_storage, open_study
from dobac_pin.studies.tuning.study import StudyRun, best_row, optimise, pareto, sampler

D = 0.5  # [s] each run


def setting(duration: float = D) -> dp.RunSpec:
    spec = dp.paper_simulation().with_duration(duration)
    return spec.replace(sensor=SensorConfig.realistic(), controllers=("pd",))


def test_the_search_space_reaches_each_gain_and_refuses_what_it_does_not_have():
    spec = setting()
    arm = spec.load_arm()
    changes = {"observer_bandwidth": 80.0, "ka3": 500.0, "actor_rbf.n_nodes": 30}
    changed = apply(spec, "dobac", changes)
    gains = changed.gains_for("controller1", arm)
    assert gains.observer_bandwidth == 80.0 and gains.ka3 == 500.0
    assert gains.actor_rbf.n_nodes == 30
    assert gains.actor_rbf.layout == spec.gains_for("controller1", arm).actor_rbf.layout
    assert gains_of(changed, "controller1", arm)["actor_rbf.n_nodes"] == 30
    assert [d.name for d in search_space("adrc")] == ["bandwidth"]
    assert search_space("pd") == ()
    with pytest.raises(GainNotFound, match="did you mean 'dob.observer_bandwidth'"):
        apply(spec, "dob", {"observer_bandwith": 3.0})
    with pytest.raises(ConfigError, match="oracle"):
        controller_list(["pd", "oracle"])
    with pytest.raises(ControllerNotFound, match="did you mean"):
        controller_list(["dbo"])
    assert "oracle" not in controller_list("all") and "pd" in controller_list("all")


def test_the_best_is_the_least_mz_within_the_budget_and_the_front_is_non_dominated():
    rows = [
        {"number": 0, "Mz": 3.0, "roughness_ratio": 1.0, "feasible": True},
        {"number": 1, "Mz": 1.0, "roughness_ratio": 5.0, "feasible": False},
        {"number": 2, "Mz": 2.0, "roughness_ratio": 2.0, "feasible": True},
        {"number": 3, "Mz": 2.5, "roughness_ratio": 2.5, "feasible": True},  # dominated by 2
        {"number": 4, "Mz": None, "roughness_ratio": None, "feasible": False},  # failed
    ]
    assert best_row(rows)["number"] == 2
    assert pareto(rows) == [0, 2, 1]
    assert best_row([r for r in rows if not r["feasible"]]) is None


def test_a_run_that_diverges_is_a_failed_trial_and_the_study_goes_on(tmp_path):
    spec = setting()
    arm = spec.load_arm()
    assert "error" in trial_record(spec.replace(max_velocity=1e-3), "dob", arm=arm)
    storage = open_storage(tmp_path)
    study = open_study(storage, "s", {"x": 1}, sampler(0, search_space("dob")), "here")
    baseline = trial_record(spec, "pd", arm=arm)["roughness"]
    # every trial's gains diverge under this speed bound: each is a failed trial
    job = StudyRun("dob", spec.replace(max_velocity=1e-3), 1, baseline, 3.0, 3)
    optimise(study, job, Judge(arm, workers=1), batch=2)
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL] * 3
    assert all("diverged" in t.user_attrs["error"] for t in study.get_trials())


def test_tune_writes_its_records_resumes_and_refuses_other_settings(tmp_path):
    spec = setting()
    arm = spec.load_arm()
    record = dp.tune(spec, ["pd", "dob"], arm=arm, out=tmp_path, trials=4, workers=2)
    dob = record["controllers"]["dob"]
    default = spec.gains_for("dob", arm).observer_bandwidth
    assert len(dob["trials"]) == 4 and dob["trials"][0]["gains"] == {"observer_bandwidth": default}
    best = dob["best"]
    assert best["roughness_ratio"] <= 3.0
    assert best["Mz"] == min(r["Mz"] for r in dob["trials"] if r["feasible"])
    # the best trial's Mz is its run's, again: the tuning setting at the tuning seed
    again = trial_record(apply(spec, "dob", best["gains"]), "dob", arm=arm)
    assert again["Mz"] == best["Mz"]
    assert again["roughness"] / record["baseline"]["roughness"] == best["roughness_ratio"]
    held = dob["heldout"]
    assert held["seeds"] == [1, 2, 3] and len(held["Mz"]) == len(held["roughness_ratio"]) == 3
    assert held["Mz_stats"]["mean"] == pytest.approx(sum(held["Mz"]) / 3)
    assert dob["second_reference"]["reference"] == "minjerk"
    assert record["controllers"]["pd"]["heldout"]["roughness_ratio"] == [1.0, 1.0, 1.0]
    on_disk = json.loads((tmp_path / "tuning.json").read_text())
    assert on_disk["controllers"]["dob"]["best"] == best
    toml = load_toml(tmp_path / "tuned.toml")
    assert toml["gains"]["dob"]["observer_bandwidth"] == best["gains"]["observer_bandwidth"]
    tuned = dp.apply_toml(spec, toml)  # as simulate --config reads it
    assert tuned.gains_for("dob", arm).observer_bandwidth == best["gains"]["observer_bandwidth"]
    assert tuned.controllers == ("pd", "dob") and tuned.sensor == spec.sensor
    assert toml["simulation"]["duration"] == D and toml["sensor"]["seed"] == 0
    # resumed: the same study, two more trials, the first four as they were
    more = dp.tune(spec, ["dob"], arm=arm, out=tmp_path, trials=6, workers=2)
    trials = more["controllers"]["dob"]["trials"]
    assert len(trials) == 6 and trials[:4] == dob["trials"]
    # another budget is another study: refused, the journal left byte for byte
    journal = (tmp_path / JOURNAL).read_bytes()
    with pytest.raises(ConfigError, match="budget: 3.0 there, 2.0 here"):
        dp.tune(spec, ["dob"], arm=arm, out=tmp_path, trials=6, budget=2.0)
    assert (tmp_path / JOURNAL).read_bytes() == journal


def test_a_damaged_journal_is_refused_and_left_as_it_is(tmp_path):
    (tmp_path / JOURNAL).write_bytes(b'{"op_code": 0}\nnot a log entry\n')
    with pytest.raises(ConfigError, match="damaged study journal"):
        dp.tune(setting(), ["dob"], out=tmp_path, trials=2)
    assert (tmp_path / JOURNAL).read_bytes() == b'{"op_code": 0}\nnot a log entry\n'


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["--controllers", "dbo"], "did you mean 'dob'"),
        (["--controllers", "oracle"], "oracle"),
        (["--budget", "0"], "--budget must be finite and > 0"),
        (["--trials", "0"], "--trials must be an integer >= 1"),
        (["--sensor-seed", "3"], "give --seed"),
        (["--gain", "adrc.bandwith=300"], "did you mean 'adrc.bandwidth'"),
        (["--seed", "-1"], "--seed"),
    ],
)
def test_the_command_line_refuses_bad_input_in_one_line(tmp_path, capsys, args, said):
    argv = ["tune", "--robot", "two_link_planar", "--out", str(tmp_path / "o"), "--no-show"]
    assert main(argv + args) == 2
    err = capsys.readouterr().err.strip()
    assert said in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_the_command_line_refuses_a_damaged_study_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / JOURNAL).write_text("garbage\n")
    argv = ["tune", "--robot", "two_link_planar", "--controllers", "dob", "--out", str(out)]
    assert main([*argv, "--no-show", "--trials", "2", "--duration", str(D)]) == 2
    assert "damaged study journal" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [JOURNAL]


def test_the_command_line_tunes_and_reports(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["tune", "--robot", "two_link_planar", "--controllers", "pd,adrc", "--out", str(out)]
    assert main([*argv, "--no-show", "--quiet", "--trials", "3", "--duration", str(D)]) == 0
    printed = capsys.readouterr().out
    assert "adrc" in printed and "tuned Mz" in printed
    names = {p.name for p in out.iterdir()}
    assert {"tuning.json", "tuned.toml", "report.html", "tuning_pareto.png"} <= names
    record = json.loads((out / "tuning.json").read_text())
    assert record["sensor"] == SensorConfig.realistic().record()  # the default sensing
    page = (out / "report.html").read_text()
    assert "Defaults against tuned" in page and "data:image/png;base64," in page
    assert not math.isnan(record["controllers"]["adrc"]["trials"][0]["Mz"])


def test_the_trials_run_on_a_dask_cluster_as_on_forked_workers(tmp_path, capsys):
    """--executor dask: the same trials (the same sampler, seed and runs) as forked workers."""
    argv = ["tune", "--robot", "two_link_planar", "--controllers", "pd,dob", "--trials", "3"]
    argv += ["--duration", str(D), "--heldout", "1", "--workers", "2", "--no-show", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "forked")]) == 0
    assert main([*argv, "--out", str(tmp_path / "dask"), "--executor", "dask"]) == 0
    capsys.readouterr()
    trials = [
        [
            (t["gains"], t["Mz"])
            for t in json.loads((tmp_path / k / "tuning.json").read_text())["controllers"]["dob"][
                "trials"
            ]
        ]
        for k in ("forked", "dask")
    ]
    assert trials[0] == trials[1] and len(trials[0]) == 3


def test_a_learner_is_judged_at_its_kth_episode_and_the_others_run_once():
    spec = setting()
    arm = spec.load_arm()
    figures = trial_record(spec, "dobac", episodes=2, arm=arm)
    plant, controller, reference = build_run(spec, "dobac", arm)
    done = run_episodes(plant, controller, reference, D, 2, sensor=spec.sensor)
    assert figures["Mz"] == done.records[1]["Mz_max"] != done.records[0]["Mz_max"]
    assert trial_record(spec, "dob", episodes=2, arm=arm) == trial_record(spec, "dob", arm=arm)

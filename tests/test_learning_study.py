"""The learning study: last over best on hand-made curves, the trained box on hand-made
references, the learners and peers checked, a short study's arithmetic, and the
``learn`` command's bad input (one line, exit status 2, nothing written)."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.exceptions import ConfigError
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.reference import MinimumJerk, RampedSine
from dobac_pin.reference.base import ReferenceSample
from dobac_pin.studies.build import build_run
from dobac_pin.studies.episodes import run_episodes
from dobac_pin.studies.learning_study import (
    SAMPLES,
    TrainedBox,
    check_study,
    default_tests,
    final_over_best,
    learners_and_peers,
    learning_study,
)
from dobac_pin.viz.learning_study import curve_rows, transfer_rows

T = 10.0  # [s] the hand-made references' duration


def records(values) -> list[dict]:
    return [{"episode": k + 1, "Mz_max": v} for k, v in enumerate(values)]


def test_last_over_best_on_hand_made_curves():
    assert final_over_best(records([3.0, 2.0, 2.2])) == pytest.approx(1.1)
    assert final_over_best(records([3.0, 2.0, 1.0])) == 1.0  # the last is the best
    assert final_over_best(records([0.5])) == 1.0
    diverged = records([1.0, 0.9]) + [{"episode": 3, "error": "diverged at t = 1 s"}]
    assert final_over_best(diverged) == math.inf
    with pytest.raises(ConfigError):
        final_over_best([])


class Steps:
    """s = ``inside`` for t < T/2 and ``outside`` after, at rest (s' = 0): one joint."""

    nv = 1

    def __init__(self, inside: float, outside: float) -> None:
        self.inside, self.outside = inside, outside

    def sample(self, t: float) -> ReferenceSample:
        s = self.inside if t < T / 2 else self.outside
        return ReferenceSample(np.array([s]), np.zeros(1), np.zeros(1))


def test_the_box_is_the_training_references_range_of_s_and_its_rate():
    box = TrainedBox.of(RampedSine(amplitude=(0.5,), omega=(2.0,)), T)
    assert box.s_lo[0] == pytest.approx(-0.5, abs=1e-3)  # A, the ramp and the sampling aside
    assert box.s_hi[0] == pytest.approx(0.5, abs=1e-3)
    assert box.v_hi[0] == pytest.approx(1.0, abs=2e-2)  # A w, the ramp aside


def test_a_reference_half_outside_the_box_is_beyond_by_its_share_of_samples():
    box = TrainedBox.of(RampedSine(amplitude=(0.5,), omega=(2.0,)), T)
    half = Steps(0.1, 2.0)
    t = np.linspace(0.0, T, SAMPLES)
    assert box.outside_fraction(half, T) == np.mean(t >= T / 2)  # exactly those samples
    assert box.classify(half, T)["where"] == "beyond"
    assert box.classify(Steps(0.1, -0.3), T) == {
        "where": "inside",
        "outside_fraction": 0.0,
        "amplitude_ratio": pytest.approx(0.4 / (box.s_hi[0] - box.s_lo[0])),
        "speed_ratio": 0.0,
    }
    # just past the edge: within the tolerance of 1 % of the width, inside; past it, not
    edge = box.s_hi[0] + 0.005 * (box.s_hi[0] - box.s_lo[0])
    assert box.classify(Steps(0.0, edge), T)["where"] == "inside"
    assert box.classify(Steps(0.0, edge), T, tolerance=0.0)["where"] == "beyond"


def test_a_smaller_slower_sine_is_inside_and_a_larger_faster_move_beyond():
    train = RampedSine(amplitude=(0.5, 0.4), omega=(2.0, 1.5))
    box = TrainedBox.of(train, T)
    half = RampedSine(amplitude=(0.25, 0.2), omega=(2.0, 1.5))  # every sample halved
    where = box.classify(half, T)
    assert where["where"] == "inside" and where["outside_fraction"] == 0.0
    assert where["amplitude_ratio"] == pytest.approx(0.5, rel=1e-12)
    assert where["speed_ratio"] == pytest.approx(0.5, rel=1e-12)
    move = MinimumJerk(((0.0, 0.0), (0.8, 0.6), (0.0, 0.0), (-0.8, -0.6)), 0.5)
    assert box.classify(move, T)["where"] == "beyond"


def test_the_default_tests_are_two_inside_the_box_and_one_beyond():
    arm = dp.load_arm("two_link_planar")
    train = RampedSine(amplitude=(0.6, 0.8), omega=(3.14,))
    box = TrainedBox.of(train, T)
    tests = default_tests(box, arm)
    where = [box.classify(ref, T) for ref in tests.values()]
    assert [w["where"] for w in where] == ["inside", "inside", "beyond"]
    assert where[2]["speed_ratio"] == pytest.approx(1.5, rel=0.02)  # 1.5x the peak speed


def test_learners_must_learn_and_peers_must_not():
    assert learners_and_peers(["dobac", "controller2"], ["adrc"]) == (
        ["controller1", "controller2"],
        ["adrc"],
    )
    with pytest.raises(ConfigError, match="learns nothing"):
        learners_and_peers(["pd"], [])
    with pytest.raises(ConfigError, match="learns"):
        learners_and_peers(["controller1"], ["controller2"])


@pytest.fixture(scope="module")
def short_study():
    spec = dp.paper_simulation().with_duration(1.0)
    spec = spec.replace(sensor=SensorConfig.realistic())
    arm = spec.load_arm()
    tests = {"halved": RampedSine(amplitude=(0.3, 0.4), omega=(3.14,))}
    return learning_study(spec, arm, ["controller1"], tests, ["pd"], episodes=2, heldout=2)


def test_a_short_studys_numbers_follow_from_its_runs(short_study):
    record = short_study.record
    learner = record["learners"]["controller1"]
    mz = [r["Mz_max"] for r in learner["curve"]]
    assert [r["episode"] for r in learner["curve"]] == [1, 2]
    assert learner["final_over_best"] == pytest.approx(mz[-1] / min(mz))
    assert record["heldout_seeds"] == [1, 2]
    test = record["tests"]["halved"]
    assert test["box"]["where"] == "inside"
    run = test["learners"]["controller1"]
    assert run["mean_trained"] == pytest.approx(np.mean(run["from_trained"]))
    assert run["trained_over_zero"] == pytest.approx(run["mean_trained"] / run["mean_zero"])
    assert run["from_zero"][0] != run["from_zero"][1]  # another noise seed, another run
    peer = test["peers"]["pd"]
    assert test["ahead"]["controller1"]["pd (peer)"] == pytest.approx(
        peer["mean"] / run["mean_trained"]
    )
    json.dumps(record)  # plain data
    first, last = short_study.maps["controller1"]
    assert not np.array_equal(first.f_hat, last.f_hat)  # the second started from the first


def test_the_studys_curve_is_the_episodes_of_run_episodes(short_study):
    spec = dp.paper_simulation().with_duration(1.0)
    spec = spec.replace(sensor=SensorConfig.realistic())  # seed 0: the training's
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "controller1", arm)
    direct = run_episodes(
        plant,
        controller,
        reference,
        spec.duration,
        2,
        window=spec.metric_window,
        record_every=spec.record_every,
        sensor=spec.sensor,
    ).records
    assert short_study.record["learners"]["controller1"]["curve"] == direct  # bit for bit


def learn(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["learn", *argv])
    return code, err.getvalue()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--controllers", "pd"], "learns nothing"),
        (["--peers", "dobac"], "learns"),
        (["--controllers", "dobacc"], "dobacc"),
        (["--transfer", "spiral"], "--transfer"),
        (["--transfer", "minjerk:speed=3"], "KEY=VALUE"),
        (["--transfer", "sine:amplitude=big"], "must be a number"),
        (["--sensor-seed", "3"], "--seed"),
        (["--seed", "-1"], "--seed"),
        (["--episodes", "0"], "--episodes"),
        (["--heldout", "0"], "--heldout"),
        (["--episodes", "100000000"], "learning study"),
        (["--transfer", "missing.csv"], "missing.csv"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_with_nothing_written(tmp_path, argv, says):
    out = tmp_path / "out"
    code, err = learn("--robot", "two_link_planar", "--out", str(out), "--quiet", *argv)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and says in err
    assert "Traceback" not in err
    assert not out.exists()


def test_learn_writes_the_record_the_figures_and_the_page(tmp_path):
    out = tmp_path / "learn"
    code, err = learn(
        "--robot",
        "two_link_planar",
        "--controllers",
        "DOBAC",
        "--peers",
        "pd",
        "--duration",
        "1",
        "--episodes",
        "2",
        "--heldout",
        "1",
        "--transfer",
        "sine:amplitude=0.2,omega=2",
        "--out",
        str(out),
        "--quiet",
    )
    assert code == 0, err
    record = json.loads((out / "learning.json").read_text())
    assert list(record["learners"]) == ["controller1"]
    assert record["sensor"]["seed"] == 0 and record["heldout_seeds"] == [1]  # realistic
    test = record["tests"]["sine:amplitude=0.2,omega=2"]
    assert test["reference"] == {"kind": "sine", "params": {"amplitude": 0.2, "omega": 2.0}}
    assert set(test["peers"]) == {"pd"}
    page = (out / "report.html").read_text()
    for name in ("learning_curve.png", "learning_map.png"):
        assert (out / name).is_file() and name in page


def test_the_tables_show_the_records_best_and_the_least_lead():
    record = {
        "learners": {
            "controller1": {
                "curve": records([3.0, 2.0, 2.2]),
                "best_episode": 2,
                "final_over_best": 1.1,
            }
        },
        "tests": {
            "far": {
                "box": {
                    "where": "beyond",
                    "outside_fraction": 0.25,
                    "amplitude_ratio": 1.5,
                    "speed_ratio": 2.0,
                },
                "learners": {
                    "controller1": {"mean_trained": 1.0, "mean_zero": 2.0, "trained_over_zero": 0.5}
                },
                "peers": {"adrc": {"mean": 1.3}, "dob": {"mean": 4.0}},
                "ahead": {"controller1": {"adrc (peer)": 1.3, "dob (peer)": 4.0}},
            }
        },
    }
    assert curve_rows(record) == [["controller1", "3", "2.2", "2 (2)", "1.100"]]
    rows = transfer_rows(record)
    assert rows[0][:2] == ["far", "beyond (25 % out; x1.5 amplitude, x2 speed)"]
    assert rows[0][2:] == ["controller1", "1", "2", "0.500", "x1.30 (adrc (peer))"]
    assert [r[2] for r in rows[1:]] == ["adrc (peer)", "dob (peer)"]


def test_a_state_the_guard_refuses_is_recorded_and_shown_as_from_zero():
    """dobac_eso's guard refuses a trained state on a reference beyond its box: the
    record says so per seed, the table says the trained run was from zero, and the
    guard's warning does not leak."""
    import warnings

    from dobac_pin.viz.learning_study import transfer_rows

    spec = dp.paper_simulation().with_duration(0.5)
    arm = spec.load_arm()
    tests = {"wide": RampedSine(amplitude=(1.2, 1.5), omega=(6.0,))}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        study = learning_study(spec, arm, ["dobac_eso"], tests, [], episodes=1, heldout=2)
    run = study.record["tests"]["wide"]["learners"]["dobac_eso"]
    assert run["refused"] == [True] * len(run["from_zero"])  # (ideal sensing: one run)
    assert run["from_trained"] == run["from_zero"]
    assert any(
        "refused: from zero" in str(cell) for row in transfer_rows(study.record) for cell in row
    )


def test_ilc_with_a_thinned_record_is_refused_before_any_learner_trains(tmp_path):
    """ILC learns from every tick of an episode: with record_every > 1 the study is
    refused up front, not after the learners listed before it have trained."""
    spec = dp.paper_simulation().with_duration(0.5).replace(record_every=10)
    with pytest.raises(ConfigError, match="record_every.*every tick"):
        check_study(spec, 2, 0, 1, 2, 1, ["controller1", "ilc"])
    check_study(spec, 1, 0, 1, 2, 1, ["controller1"])  # an actor learner: fine

"""A CSV reference shorter than the run: refused, unless asked to hold (then a warning)."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.exceptions import ConfigError
from dobac_pin.reference import ReferenceHoldWarning, SampledReference
from dobac_pin.studies import ReferenceSpec
from dobac_pin.studies.references import check_reference_limits

ROOT = Path(__file__).resolve().parents[1]
T_END = 0.3  # [s] where the samples end
DURATION = 0.5  # [s] the run, longer


def write_csv(path: Path, t_end: float = T_END) -> Path:
    t = np.linspace(0.0, t_end, 31)
    rows = "\n".join(f"{x:.6f},{0.1 * np.sin(3 * x):.6f},{-0.05 * x:.6f}" for x in t)
    path.write_text("t,q1,q2\n" + rows + "\n")
    return path


@pytest.fixture(scope="module")
def arm():
    return dp.load_arm("two_link_planar")


def run_pd(arm, reference, duration=DURATION):
    study = dp.paper_simulation()
    controller = dp.make_controller("pd", arm, study.law, reference, duration, gains=study.gains)
    return dp.simulate(dp.Plant(arm, study.plant), controller, reference, duration)


def samples():
    t = np.linspace(0.0, T_END, 7)
    return t, np.column_stack([0.1 * t, -0.2 * t])


def test_short_samples_are_refused_before_the_run(arm):
    ref = SampledReference(*samples())
    with pytest.raises(ConfigError, match=r"ends at t = 0\.3 s, before the run does") as err:
        run_pd(arm, ref)
    assert "hold" in str(err.value)  # the message says how to ask for the hold


def test_holding_warns_once_and_holds_at_rest(arm):
    ref = SampledReference(*samples(), hold=True)
    with pytest.warns(ReferenceHoldWarning, match=r"ends at t = 0\.3 s") as caught:
        result = run_pd(arm, ref)
        run_pd(arm, ref)  # the same reference again: no second warning
    assert len([w for w in caught if w.category is ReferenceHoldWarning]) == 1
    assert issubclass(ReferenceHoldWarning, UserWarning)
    after = result.t > T_END
    assert after.any()
    np.testing.assert_array_equal(result.q_ref[after], np.tile(result.q_ref[-1], (after.sum(), 1)))
    np.testing.assert_allclose(result.q_ref[-1], [0.1 * T_END, -0.2 * T_END], atol=1e-12)


def test_samples_that_cover_the_run_say_nothing(arm, tmp_path):
    ref = SampledReference.from_csv(write_csv(tmp_path / "long.csv", t_end=DURATION))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run_pd(arm, ref)
        assert check_reference_limits(arm, ref, DURATION) == []


def test_vectorised_table_matches_the_samples():
    ref = SampledReference(*samples(), hold=True)
    t = np.array([-0.1, 0.0, 0.05, 0.17, T_END])
    S, SD, SDD = ref.sample_many(t)
    for k, x in enumerate(t):
        one = ref.sample(float(x))
        np.testing.assert_array_equal(S[k], one.s)
        np.testing.assert_array_equal(SD[k], one.s_dot)
        np.testing.assert_array_equal(SDD[k], one.s_ddot)


def test_toml_hold_is_read_and_checked(arm, tmp_path):
    csv = write_csv(tmp_path / "short.csv")
    toml = tmp_path / "run.toml"
    toml.write_text(f'[reference]\nkind = "csv"\nfile = "{csv}"\nhold = true\n')
    spec = dp.apply_toml(dp.paper_simulation(), dp.load_toml(toml))
    ref = spec.build_reference(arm)
    assert ref.hold and ref.t1 == pytest.approx(T_END)
    with pytest.raises(ConfigError, match="reference.hold"):
        ReferenceSpec("csv", {"file": str(csv), "hold": "yes"})
    with pytest.raises(ConfigError, match="hold"):
        SampledReference(*samples(), hold=1)


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "dobac_pin.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def test_cli_refuses_then_holds_on_request(tmp_path):
    csv = write_csv(tmp_path / "short.csv")
    common = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--controllers",
        "pd",
        "--quiet",
        "--reference",
        str(csv),
        "--duration",
        str(DURATION),
    ]
    refused = cli(*common, "--out", "refused", cwd=tmp_path)
    assert refused.returncode == 2
    lines = refused.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dobac-pin: error: reference = ")
    assert "ends at t = 0.3 s" in lines[0] and "--hold-reference" in lines[0]
    assert not (tmp_path / "refused").exists()

    held = cli(*common, "--hold-reference", "--out", "held", cwd=tmp_path)
    assert held.returncode == 0, held.stderr
    warned = [x for x in held.stderr.splitlines() if "ends at t = 0.3 s" in x]
    assert len(warned) == 1 and warned[0].startswith("dobac-pin: warning: the reference ")
    assert "Warning:" not in held.stderr  # no raw Python warning line
    assert (tmp_path / "held" / "pd.npz").is_file()

    other = cli(
        "simulate", "--robot", "two_link_planar", "--hold-reference", "--out", "x", cwd=tmp_path
    )
    assert other.returncode == 2 and "holds a CSV reference only" in other.stderr

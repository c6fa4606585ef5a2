"""Messages for bad names: a did-you-mean for every unknown name, one prefix, fixed-base
robots only where an arm is asked for."""

from __future__ import annotations

import pytest

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.exceptions import ConfigError, RobotNotFound
from dobac_pin.model.loader import fixed_base_candidates
from dobac_pin.studies import ReferenceSpec
from dobac_pin.studies.references import check_keys


def _error(args, capsys) -> str:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    return err


def test_a_bad_duration_says_its_prefix_once(capsys):
    err = _error(["simulate", "--robot", "ur5", "--duration", "-5"], capsys)
    assert err.count("dobac-pin") == 2  # the prefix, and the help to see
    assert err.startswith("dobac-pin: error: --duration must be") and err.count("--duration") == 1


def test_controllers_are_case_insensitive(tmp_path, capsys):
    args = ["simulate", "--robot", "two_link_planar", "--duration", "0.02", "--quiet"]
    assert main([*args, "--controllers", "PD,DOBAC", "--out", str(tmp_path / "a")]) == 0
    assert "dobac" in capsys.readouterr().out
    err = _error([*args, "--controllers", "PDD", "--out", str(tmp_path / "b")], capsys)
    assert "did you mean 'pd'" in err


def test_unknown_keys_and_kinds_get_a_did_you_mean():
    with pytest.raises(ConfigError, match="did you mean friction"):
        check_keys("plant", {"frction": 1.0}, ("friction", "disturbance"))
    with pytest.raises(ConfigError, match="did you mean circle"):
        ReferenceSpec("cirle")
    with pytest.raises(ConfigError, match="did you mean radius"):
        ReferenceSpec("circle", {"raduis": 0.1})


def test_an_unknown_robot_lists_only_fixed_base_ones():
    with pytest.raises(RobotNotFound) as err:
        dp.load_arm("ur55")
    assert "ur5" in str(err.value).split("(valid")[0]  # did you mean
    fixed = set(fixed_base_candidates())
    assert set(err.value.valid) - {"two_link_planar", "single_link"} <= fixed
    assert "anymal" not in err.value.valid and "solo12" not in err.value.valid

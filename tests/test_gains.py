"""Each controller's gains (dobac_pin.control.gains): the records, their validation, and
one gain set the same way from Python, TOML, the command line and sweep grids."""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli.app import build_parser
from dobac_pin.cli.options import prepare_run
from dobac_pin.cli.sweep import _grid, _points, gain_axes
from dobac_pin.control.gains import Gains, gain_specs, gain_values, set_gains
from dobac_pin.control.registry import REGISTRY, gains_tables
from dobac_pin.exceptions import ConfigError, ControllerNotFound, GainNotFound
from dobac_pin.studies import gains_toml
from dobac_pin.studies.defaults import defaults_for
from dobac_pin.studies.sweep import point_spec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DOCS = Path(__file__).resolve().parents[1] / "docs"
CLASSES = list(dict.fromkeys(e.gains for e in REGISTRY.values()))
SPECS = [(cls, s) for cls in CLASSES for s in gain_specs(cls)]


def _id(item) -> str:
    cls, spec = item
    return f"{cls.__name__}.{spec.name}"


# --- The registry ------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_entry_has_a_label_a_colour_and_its_classes_gains(name):
    entry = REGISTRY[name]
    assert entry.label and "\n" not in entry.label
    assert re.fullmatch(r"#[0-9a-f]{6}", entry.color)
    assert issubclass(entry.gains, Gains) and entry.cls.gains_class is entry.gains
    assert dataclasses.is_dataclass(entry.gains) and entry.gains.__dataclass_params__.frozen
    assert isinstance(entry.learns, bool) and isinstance(entry.arena, bool)
    assert entry.learns == bool(entry.cls.learned_state)  # what it keeps is what it learns


def test_labels_and_colours_are_the_controllers_own():
    entries = list(REGISTRY.values())
    assert len({e.label for e in entries}) == len(entries)
    # Controllers 1 and 2 keep the colours the paper's figures always had.
    assert (REGISTRY["controller1"].color, REGISTRY["controller2"].color) == ("#1f77b4", "#d62728")


def test_the_arena_takes_its_controllers_from_the_registry():
    from dobac_pin.studies import arena

    assert arena.CONTROLLERS == tuple(e.short for e in REGISTRY.values() if e.arena)
    assert "ac" not in arena.CONTROLLERS and arena.CONTROLLERS[0] == "pd"


# --- The records ------------------------------------------------------------------------
@pytest.mark.parametrize("item", SPECS, ids=_id)
def test_every_gain_says_what_it_is_and_where_it_may_go(item):
    cls, spec = item
    assert spec.meaning and spec.rule and spec.unit
    if spec.low is not None:
        assert spec.low < spec.high and (spec.low > 0 or not spec.log)
        if spec.stable_high is not None:  # the search stays inside the stable range
            assert spec.high <= spec.stable_high and spec.stable_note
    default = gain_values(cls())[spec.name]
    if spec.choices is not None:
        assert default in spec.choices
    if spec.stable_low is not None and isinstance(default, float):
        assert spec.stable_low <= default <= spec.stable_high


def test_names_say_roles_not_letters():
    names = {s.name for _, s in SPECS}
    assert "a" not in names
    assert {"observer_bandwidth", "momentum_observer_gain", "bandwidth"} <= names
    assert [s.name for s in gain_specs(dp.AdrcGains)] == ["bandwidth"]
    assert gain_specs(REGISTRY["pd"].gains) == ()


@pytest.mark.parametrize("item", SPECS, ids=_id)
def test_each_gain_refuses_a_bad_value(item):
    cls, spec = item
    head, _, rest = spec.name.partition(".")
    bad = "nonsense" if spec.choices is not None else (math.nan if not spec.integer else -1)
    with pytest.raises(ConfigError) as info:
        set_gains(cls(), {spec.name: bad}, "x")
    assert info.value.field == f"x.{spec.name}"


@pytest.mark.parametrize(
    "cls, field", [(dp.DobGains, "observer_bandwidth"), (dp.MobGains, "momentum_observer_gain")]
)
@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, "80", None, True])
def test_observer_gains_must_be_positive_numbers(cls, field, value):
    with pytest.raises(ConfigError) as info:
        cls(**{field: value})
    assert info.value.field == field


def test_the_paper_gains_give_the_actor_a_quarter_percent_and_the_defaults_most():
    """(ka3 / beta) / (ka1 + ka3 / beta): docs/reproduction.md's 0.25 %, the defaults' 98 %."""
    assert dp.DobacGains.paper_simulation().actor_share == pytest.approx(0.05 / 20.05)
    arm = dp.load_arm("two_link_planar")
    assert dp.DobacGains.for_arm(arm, dp.LawConfig()).actor_share == pytest.approx(5 / 5.1)


# --- A run specification's gains ---------------------------------------------------------
@pytest.fixture(scope="module")
def paper():
    return dp.paper_simulation()


def test_with_gains_gives_a_new_validated_spec(paper):
    spec = paper.with_gains({"adrc.bandwidth": 320, "dobac.ka3": 500.0, "ac.beta": 50.0})
    assert spec.gains["adrc"] == dp.AdrcGains(bandwidth=320.0)
    assert spec.gains["controller1"].ka3 == 500.0  # an alias names its controller
    assert spec.gains["controller2"].beta == 50.0 and spec.gains["controller2"].ka3 == 5.0
    assert paper.gains["controller1"].ka3 == 5.0 and "adrc" not in paper.gains  # untouched
    # the rest of Controller 1's gains are the paper's
    rest = {k: v for k, v in gain_values(spec.gains["controller1"]).items() if k != "ka3"}
    assert rest == {k: v for k, v in gain_values(paper.gains["controller1"]).items() if k != "ka3"}


def test_a_nested_gain_and_a_whole_layer(paper):
    spec = paper.with_gains({"dobac.actor_rbf.width": 3.0, "dobac.actor_rbf.n_nodes": 50})
    assert spec.gains["controller1"].actor_rbf == dp.RbfConfig(50, 3.0, "random", 0)
    whole = paper.with_gains({"dobac.actor_rbf": dp.RbfConfig(50, 3.0, "random", 0)})
    assert whole == spec
    with pytest.raises(ConfigError, match="set whole and gain by gain"):
        paper.with_gains({"dobac.actor_rbf": dp.RbfConfig(), "dobac.actor_rbf.width": 2.0})


@pytest.mark.parametrize(
    "changes, error, hint",
    [
        ({"adrc.bandwith": 3.0}, GainNotFound, "did you mean 'adrc.bandwidth'"),
        ({"adrx.bandwidth": 3.0}, ControllerNotFound, "did you mean 'adrc'"),
        ({"bandwidth": 3.0}, GainNotFound, "did you mean 'adrc.bandwidth'"),
        ({"dob.a": 3.0}, GainNotFound, "dob.observer_bandwidth"),
        ({"dobac.actor_rbf.widht": 3.0}, GainNotFound, "controller1.actor_rbf.width"),
        ({"pd.k1": 3.0}, GainNotFound, "unknown gain 'pd.k1'"),
    ],
)
def test_unknown_names_say_what_was_meant(paper, changes, error, hint):
    with pytest.raises(error, match=re.escape(hint)):
        paper.with_gains(changes)


def test_a_bad_value_names_the_gain(paper):
    with pytest.raises(ConfigError) as info:
        paper.with_gains({"adrc.bandwidth": -3.0})
    assert info.value.field == "adrc.bandwidth"
    with pytest.raises(ConfigError, match="must be a AdrcGains"):
        paper.replace(gains={"adrc": dp.MobGains()})
    with pytest.raises(ConfigError, match="twice"):
        paper.replace(gains={"dobac": dp.DobacGains(), "controller1": dp.DobacGains()})


def test_an_absent_controller_runs_at_its_defaults_for_the_arm(paper):
    arm = paper.load_arm()
    assert "adrc" not in paper.gains
    law = paper.law
    assert paper.gains_for("adrc", arm) == dp.AdrcGains.for_arm(arm, law)
    assert paper.gains_for("dobac", arm) is paper.gains["controller1"]
    ctl = dp.make_controller("adrc", arm, law, paper.reference, 0.1, gains=paper.gains)
    assert ctl.gains == dp.AdrcGains(bandwidth=400.0)
    np.testing.assert_array_equal(ctl.own_params("l"), [1200.0, 3 * 400.0**2, 400.0**3])


# --- Python, TOML, the command line and grids: one spec -----------------------------------
def _cli_spec(tmp_path, *argv):
    args = build_parser().parse_args(
        ["simulate", "--robot", "ur5", "--duration", "1", "--out", str(tmp_path), *argv]
    )
    return prepare_run(args)[1]


def test_a_gain_set_three_ways_gives_the_same_spec(tmp_path):
    base = _cli_spec(tmp_path)
    python = base.with_gains({"adrc.bandwidth": 320.0, "dobac.actor_rbf.width": 2.5})
    path = tmp_path / "g.toml"
    path.write_text("[gains.adrc]\nbandwidth = 320\n[gains.dobac.actor_rbf]\nwidth = 2.5\n")
    toml = _cli_spec(tmp_path, "--config", str(path))
    flags = _cli_spec(
        tmp_path, "--gain", "adrc.bandwidth=320", "--gain", "dobac.actor_rbf.width=2.5"
    )
    assert python == toml == flags
    assert type(flags.gains["adrc"].bandwidth) is float


def test_a_flag_overrides_the_file(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text("[gains.mob]\nmomentum_observer_gain = 50\n")
    spec = _cli_spec(tmp_path, "--config", str(path), "--gain", "mob.momentum_observer_gain=60")
    assert spec.gains["mob"].momentum_observer_gain == 60.0


@pytest.mark.parametrize(
    "flag, message",
    [
        ("adrc.bandwith=3", "did you mean 'adrc.bandwidth'"),
        ("dobac.actor_rbf.n_nodes=2.5", "must be an integer"),
        ("dobac.actor_rbf.layout=grid", "must be one of"),
        ("dobac.Q=1,x", "must be a number"),
    ],
)
def test_a_bad_flag_is_refused(tmp_path, flag, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        _cli_spec(tmp_path, "--gain", flag)


def test_gains_toml_reads_back_to_the_same_gains():
    arm = dp.load_arm("double_pendulum_continuous")
    spec = defaults_for(arm).with_gains(
        {"adrc.bandwidth": 123.5, "dobac.critic_shape": "per_joint"}
    )
    text = gains_toml(spec)
    back = dp.apply_toml(defaults_for(arm), tomllib.loads(text))
    assert back == spec
    only = tomllib.loads(gains_toml(spec.gains, names=["adrc", "dobac"]))
    assert set(only["gains"]) == {"adrc", "controller1"}


def test_a_grid_axis_of_gains_is_the_same_spec_point_by_point():
    arm = dp.load_arm("two_link_planar")
    spec = dp.paper_simulation().replace(controllers=("adrc", "pd"))
    name, raw = _grid("adrc.bandwidth=80,160,320")
    axes = gain_axes([(name, raw), ("payload", [0.0, 0.5])], spec, arm, ["adrc", "pd"])
    assert axes == [("adrc.bandwidth", [80.0, 160.0, 320.0]), ("payload", [0.0, 0.5])]
    points = _points(["adrc", "pd"], axes)
    assert len(points) == 3 * 2 + 2  # pd does not repeat over adrc's bandwidth
    point = {"controller": "adrc", "adrc.bandwidth": 160.0, "payload": 0.0}
    got = point_spec(spec, arm, point)
    assert got == spec.with_gains({"adrc.bandwidth": 160.0}).replace(controllers=("adrc",))
    with pytest.raises(ConfigError, match="does not run"):
        gain_axes([("mob.momentum_observer_gain", ["1"])], spec, arm, ["adrc", "pd"])


# --- The defaults' rule -----------------------------------------------------------------
@pytest.mark.parametrize("robot", ["ur5", "double_pendulum_continuous"])
def test_the_defaults_follow_the_stated_rule(robot):
    arm = dp.load_arm(robot)
    spec = defaults_for(arm)
    law = spec.law
    assert (law.k1, law.k2, law.dt) == (30.0, 10.0, 5e-4)
    assert set(spec.gains) == set(REGISTRY)  # every controller's, written out
    assert spec.gains["adrc"].bandwidth == min(10 * (law.k1 + law.k2), 0.2 / law.dt) == 400.0
    assert spec.gains["dob"].observer_bandwidth == 2 * (law.k1 + law.k2)
    assert spec.gains["mob"].momentum_observer_gain == 2 * (law.k1 + law.k2)
    m_diag = np.diag(arm.mass_matrix(arm.q_home))
    for name in ("controller1", "controller2", "dobac_model"):
        g = spec.gains[name]
        assert g.observer_bandwidth == 2 * (law.k1 + law.k2) == spec.gains["dob"].observer_bandwidth
        np.testing.assert_allclose(g.R, 1.0 / m_diag**2, rtol=1e-15)
        assert (g.ka1, g.ka2, g.ka3) == (0.1, 0.01, 500.0) and g.actor_share > 0.95
        assert g.actor_rbf == dp.RbfConfig(50, 3.0, "random", 0)
    # a slower law scales the observers with it
    slow = law.replace(k1=10.0, k2=5.0)
    assert dp.DobGains.for_arm(arm, slow).observer_bandwidth == 30.0
    assert dp.AdrcGains.for_arm(arm, law.replace(dt=2e-3)).bandwidth == 100.0  # 0.2 / dt


def test_the_paper_studies_keep_the_papers_printed_gains():
    for spec, preset in (
        (dp.paper_simulation(), dp.DobacGains.paper_simulation()),
        (dp.paper_payload(0.5), dp.DobacGains.paper_payload()),
    ):
        assert spec.gains["controller1"] == spec.gains["controller2"] == preset


# --- The docs -----------------------------------------------------------------------------
def test_docs_controllers_md_holds_the_registrys_gain_tables():
    text = (DOCS / "controllers.md").read_text()
    start, end = "<!-- gains tables: start -->", "<!-- gains tables: end -->"
    assert start in text and end in text
    inside = text.split(start, 1)[1].split(end, 1)[0]
    assert inside.strip() == gains_tables().strip(), (
        "regenerate the tables from dobac_pin.control.registry.gains_tables()"
    )

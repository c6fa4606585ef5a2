"""dobac_pin.control.config and dobac_pin.presets: validation and the paper's numbers
(the law's LawConfig, DOBAC's DobacGains; every controller's gains: tests/test_gains.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError, DobacGains, LawConfig, RbfConfig

LAW_POSITIVE = ("k1", "k2", "dt")
POSITIVE = (
    "observer_bandwidth",
    "beta",
    "gamma",
    "critic_scale",
    "min_angle_scale",
    "min_rate_scale",
)
NON_NEGATIVE = ("kc1", "kc2", "ka1", "ka2", "ka3", "actor_margin")
NON_FINITE = (math.nan, math.inf, -math.inf)


@pytest.mark.parametrize("value", [*NON_FINITE, 0.0, -1.0, "10", None, True])
@pytest.mark.parametrize("name", POSITIVE)
def test_positive_gains_reject_bad_values(name, value):
    with pytest.raises(ConfigError) as info:
        DobacGains(**{name: value})
    assert info.value.field == name


@pytest.mark.parametrize("value", [*NON_FINITE, 0.0, -1.0, "10", None, True])
@pytest.mark.parametrize("name", LAW_POSITIVE)
def test_the_laws_settings_reject_bad_values(name, value):
    with pytest.raises(ConfigError) as info:
        LawConfig(**{name: value})
    assert info.value.field == name


@pytest.mark.parametrize("value", [0, 1, "yes", None])
def test_torque_limits_is_a_boolean(value):
    with pytest.raises(ConfigError, match="true or false"):
        LawConfig(torque_limits=value)


@pytest.mark.parametrize("value", [*NON_FINITE, -1e-9, "1"])
@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_rates_reject_bad_values(name, value):
    with pytest.raises(ConfigError) as info:
        DobacGains(**{name: value})
    assert info.value.field == name


@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_rates_may_be_zero(name):
    assert getattr(DobacGains(**{name: 0.0}), name) == 0.0


@pytest.mark.parametrize(
    "name, value",
    [
        ("Q", (50.0, -1.0)),
        ("Q", (math.nan,)),
        ("Q", ()),
        ("R", (0.0,)),
        ("R", (0.1, -0.1)),
        ("R", (math.inf,)),
        ("K_V", (math.nan,)),
        ("K_V", ()),
        ("K_V", ("a",)),
    ],
)
def test_vector_fields_reject_bad_values(name, value):
    with pytest.raises(ConfigError) as info:
        DobacGains(**{name: value})
    assert info.value.field == name


def test_vector_fields_accept_scalars_and_arrays():
    c = DobacGains(Q=7.0, R=np.array([0.5, 0.25]), K_V=-1e-3)
    assert c.Q == (7.0,) and c.R == (0.5, 0.25) and c.K_V == (-1e-3,)
    assert DobacGains(Q=(0.0, 1.0)).Q == (0.0, 1.0)  # a zero error weight is allowed


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_nodes": 0},
        {"n_nodes": 2.5},
        {"n_nodes": True},
        {"width": 0.0},
        {"width": math.nan},
        {"layout": "grid"},
    ],
)
def test_rbf_config_validation(kwargs):
    with pytest.raises(ConfigError):
        RbfConfig(**kwargs)


def test_rbf_fields_must_be_rbf_configs():
    with pytest.raises(ConfigError, match="actor_rbf"):
        DobacGains(actor_rbf={"n_nodes": 10})


def test_replace_validates_again():
    c = DobacGains.paper_simulation()
    assert c.replace(ka3=50.0).ka3 == 50.0 and c.ka3 == 5.0
    with pytest.raises(ConfigError):
        c.replace(ka3=-5.0)
    law = LawConfig.paper_simulation()
    assert law.replace(k1=5.0).k1 == 5.0 and law.k1 == 30.0
    with pytest.raises(ConfigError):
        law.replace(k1=-5.0)


def test_config_is_frozen():
    with pytest.raises(AttributeError):
        LawConfig().k1 = 3.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        DobacGains().ka3 = 3.0  # type: ignore[misc]


@pytest.mark.parametrize("field", ["Q", "R", "K_V"])
@pytest.mark.parametrize("controller", ["controller1", "controller2"])
def test_wrong_length_per_joint_vectors_raise_when_built(field, controller):
    study = dp.paper_simulation()
    arm = study.load_arm()
    gains = study.gains[controller].replace(**{field: (1.0, 2.0, 3.0)})  # nv = 2
    with pytest.raises(ConfigError, match="one per joint") as info:
        dp.make_controller(controller, arm, study.law, study.reference, 1.0, gains=gains)
    assert info.value.field == field


def test_single_entry_vectors_broadcast_when_built():
    study = dp.paper_simulation()
    gains = study.gains["controller1"].replace(Q=(7.0,), R=(0.2,))
    ctl = dp.make_controller(
        "controller1", study.load_arm(), study.law, study.reference, 1.0, gains=gains
    )
    np.testing.assert_array_equal(ctl.critic.Q, [7.0, 7.0])
    np.testing.assert_array_equal(ctl.critic.R, [0.2, 0.2])


def test_paper_simulation_gains():
    law, c = LawConfig.paper_simulation(), DobacGains.paper_simulation()
    assert (law.k1, law.k2, c.observer_bandwidth, c.beta) == (30.0, 10.0, 20.0, 100.0)
    assert (c.kc1, c.kc2, c.ka1, c.ka2, c.ka3, c.gamma) == (2.0, 0.1, 20.0, 1.0, 5.0, 0.1)
    assert c.Q == (50.0, 200.0) and c.R == (0.1, 0.1)
    assert c.actor_rbf.n_nodes == 10 and c.critic_rbf.n_nodes == 10
    assert c == DobacGains() and law == LawConfig()  # the class defaults are Sec. 4.1


def test_paper_payload_gains():
    law, c = LawConfig.paper_payload(), DobacGains.paper_payload()
    assert (law.k1, law.k2, c.observer_bandwidth, c.beta) == (150.0, 50.0, 10.0, 50.0)
    assert (c.kc1, c.kc2, c.ka1, c.ka2, c.ka3, c.gamma) == (2.0, 0.5, 20.0, 2.0, 5.0, 0.1)
    assert c.Q == (50.0,) and c.R == (1.0,)
    assert law.dt == 5e-4  # Ts = 0.5 ms


@pytest.mark.parametrize("study", [dp.paper_simulation, dp.paper_payload])
def test_the_studies_give_dobacs_controllers_the_papers_gains_each_its_own(study):
    s = study()
    preset = getattr(DobacGains, s.study)()
    assert s.law == getattr(LawConfig, s.study)()
    for name in ("controller1", "controller2", "dobac_model"):
        assert s.gains[name] == preset
    assert s.gains["controller1"] is not s.gains["controller2"]
    assert s.gains["dob"].observer_bandwidth == preset.observer_bandwidth


def test_paper_simulation_study():
    s = dp.paper_simulation()
    assert s.arm.robot == "two_link_planar" and s.study == "paper_simulation"
    assert s.plant.friction.viscous == (5.3, 1.1)
    assert s.plant.disturbance.amplitude == (3.0, 0.2) and s.plant.disturbance.omega == (1.0,)
    assert s.reference.amplitude == (0.6, 0.8) and s.reference.omega == (3.14,)
    assert s.window == 20.0
    assert s.paper["Mz"]["controller1"] == [0.0009, 0.0058]
    assert s.paper["Mz"]["controller2"] == [0.0021, 0.0103]


@pytest.mark.parametrize("mp", [0.0, 0.5, 1.0])
def test_paper_payload_study(mp):
    s = dp.paper_payload(mp)
    assert s.arm.robot == "single_link" and s.study == "paper_payload"
    masses = [p.mass for p in s.plant.payloads]
    assert masses == ([mp] if mp > 0 else [])
    assert all(p.frame == "tip" for p in s.plant.payloads)
    amp = math.radians(10.0)
    assert s.reference.amplitude == (amp,) and s.reference.bias == (amp,)
    assert s.reference.phase == (-math.pi / 2,) and s.reference.omega == (3.14,)
    assert s.paper["Mz_growth"]["controller1"] == {"0.5": 0.016, "1.0": 0.055}

"""dobac_pin.studies: run specifications, the paper's study chosen by what the user asked
for, and a TOML file of controller, plant, reference and simulation settings overriding
them, every key checked."""

from __future__ import annotations

import dataclasses
import textwrap

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError
from dobac_pin.model import load_arm
from dobac_pin.reference import MinimumJerk, RampedSine, SampledReference
from dobac_pin.studies import (
    ArmSource,
    ReferenceSpec,
    RunSpec,
    apply_toml,
    defaults_for,
    load_toml,
    spec_for,
)
from dobac_pin.studies.toml import override

FULL_TOML = """
# every section at once
[simulation]
duration = 3.0
window = 1.5
controllers = ["dobac", "pd"]
max_velocity = 50.0

[law]
k1 = 40.0
k2 = 12.5

[gains.dobac]
Q = [10.0, 20.0]

[gains.dobac.actor_rbf]
n_nodes = 7
width = 0.8
layout = "random"
seed = 3

[gains.dobac.critic_rbf]
n_nodes = 5

[plant]
integrator = "euler"
substeps = 2
torque_limits = false

[plant.friction]
viscous = [1.0, 0.5]
coulomb = 0.2

[plant.disturbance]
amplitude = [0.3, 0.1]
omega = 2.0

[[plant.payloads]]
mass = 0.5
frame = "tool"

[[plant.payloads]]
mass = 0.25
frame = "link1"
offset = [0.1, 0.0, 0.0]
inertia = [0.001, 0.001, 0.001, 0.0, 0.0, 0.0]

[reference]
kind = "minjerk"
segment_time = 1.5
amplitude = 0.2
"""


def write(tmp_path, text: str, name: str = "run.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def arm() -> dp.Arm:
    return load_arm("two_link_planar")


@pytest.fixture
def base(arm) -> RunSpec:
    return spec_for(ArmSource("two_link_planar"), arm)


@pytest.fixture
def full(tmp_path, base) -> RunSpec:
    return apply_toml(base, load_toml(write(tmp_path, FULL_TOML)))


# --- Overrides -----------------------------------------------------------------------------


def test_load_toml_returns_the_document(tmp_path):
    data = load_toml(write(tmp_path, FULL_TOML))
    assert set(data) == {"simulation", "law", "gains", "plant", "reference"}
    assert data["gains"]["dobac"]["actor_rbf"]["n_nodes"] == 7
    assert len(data["plant"]["payloads"]) == 2


def test_controller_gains(full, base):
    assert full.law.k1 == 40.0
    assert full.law.k2 == 12.5
    dobac, was = full.gains["controller1"], base.gains["controller1"]
    assert dobac.Q == (10.0, 20.0)  # TOML arrays become tuples
    # Untouched fields keep the preset's values, and the other controllers' gains theirs.
    assert dobac.observer_bandwidth == was.observer_bandwidth
    assert dobac.R == was.R
    assert full.law.dt == base.law.dt
    assert full.gains["controller2"] == base.gains["controller2"]


def test_nested_rbf_tables(full, base):
    dobac = full.gains["controller1"]
    assert dobac.actor_rbf == dp.RbfConfig(n_nodes=7, width=0.8, layout="random", seed=3)
    critic = dobac.critic_rbf
    assert critic.n_nodes == 5
    assert (critic.width, critic.layout) == (
        base.gains["controller1"].critic_rbf.width,
        base.gains["controller1"].critic_rbf.layout,
    )


def test_plant_fields_friction_and_disturbance(full):
    plant = full.plant
    assert (plant.integrator, plant.substeps, plant.torque_limits) == ("euler", 2, False)
    assert plant.friction.viscous == (1.0, 0.5)
    assert plant.friction.coulomb == (0.2,)
    assert plant.disturbance.amplitude == (0.3, 0.1)
    assert plant.disturbance.omega == (2.0,)


def test_payloads_array_of_tables(full, arm):
    first, second = full.plant.payloads
    assert first == dp.Payload(0.5, "tool")
    assert second.mass == 0.25 and second.frame == "link1"
    assert second.offset == (0.1, 0.0, 0.0)
    assert second.inertia == (0.001, 0.001, 0.001, 0.0, 0.0, 0.0)
    # The plant carries them: its mass matrix grows, the controller's nominal one does not.
    plant = dp.Plant(arm, full.plant)
    q = np.array([0.3, -0.7])
    assert np.all(np.diag(plant.mass_matrix(q)) > np.diag(arm.mass_matrix(q)))


def test_reference_kind_and_parameters(full, arm):
    assert full.reference == ReferenceSpec("minjerk", {"segment_time": 1.5, "amplitude": 0.2})
    ref = full.build_reference(arm)
    assert isinstance(ref, MinimumJerk)
    assert ref.segment_time == 1.5
    assert np.abs(np.asarray(ref.waypoints)).max() <= 0.2 + 1e-12


def test_simulation_section(full):
    assert full.duration == 3.0
    assert full.window == 1.5 and full.metric_window == 1.5
    assert full.controllers == ("dobac", "pd")
    assert full.max_velocity == 50.0


def test_toml_equals_the_python_api(tmp_path, base):
    """The TOML file and the dataclasses are one interface."""
    text = """
    [law]
    k1 = 40.0
    [gains.dobac.actor_rbf]
    width = 0.5
    [plant.friction]
    viscous = [1.0, 0.5]
    [simulation]
    duration = 4.0
    window = 2.0
    """
    from_file = apply_toml(base, load_toml(write(tmp_path, text)))
    cfg = base.gains["controller1"]
    by_hand = base.replace(
        law=base.law.replace(k1=40.0),
        gains={
            **base.gains,
            "controller1": cfg.replace(
                actor_rbf=dp.RbfConfig(cfg.actor_rbf.n_nodes, 0.5, cfg.actor_rbf.layout)
            ),
        },
        plant=base.plant.__class__(
            **{
                **base.plant.__dict__,
                "friction": dp.Friction(
                    (1.0, 0.5), base.plant.friction.coulomb, base.plant.friction.smoothing
                ),
            }
        ),
        duration=4.0,
        window=2.0,
    )
    assert from_file == by_hand


def test_empty_toml_changes_nothing(tmp_path, base):
    assert apply_toml(base, load_toml(write(tmp_path, "# nothing\n"))) == base


def test_override_replaces_only_named_fields(base):
    law = override(base.law, {"k1": 41.0}, "law")
    assert law == base.law.replace(k1=41.0)
    assert base.law.k1 != 41.0  # the original is left alone (frozen)
    plant = override(base.plant, {"friction": {"coulomb": 0.3}}, "plant")
    assert plant.friction == dataclasses.replace(base.plant.friction, coulomb=(0.3,))
    assert plant.disturbance == base.plant.disturbance


def test_disturbance_table_on_a_plant_without_one(arm):
    plant = dp.PlantConfig()
    assert plant.disturbance is None
    new = override(plant, {"disturbance": {"amplitude": 1.0}}, "plant")
    assert new.disturbance == dp.SinusoidalDisturbance(amplitude=(1.0,))


@pytest.mark.parametrize(
    "text, kind, cls",
    [
        ('[reference]\nkind = "sine"\namplitude = 0.1\nomega = 2.0\n', "sine", RampedSine),
        ("[reference]\namplitude = 0.1\n", "sine", RampedSine),  # kind defaults to sine
        (
            '[reference]\nkind = "minjerk"\nwaypoints = [[0, 0], [0.2, -0.1]]\n',
            "minjerk",
            MinimumJerk,
        ),
    ],
    ids=["sine", "default_kind", "minjerk_waypoints"],
)
def test_reference_kinds(tmp_path, arm, text, kind, cls):
    settings = apply_toml(defaults_for(arm), load_toml(write(tmp_path, text)))
    assert settings.reference.kind == kind
    assert isinstance(settings.build_reference(arm), cls)


def test_a_partial_reference_table_over_a_study_is_refused(tmp_path, base):
    """The study's reference is fixed (the paper's amplitudes): a [reference] table without
    its kind would replace it with the library's sine, keeping nothing of it."""
    with pytest.raises(ConfigError, match="replaces the study's own reference"):
        apply_toml(base, load_toml(write(tmp_path, "[reference]\nomega = 2.0\n")))
    spec = apply_toml(base, load_toml(write(tmp_path, "[reference]\nkind = 'sine'\nomega = 2.0\n")))
    assert spec.reference == ReferenceSpec("sine", {"omega": 2.0})


def test_one_rule_for_a_new_duration(base):
    """A fixed window (the paper's last 20 s) is kept where it fits in the second half of
    the new run, else becomes the second half; a second-half window stays one."""
    assert base.with_duration(100.0).metric_window == 20.0
    assert base.with_duration(10.0).metric_window == 5.0
    assert base.with_duration(10.0, window=2.0).metric_window == 2.0
    derived = defaults_for(load_arm("ur5"))
    assert derived.window is None and derived.with_duration(8.0).metric_window == 4.0


def test_csv_reference_from_toml(tmp_path, base, arm):
    csv = tmp_path / "ref.csv"
    csv.write_text("t, q1, q2\n0, 0.0, 0.0\n1, 0.2, -0.1\n2, 0.0, 0.0\n")
    text = f'[reference]\nkind = "csv"\nfile = "{csv}"\n'
    settings = apply_toml(base, load_toml(write(tmp_path, text)))
    ref = settings.build_reference(arm)
    assert isinstance(ref, SampledReference)
    home = arm.angles(arm.q_home)
    np.testing.assert_allclose(ref.sample(1.0).s, np.array([0.2, -0.1]) - home, atol=1e-12)


def test_csv_reference_with_wrong_joint_count(tmp_path, base, arm):
    csv = tmp_path / "ref.csv"
    csv.write_text("0, 0, 0, 0\n1, 1, 1, 1\n")
    text = f'[reference]\nkind = "csv"\nfile = "{csv}"\n'
    settings = apply_toml(base, load_toml(write(tmp_path, text)))
    with pytest.raises(ConfigError, match="3 joint columns"):
        settings.build_reference(arm)


# --- defaults_for --------------------------------------------------------------------------


def test_the_paper_arm_asked_for_by_name_gets_the_study(arm):
    settings = spec_for(ArmSource("two_link_planar"), arm)
    study = dp.paper_simulation()
    assert settings == study and settings.study == "paper_simulation"
    assert settings.plant.torque_limits
    single = load_arm("single_link")
    assert spec_for(ArmSource("single_link"), single) == dp.paper_payload()
    assert spec_for(ArmSource("two_link_planar"), arm, study="paper_simulation") == study


def test_the_study_is_chosen_by_what_was_asked_never_by_the_arms_name(arm, tmp_path):
    """A user's URDF named two_link_planar, or the paper arm with a joint locked, is not
    the paper's study: it gets defaults derived from its model."""
    copy = tmp_path / "two_link_planar.urdf"
    copy.write_text(dp.builtin_urdf("two_link_planar").read_text())
    by_path = load_arm(copy)
    assert by_path.name == "two_link_planar"
    spec = spec_for(ArmSource(str(copy)), by_path)
    assert spec.study is None and spec.arm == ArmSource(str(copy))
    locked = load_arm("two_link_planar", lock=["joint1"])
    spec = spec_for(ArmSource("two_link_planar", lock=("joint1",)), locked)
    assert spec.study is None and spec.build_reference(locked).nv == 1
    with pytest.raises(ConfigError, match="no joint locked"):
        spec_for(ArmSource("two_link_planar", lock=("joint1",)), locked, study="paper_simulation")
    with pytest.raises(ConfigError, match="must be one of"):
        spec_for(ArmSource("two_link_planar"), arm, study="paper_simulations")


def test_defaults_for_another_arm_derive_from_the_model():
    arm = load_arm("double_pendulum_continuous")
    settings = defaults_for(arm)
    assert settings.study is None
    assert len(settings.gains["controller1"].R) == arm.nv
    assert settings.build_reference(arm).nv == arm.nv
    assert settings.metric_window == settings.duration / 2


# --- Unknown keys, at every level ----------------------------------------------------------

UNKNOWN = {
    "top": ("[simulations]\nduration = 1.0\n", "config.simulations"),
    "simulation": ("[simulation]\nduraton = 1.0\n", "simulation.duraton"),
    "law": ("[law]\nk3 = 1.0\n", "law.k3"),
    "gains.dobac": ("[gains.dobac]\nk3 = 1.0\n", "gains.dobac.k3"),
    "gains.adrc": ("[gains.adrc]\nbandwith = 300\n", "gains.adrc.bandwith"),
    "gains.dobac.actor_rbf": (
        "[gains.dobac.actor_rbf]\nnodes = 3\n",
        "gains.dobac.actor_rbf.nodes",
    ),
    "gains.ac.critic_rbf": (
        "[gains.ac.critic_rbf]\nwidht = 3\n",
        "gains.ac.critic_rbf.widht",
    ),
    "plant": ("[plant]\nintegrater = 'rk4'\n", "plant.integrater"),
    "plant.friction": ("[plant.friction]\nstiction = 1.0\n", "plant.friction.stiction"),
    "plant.disturbance": ("[plant.disturbance]\nbias = 1.0\n", "plant.disturbance.bias"),
    "plant.payloads": (
        "[[plant.payloads]]\nmass = 1.0\nframe = 'tool'\nlink = 'x'\n",
        "plant.payloads.link",
    ),
    "reference.sine": (
        "[reference]\nkind = 'sine'\nsegment_time = 1.0\n",
        "reference.segment_time",
    ),
    "reference.minjerk": ("[reference]\nkind = 'minjerk'\nomega = 1.0\n", "reference.omega"),
    "reference.csv": ("[reference]\nkind = 'csv'\npath = 'a.csv'\n", "reference.path"),
}


@pytest.mark.parametrize("level", UNKNOWN)
def test_unknown_key_raises_naming_it(tmp_path, base, level):
    text, field = UNKNOWN[level]
    with pytest.raises(ConfigError) as info:
        apply_toml(base, load_toml(write(tmp_path, text)))
    err = info.value
    assert err.field == field
    assert field in str(err)
    kind = "unknown gain" if field.startswith("gains.") else "unknown key"
    assert kind in str(err) and "valid:" in str(err)


def test_unknown_key_lists_the_valid_ones(tmp_path, base):
    with pytest.raises(ConfigError) as info:
        apply_toml(base, load_toml(write(tmp_path, "[law]\nk3 = 1.0\n")))
    for name in ("k1", "k2", "dt", "torque_limits"):
        assert name in str(info.value)
    with pytest.raises(dp.GainNotFound) as info:
        apply_toml(base, load_toml(write(tmp_path, "[gains.dobac]\nka4 = 1.0\n")))
    assert "did you mean 'gains.dobac.ka" in str(info.value)  # ka1, ka2, ka3
    for name in ("gains.dobac.ka1", "gains.dobac.beta", "gains.dobac.actor_rbf.n_nodes"):
        assert name in info.value.valid


def test_unknown_reference_kind(tmp_path, base):
    with pytest.raises(ConfigError, match="reference.kind") as info:
        apply_toml(base, load_toml(write(tmp_path, "[reference]\nkind = 'spline'\n")))
    assert "sine" in str(info.value) and "minjerk" in str(info.value)


# --- Invalid files and values --------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    ["x = [\n", "[controller\nk1 = 1\n", "k1 = = 1\n", "[a]\nx = 1\n[a]\nx = 2\n", "x = 'open\n"],
    ids=["open_array", "open_table", "double_equals", "duplicate_table", "open_string"],
)
def test_invalid_toml_raises(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match="not valid TOML") as info:
        load_toml(path)
    assert str(path) in str(info.value)


def test_binary_file_raises(tmp_path):
    path = tmp_path / "run.toml"
    path.write_bytes(b"\xff\xfe\x00k1 = 1")
    with pytest.raises(ConfigError):
        load_toml(path)


def test_missing_file_raises(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_toml(tmp_path / "none.toml")


def test_folder_instead_of_file_raises(tmp_path):
    with pytest.raises(ConfigError):
        load_toml(tmp_path)


BAD_VALUES = {
    "negative_gain": "[law]\nk1 = -1.0\n",
    "gain_as_text": "[law]\nk1 = 'fast'\n",
    "rbf_not_table": "[gains.dobac]\nactor_rbf = 3\n",
    "rbf_nodes_float": "[gains.dobac.actor_rbf]\nn_nodes = 2.5\n",
    "rbf_layout": "[gains.dobac.actor_rbf]\nlayout = 'hexagonal'\n",
    "controller_not_table": "controller = 3\n",
    "plant_not_table": "plant = 'x'\n",
    "integrator": "[plant]\nintegrator = 'rk45'\n",
    "substeps_zero": "[plant]\nsubsteps = 0\n",
    "negative_friction": "[plant.friction]\nviscous = -1.0\n",
    "payloads_not_array": "[plant.payloads]\nmass = 1.0\n",
    "payload_without_frame": "[[plant.payloads]]\nmass = 1.0\n",
    "payload_negative_mass": "[[plant.payloads]]\nmass = -1.0\nframe = 'tool'\n",
    "payload_short_offset": "[[plant.payloads]]\nmass = 1.0\nframe = 'tool'\noffset = [0, 0]\n",
    "zero_duration": "[simulation]\nduration = 0\n",
    "duration_as_text": "[simulation]\nduration = 'long'\n",
    "negative_window": "[simulation]\nwindow = -1\n",
    "window_longer_than_run": "[simulation]\nduration = 1.0\nwindow = 2.0\n",
    "minjerk_ragged_waypoints": "[reference]\nkind = 'minjerk'\nwaypoints = [[0, 0], [1]]\n",
}


@pytest.mark.parametrize("name", BAD_VALUES)
def test_bad_value_raises_config_error(tmp_path, base, arm, name):
    with pytest.raises(ConfigError):
        settings = apply_toml(base, load_toml(write(tmp_path, BAD_VALUES[name])))
        settings.build_reference(arm)


# Bad values that once escaped as a TypeError/ValueError/KeyError instead of ConfigError
# (so `dobac-pin simulate --config` printed a traceback).
ESCAPING = {
    "window_as_text": "[simulation]\nwindow = 'x'\n",
    "max_velocity_as_text": "[simulation]\nmax_velocity = 'fast'\n",
    "duration_as_bool": "[simulation]\nduration = true\nwindow = 0.5\n",
    "simulation_not_table": "simulation = 3\n",
    "reference_not_table": "reference = 3\n",
    "csv_without_file": "[reference]\nkind = 'csv'\n",
    "csv_file_as_number": "[reference]\nkind = 'csv'\nfile = 3\n",
    "sine_amplitude_as_text": "[reference]\nkind = 'sine'\namplitude = 'big'\n",
    "minjerk_waypoints_as_number": "[reference]\nkind = 'minjerk'\nwaypoints = 3\n",
}


@pytest.mark.parametrize("name", ESCAPING)
def test_bad_value_type_raises_config_error(tmp_path, base, arm, name):
    with pytest.raises(ConfigError):
        settings = apply_toml(base, load_toml(write(tmp_path, ESCAPING[name])))
        settings.build_reference(arm)


def test_controllers_as_one_string(tmp_path, base):
    """Either refused or read as one name; not split into 'd', 'o', 'b', ..."""
    try:
        text = "[simulation]\ncontrollers = 'dobac'\n"
        settings = apply_toml(base, load_toml(write(tmp_path, text)))
    except ConfigError:
        return
    assert settings.controllers == ("dobac",)


def test_duration_alone_resets_the_window(tmp_path, base):
    """As on the command line, a new duration without a window means its second half."""
    settings = apply_toml(base, load_toml(write(tmp_path, "[simulation]\nduration = 4.0\n")))
    assert settings.metric_window == 2.0


def test_run_settings_validation(base):
    with pytest.raises(ConfigError, match="duration"):
        base.replace(duration=-1.0)
    with pytest.raises(ConfigError, match="window"):
        base.replace(duration=2.0, window=3.0)
    with pytest.raises(ConfigError, match="shorter than dt"):
        base.replace(duration=1e-5, window=None)
    assert base.replace(duration=2.0, window=None).metric_window == 1.0


def test_a_file_dt_is_held_to_the_duration_the_flags_give(tmp_path, base):
    """The command line's duration wins over the file's and is applied with the file's
    `[law] dt` in one check: dt = 3 ms divides 0.3 s (100 ticks) though not the study's
    default 40 s, so it is accepted; against a duration it does not divide it is refused."""
    data = load_toml(write(tmp_path, "[law]\ndt = 0.003\n"))
    with pytest.raises(ConfigError, match="dt|duration"):
        apply_toml(base, data)
    spec = apply_toml(base, data, duration=0.3)
    assert (spec.duration, spec.law.dt) == (0.3, 0.003)
    both = load_toml(write(tmp_path, "[law]\ndt = 0.003\n[simulation]\nduration = 7.0\n"))
    assert apply_toml(base, both, duration=0.3, window=0.1).metric_window == 0.1
    with pytest.raises(ConfigError, match="dt|duration"):
        apply_toml(base, data, duration=0.301)

"""The nominal model's error (dobac_pin/model/perturb.py), as facts: every body's mass,
centre of mass and rotational inertia within ``relative`` of the true arm's, a physically
valid body, the draw fixed by the seed, the rest of the arm kept, the plant and the
oracle's truth unchanged, and the settings refused, read from TOML and the command line."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from records import timeless

import dobac_pin as dp
from dobac_pin.cli import build_parser
from dobac_pin.cli.options import prepare_run
from dobac_pin.exceptions import ConfigError
from dobac_pin.model.perturb import NominalError, nominal_arm
from dobac_pin.studies.runner import build_run, run_batch
from dobac_pin.studies.sweep import run_point, run_points
from dobac_pin.studies.toml import apply_toml


@pytest.fixture(scope="module", params=["two_link_planar", "ur5"])
def arm(request) -> dp.Arm:
    return dp.load_arm(request.param)


def bodies(model: pin.Model):
    """Each joint's body: (mass, centre of mass, rotational inertia about it)."""
    return [(b.mass, b.lever.copy(), b.inertia.copy()) for b in list(model.inertias)[1:]]


@pytest.mark.parametrize("relative", [0.05, 0.2, 0.9])
def test_every_body_is_off_by_at_most_relative(arm, relative):
    nominal = nominal_arm(arm, NominalError(relative, seed=3))
    worst = 0.0
    for (m, c, J), (m2, c2, J2) in zip(bodies(arm.model), bodies(nominal.model), strict=True):
        assert abs(m2 / m - 1) <= relative
        for x, x2 in zip(c, c2, strict=True):
            assert abs(x2 - x) <= relative * abs(x) + 1e-15
        # one factor for the whole rotational inertia: a valid body, scaled
        ratio = np.trace(J2) / np.trace(J)
        assert abs(ratio - 1) <= relative
        np.testing.assert_allclose(J2, ratio * J, rtol=1e-12, atol=1e-15)
        assert np.linalg.eigvalsh(J2).min() >= 0 and m2 > 0
        worst = max(worst, abs(m2 / m - 1), abs(ratio - 1))
    assert worst > relative / 4  # the draw spans the range (5 factors a body, uniform)


def test_the_mass_matrix_differs_and_the_true_arm_is_untouched(arm):
    before = bodies(arm.model)
    nominal = nominal_arm(arm, NominalError(0.2))
    q = arm.q_home
    assert not np.allclose(nominal.mass_matrix(q), arm.mass_matrix(q), rtol=1e-3)
    for model in (arm.model, dp.Plant(arm).model):
        for (m, c, J), (m0, c0, J0) in zip(bodies(model), before, strict=True):
            assert m == m0 and np.array_equal(c, c0) and np.array_equal(J, J0)


def test_the_copy_keeps_everything_but_the_inertias(arm):
    nominal = nominal_arm(arm, NominalError(0.3, seed=1))
    assert nominal is not arm and nominal.model is not arm.model and nominal.data is not arm.data
    for name in (
        "name",
        "tool_frame",
        "urdf",
        "visual_model",
        "package_dirs",
        "joint_names",
        "nq",
        "nv",
        "vector_space",
    ):
        assert getattr(nominal, name) == getattr(arm, name), name
    assert np.array_equal(nominal.q_home, arm.q_home) and nominal.q_home is not arm.q_home
    for a, b in zip(nominal.position_limits(), arm.position_limits(), strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(nominal.effort_limits(), arm.effort_limits())
    assert [f.name for f in nominal.model.frames] == [f.name for f in arm.model.frames]
    assert nominal.frame_id(arm.tool_frame) == arm.frame_id(arm.tool_frame)
    # the kinematics are the URDF's: the same tool placement at any configuration
    q = pin.randomConfiguration(arm.model, *_finite_limits(arm))
    for m in (arm, nominal):
        pin.framesForwardKinematics(m.model, m.data, q)
    fid = arm.frame_id(arm.tool_frame)
    assert np.allclose(nominal.data.oMf[fid].homogeneous, arm.data.oMf[fid].homogeneous)


def _finite_limits(arm):
    lo, hi = arm.model.lowerPositionLimit.copy(), arm.model.upperPositionLimit.copy()
    return np.maximum(lo, -np.pi), np.minimum(hi, np.pi)


def test_the_seed_fixes_the_draw(two_link):
    a = bodies(nominal_arm(two_link, NominalError(0.2, seed=5)).model)
    b = bodies(nominal_arm(two_link, NominalError(0.2, seed=5)).model)
    c = bodies(nominal_arm(two_link, NominalError(0.2, seed=6)).model)
    assert all(x[0] == y[0] and np.array_equal(x[2], y[2]) for x, y in zip(a, b, strict=True))
    assert any(x[0] != y[0] for x, y in zip(a, c, strict=True))
    factors = NominalError(0.2, seed=5).factors(two_link.model)
    rng = np.random.default_rng(5)  # PCG64 of the seed, uniform in [-0.2, 0.2]
    np.testing.assert_array_equal(factors, rng.uniform(-0.2, 0.2, size=(2, 5)))


def test_no_error_is_the_urdf_bit_for_bit(two_link):
    """relative = 0: every factor is exactly 1, the same numbers as no model error."""
    spec = dp.paper_simulation().with_duration(0.5).replace(controllers=("dobac", "pd"))
    plain = dp.run(spec, workers=1).results
    zero = dp.run(spec.replace(model_error=NominalError(0.0)), workers=1).results
    for name in ("dobac", "pd"):
        for field in dp.sim.ARRAYS:
            assert np.array_equal(getattr(plain[name], field), getattr(zero[name], field))
    assert zero["pd"].meta["model_error"] == {"relative": 0.0, "seed": 0}
    assert "model_error" not in plain["pd"].meta


@pytest.fixture(scope="module")
def paper_with_error():
    """The paper's study (2 s) with and without a 30 % model error: {error?: outcome}."""
    spec = dp.paper_simulation().with_duration(2.0).replace(controllers=("pd", "oracle", "dobac"))
    wrong = spec.replace(model_error=NominalError(0.3, seed=2))
    return {False: dp.run(spec, workers=1), True: dp.run(wrong, workers=1)}


def test_the_controller_uses_the_nominal_arm_and_the_plant_the_true_one(two_link):
    spec = dp.paper_simulation().replace(model_error=NominalError(0.3, seed=2))
    plant, controller, _ = build_run(spec, "oracle", two_link)
    assert plant.arm is two_link and controller.arm is not two_link
    assert controller.truth is plant  # the oracle reads the true plant
    q = two_link.q_home
    np.testing.assert_array_equal(plant.mass_matrix(q), two_link.mass_matrix(q))
    expected = nominal_arm(two_link, spec.model_error).mass_matrix(q)
    np.testing.assert_array_equal(controller.arm.mass_matrix(q), expected)


def test_the_oracle_still_tracks_with_a_model_error(paper_with_error):
    """Its truth is the plant's: u = M_nom (w - f_hat) = M_true w + h_true + F + tau_d."""
    exact, wrong = paper_with_error[False], paper_with_error[True]
    mz = np.max(wrong.records["oracle"]["Mz"])
    assert mz < 1e-4 and mz < 0.01 * np.max(wrong.records["pd"]["Mz"])
    np.testing.assert_allclose(mz, np.max(exact.records["oracle"]["Mz"]), rtol=0.5)
    # The logged truth is f + d with the nominal M: the oracle's estimate is it.
    result = wrong.results["oracle"]
    np.testing.assert_allclose(result.lumped_hat, result.lumped_true, atol=1e-6)


def test_the_other_controllers_see_the_error(paper_with_error):
    exact, wrong = paper_with_error[False], paper_with_error[True]
    for name in ("pd", "dobac"):
        assert exact.records[name]["Mz"] != wrong.records[name]["Mz"]
    # the lumped truth (v' - M_nom^-1 tau) now holds the inertial error too
    assert not np.allclose(exact.results["pd"].lumped_true, wrong.results["pd"].lumped_true)


def test_batches_refuse_a_model_error_and_sweeps_run_it_point_by_point(two_link):
    spec = dp.paper_simulation().with_duration(0.2).replace(model_error=NominalError(0.2))
    with pytest.raises(ConfigError, match="model error"):
        run_batch([spec, spec], "pd", two_link)
    plant, _, reference = build_run(spec, "pd", two_link)
    controllers = [build_run(spec, "pd", two_link)[1] for _ in range(2)]
    with pytest.raises(ConfigError, match="same arm|nominal copy"):
        dp.simulate_batch([plant, plant], controllers, reference, 0.2)
    points = [{"controller": "pd", "payload": 0.0}, {"controller": "pd", "payload": 1.0}]
    assert [timeless(r) for r in run_points(spec, None, points)] == [
        timeless(run_point(spec, None, p)) for p in points
    ]


BAD = [
    ("relative", -0.1),
    ("relative", 0.95),
    ("relative", math.nan),
    ("relative", "0.2"),
    ("relative", True),
    ("seed", -1),
    ("seed", 1.5),
    ("seed", True),
]


@pytest.mark.parametrize("field, value", BAD, ids=[f"{f}={v!r}" for f, v in BAD])
def test_a_bad_model_error_is_refused(field, value):
    with pytest.raises(ConfigError) as err:
        NominalError(**{field: value})
    assert err.value.field == field


def test_a_run_spec_takes_only_a_nominal_error():
    with pytest.raises(ConfigError, match="NominalError"):
        dp.paper_simulation().replace(model_error=0.2)
    with pytest.raises(ConfigError, match="NominalError"):
        nominal_arm(dp.load_arm("two_link_planar"), {"relative": 0.2})


def test_toml_model_error_table():
    spec = dp.paper_simulation()
    assert apply_toml(
        spec, {"model_error": {"relative": 0.1, "seed": 4}}
    ).model_error == NominalError(0.1, 4)
    assert apply_toml(spec, {"model_error": {}}).model_error == NominalError()
    bad = (
        ({"relative": 2.0}, "model_error.relative"),
        ({"seed": 1.5}, "model_error.seed"),
        ({"sigma": 1}, "sigma"),
    )
    for table, fragment in bad:
        with pytest.raises(ConfigError, match=fragment):
            apply_toml(spec, {"model_error": table})


SIMULATE = ["simulate", "--robot", "two_link_planar", "--quiet"]


@pytest.mark.parametrize(
    "flags, expected",
    [
        ([], None),
        (["--model-error", "0.1"], NominalError(0.1)),
        (["--model-error-seed", "7"], NominalError(0.2, 7)),
        (["--model-error", "0.05", "--model-error-seed", "2"], NominalError(0.05, 2)),
    ],
)
def test_the_command_line_sets_the_model_error(flags, expected):
    _, spec, _ = prepare_run(build_parser().parse_args([*SIMULATE, *flags]))
    assert spec.model_error == expected


# (The command line's refusals of bad --model-error values, and what simulate records of
# a model error: tests/test_sensors.py, with the sensor flags'.)

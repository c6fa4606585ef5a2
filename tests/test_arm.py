"""dobac_pin.arm: the shipped URDFs against the paper's numbers, and the model checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin.model import (
    NOT_FINITE,
    NOT_POSITIVE_DEFINITE,
    SOLVED,
    builtin_urdf,
    spd_solve,
    symmetrize,
)

N_STATES = 20


def random_states(rng, n=N_STATES, nv=2):
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, nv), rng.uniform(-3.0, 3.0, nv)


def test_two_link_mass_matrix_is_the_papers(two_link, paper_model, rng):
    for q, _ in random_states(rng):
        np.testing.assert_allclose(two_link.mass_matrix(q), paper_model.M(q), rtol=0, atol=1e-9)


def test_two_link_coriolis_is_the_papers(two_link, paper_model, rng):
    model, data = two_link.model, two_link.data
    for q, v in random_states(rng):
        expected = paper_model.C(q, v) @ v
        np.testing.assert_allclose(pin.nonLinearEffects(model, data, q, v), expected, atol=1e-9)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, np.zeros(2)), expected, atol=1e-9)


def test_two_link_is_horizontal(two_link, rng):
    for q, _ in random_states(rng):
        g = pin.computeGeneralizedGravity(two_link.model, two_link.data, q)
        np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_two_link_names(two_link):
    assert two_link.nq == two_link.nv == 2
    assert two_link.joint_names == ["joint1", "joint2"]
    assert two_link.tool_frame == "tool"


def test_single_link_inertia(single_link, rng):
    J = 0.3 + 0.5 * 0.25 / 3  # Jr + ml L^2 / 3 [kg m^2]
    assert J == pytest.approx(0.341667, abs=1e-6)
    for q in rng.uniform(-np.pi, np.pi, (5, 1)):
        np.testing.assert_allclose(single_link.mass_matrix(q), [[J]], rtol=0, atol=1e-12)


def test_single_link_gravity(single_link, rng):
    model, data = single_link.model, single_link.data
    peak = pin.computeGeneralizedGravity(model, data, np.zeros(1))[0]
    assert peak == pytest.approx(1.226, abs=1e-3)
    for q in rng.uniform(-np.pi, np.pi, (10, 1)):
        expected = 0.5 * 9.81 * 0.25 * np.cos(q[0])  # ml g L/2 cos q [N m]
        assert pin.computeGeneralizedGravity(model, data, q)[0] == pytest.approx(expected, abs=1e-9)


def test_minverse_is_inverse_of_crba(any_arm, rng):
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, any_arm.nq)
        Minv = any_arm.minverse(q)
        np.testing.assert_array_equal(Minv, Minv.T)
        # crba fills at least the upper triangle (the whole matrix in recent Pinocchio)
        inv_crba = np.linalg.inv(symmetrize(pin.crba(any_arm.model, any_arm.data, q)))
        np.testing.assert_allclose(Minv, inv_crba, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(Minv @ any_arm.mass_matrix(q), np.eye(any_arm.nv), atol=1e-10)


def test_mass_matrix_symmetric(any_arm, rng):
    q = rng.uniform(-1.0, 1.0, any_arm.nq)
    M = any_arm.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)


def test_symmetrize_uses_the_upper_triangle():
    upper = np.array([[1.0, 2.0], [99.0, 3.0]])  # the lower entry is garbage
    np.testing.assert_array_equal(symmetrize(upper), [[1.0, 2.0], [2.0, 3.0]])


@pytest.mark.parametrize("n", [1, 2, 6, 30])
def test_spd_solve_matches_numpy_from_the_upper_triangle(rng, n):
    A = rng.normal(size=(n, n))
    A = A @ A.T + n * np.eye(n)
    upper = np.triu(A) + np.tril(rng.normal(size=(n, n)) * 1e3, -1)  # garbage below
    b = rng.normal(size=n)
    L, x = np.empty((n, n)), np.empty(n)
    assert spd_solve(upper, b, L, x) == SOLVED
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.tril(L) @ np.tril(L).T, A, rtol=1e-12)


def test_spd_solve_refuses_indefinite_and_non_finite():
    L, x = np.empty((2, 2)), np.empty(2)
    indefinite = np.array([[1.0, 2.0], [0.0, 1.0]])
    assert spd_solve(indefinite, np.ones(2), L, x) == NOT_POSITIVE_DEFINITE
    assert spd_solve(np.diag([1.0, 0.0]), np.ones(2), L, x) == NOT_POSITIVE_DEFINITE
    assert spd_solve(np.eye(2), np.array([1.0, np.nan]), L, x) == NOT_FINITE
    assert spd_solve(np.array([[np.inf, 0.0], [0.0, 1.0]]), np.ones(2), L, x) == NOT_FINITE


def test_spd_solve_on_the_mass_matrix_of_any_arm(any_arm, rng):
    q = rng.uniform(-1.0, 1.0, any_arm.nq) if any_arm.nq == any_arm.nv else any_arm.q_home
    upper = pin.crba(any_arm.model, any_arm.data, q)
    tau = rng.normal(size=any_arm.nv)
    x = np.empty(any_arm.nv)
    assert spd_solve(upper, tau, np.empty((any_arm.nv, any_arm.nv)), x) == SOLVED
    np.testing.assert_allclose(
        x,
        pin.aba(
            any_arm.model,
            any_arm.data,
            q,
            np.zeros(any_arm.nv),
            tau + pin.computeGeneralizedGravity(any_arm.model, any_arm.data, q),
        ),
        rtol=1e-9,
        atol=1e-9,
    )


def test_configuration_and_coordinates_roundtrip(two_link, rng):
    s = rng.uniform(-1.0, 1.0, 2)
    q = two_link.configuration(s)
    np.testing.assert_allclose(two_link.coordinates(q), s, atol=1e-14)
    np.testing.assert_allclose(two_link.difference(two_link.q_home, q), s, atol=1e-14)


def test_floating_base_raises():
    model = pin.buildModelFromUrdf(str(builtin_urdf("two_link_planar")), pin.JointModelFreeFlyer())
    with pytest.raises(dp.FloatingBaseError, match="floating base"):
        dp.Arm(model, name="floating")
    with pytest.raises(dp.ModelError):  # FloatingBaseError is a ModelError
        dp.Arm(model)


def test_missing_file_raises(tmp_path):
    with pytest.raises(dp.ModelError, match="no URDF file"):
        dp.load_urdf(tmp_path / "missing.urdf")
    with pytest.raises(dp.ModelError, match="no shipped URDF"):
        dp.load_builtin("no_such_robot")


def test_malformed_file_raises(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(dp.ModelError):
        dp.load_urdf(path)


def test_wrong_q_home_raises(two_link):
    with pytest.raises(dp.ModelError, match="q_home"):
        dp.Arm(two_link.model, q_home=np.zeros(3))


def test_unknown_frame_lists_valid_names(two_link):
    with pytest.raises(dp.FrameNotFound) as info:
        two_link.frame_id("toool")
    err = info.value
    assert err.name == "toool"
    assert "tool" in err.valid and "link2" in err.valid
    assert "tool" in str(err) and "did you mean" in str(err)
    with pytest.raises(dp.FrameNotFound):
        dp.Arm(two_link.model, tool_frame="nowhere")


def test_frame_id_of_known_frame(single_link):
    fid = single_link.frame_id("tip")
    assert single_link.model.frames[fid].name == "tip"

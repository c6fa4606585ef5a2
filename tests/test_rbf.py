"""dobac_pin.rbf: the Gaussian layer's analytic Jacobian, centre layouts, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dobac_pin import ConfigError
from dobac_pin.control.rbf import GaussianRbf, rbf_centers


def central_difference(f, x, h=1e-6):
    cols = []
    for j in range(len(x)):
        dx = np.zeros_like(x)
        dx[j] = h
        cols.append((f(x + dx) - f(x - dx)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("layout", ["diagonal", "random"])
@pytest.mark.parametrize("n_nodes, n_inputs", [(10, 4), (10, 2), (7, 1)])
def test_jacobian_matches_finite_differences(layout, n_nodes, n_inputs):
    rng = np.random.default_rng(0)
    offset = rng.uniform(-0.5, 0.5, n_inputs)
    scale = rng.uniform(0.2, 3.0, n_inputs)
    rbf = GaussianRbf(rbf_centers(n_nodes, n_inputs, layout, seed=3), 0.8, offset, scale)
    for _ in range(5):
        x = offset + scale * rng.uniform(-1.2, 1.2, n_inputs)
        phi, jac = rbf.value_and_jacobian(x)
        assert phi.shape == (n_nodes,) and jac.shape == (n_nodes, n_inputs)
        np.testing.assert_array_equal(phi, rbf(x))
        np.testing.assert_allclose(jac, central_difference(rbf, x), rtol=1e-6, atol=1e-9)


def test_value_is_the_gaussian_formula():
    centers = np.array([[0.0, 0.0], [1.0, -1.0]])
    rbf = GaussianRbf(centers, width=2.0, offset=np.array([1.0, 0.0]), scale=np.array([2.0, 0.5]))
    x = np.array([3.0, 0.25])  # normalised: s = (1.0, 0.5)
    expected = np.exp(-np.array([1.0 + 0.25, 0.0 + 2.25]) / 4.0)
    np.testing.assert_allclose(rbf(x), expected, rtol=1e-15)


def test_peak_is_one_at_a_centre():
    rbf = GaussianRbf(rbf_centers(5, 3), 1.0, offset=0.0, scale=1.0)
    phi = rbf(np.zeros(3))  # the middle diagonal centre is the origin
    assert phi.max() == pytest.approx(1.0)
    assert int(np.argmax(phi)) == 2


@pytest.mark.parametrize("layout", ["diagonal", "random"])
@pytest.mark.parametrize("n_nodes, n_inputs", [(10, 4), (10, 1), (1, 3)])
def test_centres_layout_shape(layout, n_nodes, n_inputs):
    c = rbf_centers(n_nodes, n_inputs, layout)
    assert c.shape == (n_nodes, n_inputs)
    assert np.all(np.abs(c) <= 1.0)


def test_diagonal_layout_spans_the_unit_box():
    c = rbf_centers(10, 3, "diagonal")
    np.testing.assert_allclose(c[:, 0], np.linspace(-1.0, 1.0, 10))
    np.testing.assert_array_equal(c, np.repeat(c[:, :1], 3, axis=1))
    np.testing.assert_array_equal(rbf_centers(1, 2, "diagonal"), np.zeros((1, 2)))


def test_random_layout_is_seeded():
    np.testing.assert_array_equal(rbf_centers(10, 2, "random", 5), rbf_centers(10, 2, "random", 5))
    assert not np.array_equal(rbf_centers(10, 2, "random", 5), rbf_centers(10, 2, "random", 6))


@pytest.mark.parametrize("width", [0.0, -1.0, np.nan, np.inf])
def test_invalid_width_raises(width):
    with pytest.raises(ConfigError, match="width"):
        GaussianRbf(rbf_centers(3, 2), width, 0.0, 1.0)


@pytest.mark.parametrize("scale", [0.0, -2.0, np.nan, np.inf, [1.0, 0.0]])
def test_invalid_scale_raises(scale):
    with pytest.raises(ConfigError, match="scale"):
        GaussianRbf(rbf_centers(3, 2), 1.0, 0.0, scale)


def test_invalid_layout_and_node_count_raise():
    with pytest.raises(ConfigError, match="layout"):
        rbf_centers(3, 2, "grid")
    with pytest.raises(ConfigError, match="n_nodes"):
        rbf_centers(0, 2)


@pytest.mark.parametrize("n_nodes, n_inputs", [(50, 12), (50, 6), (7, 1)])
def test_the_layer_at_once_is_the_node_by_node_loop_to_the_bit(n_nodes, n_inputs):
    """The compiled layer (the input normalised once, every node's squared distance
    accumulated input by input, then the exponentials) equals, bit for bit, the
    definition written node after node in plain Python floats with the normalisation
    inside the sum: the same operations in the same order for each output."""
    rng = np.random.default_rng(4)
    centers = rbf_centers(n_nodes, n_inputs, "random", seed=5)
    offset, scale = rng.uniform(-0.5, 0.5, n_inputs), rng.uniform(0.05, 3.0, n_inputs)
    rbf = GaussianRbf(centers, 0.7, offset, scale)
    for _ in range(5):
        x = offset + scale * rng.uniform(-1.5, 1.5, n_inputs)
        phi, jac = rbf.value_and_jacobian(x)
        np.testing.assert_array_equal(rbf(x), phi)
        for i in range(n_nodes):
            acc, d = 0.0, []
            for k in range(n_inputs):
                d.append((float(x[k]) - float(offset[k])) / float(scale[k]) - centers[i, k])
                acc += d[k] * d[k]
            p = math.exp(-rbf.inv_b2 * acc)
            assert phi[i] == p
            for k in range(n_inputs):
                assert jac[i, k] == d[k] * (-2.0 * rbf.inv_b2 * p / float(scale[k]))

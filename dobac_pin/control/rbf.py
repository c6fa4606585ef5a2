"""Gaussian radial basis functions with their analytic Jacobian (docs/method.md, open choice 1).

    phi_i(x) = exp(-|| (x - offset) / scale - c_i ||^2 / b^2),   i = 1..N

The input is first normalised, ``s = (x - offset) / scale``, so that the range the input
actually visits maps to about [-1, 1] in every coordinate; the centres ``c_i`` and the
width ``b`` live in those normalised units. :func:`rbf_features` and
:func:`rbf_features_jacobian` are the implementation (compiled with numba): the input
normalised once (:func:`rbf_normalise`), then the whole layer (:func:`rbf_layer`,
:func:`rbf_layer_jacobian`), the calls the controller's compiled step makes;
:class:`GaussianRbf` holds a layer's parameters.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._validation import check_allocation
from ..exceptions import ConfigError

LAYOUTS = ("diagonal", "random")


def rbf_centers(n_nodes: int, n_inputs: int, layout: str = "diagonal", seed: int = 0) -> np.ndarray:
    """Centres (n_nodes, n_inputs) in normalised units.

    ``diagonal``: c_i = t_i (1, ..., 1) with t_i evenly spaced on [-1, 1], the layout of
    most adaptive-NN control codes. ``random``: uniform on [-1, 1]^n (seeded).
    """
    if n_nodes < 1:
        raise ConfigError("n_nodes", n_nodes, "must be a positive integer")
    # The centres, the weights and the Jacobian a layer carries are each about this size.
    check_allocation(
        f"an RBF layer of {n_nodes} nodes on {n_inputs} inputs",
        3 * 8.0 * n_nodes * n_inputs,
        "fewer nodes (n_nodes)",
    )
    if layout == "diagonal":
        t = np.linspace(-1.0, 1.0, n_nodes) if n_nodes > 1 else np.zeros(1)
        return np.repeat(t[:, None], n_inputs, axis=1)
    if layout == "random":
        return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n_nodes, n_inputs))
    raise ConfigError("layout", layout, f"must be one of {LAYOUTS}")


@njit(cache=True)
def rbf_normalise(x, offset, scale, xn):
    """xn = (x - offset) / scale, the layer's normalised input, written into xn (n,)."""
    for k in range(x.shape[0]):
        xn[k] = (x[k] - offset[k]) / scale[k]


@njit(cache=True)
def rbf_layer(xn, centers, inv_b2, phi):
    """phi_i = exp(-inv_b2 || xn - c_i ||^2) on the normalised input xn, into phi (N,).

    The squared distances accumulate input after input over all the nodes at once
    (each node's sum in the order of the inputs, as a loop over one node would: the same
    numbers), then the exponentials: independent operations the processor overlaps,
    where a node after node loop waits on each sum and each exponential in turn."""
    n_nodes, n_in = centers.shape
    for i in range(n_nodes):
        phi[i] = 0.0
    for k in range(n_in):
        x = xn[k]
        for i in range(n_nodes):
            d = x - centers[i, k]
            phi[i] += d * d
    for i in range(n_nodes):
        phi[i] = np.exp(-inv_b2 * phi[i])


@njit(cache=True)
def rbf_layer_jacobian(xn, scale, centers, inv_b2, phi, jac):
    """phi (N,) as :func:`rbf_layer` and d phi / d x (N, n) into jac:
    d phi_i / d x_k = -2 inv_b2 phi_i d_ik / scale_k, d_ik = xn_k - c_ik."""
    n_nodes, n_in = centers.shape
    for i in range(n_nodes):
        phi[i] = 0.0
    for k in range(n_in):
        x = xn[k]
        for i in range(n_nodes):
            d = x - centers[i, k]
            jac[i, k] = d
            phi[i] += d * d
    for i in range(n_nodes):
        phi[i] = np.exp(-inv_b2 * phi[i])
    for i in range(n_nodes):
        p = phi[i]
        for k in range(n_in):
            jac[i, k] *= -2.0 * inv_b2 * p / scale[k]


@njit(cache=True)
def rbf_features(x, offset, scale, centers, inv_b2, phi):
    """phi_i = exp(-inv_b2 || (x - offset) / scale - c_i ||^2), written into phi (N,)."""
    xn = np.empty(centers.shape[1])
    rbf_normalise(x, offset, scale, xn)
    rbf_layer(xn, centers, inv_b2, phi)


@njit(cache=True)
def rbf_features_jacobian(x, offset, scale, centers, inv_b2, phi, jac):
    """phi (N,) and d phi / d x (N, n): d phi_i / d x_k = -2 inv_b2 phi_i d_ik / scale_k."""
    xn = np.empty(centers.shape[1])
    rbf_normalise(x, offset, scale, xn)
    rbf_layer_jacobian(xn, scale, centers, inv_b2, phi, jac)


class GaussianRbf:
    """A layer of N Gaussian RBFs on an n-dimensional input."""

    def __init__(self, centers: np.ndarray, width: float, offset: np.ndarray, scale: np.ndarray):
        self.centers = np.ascontiguousarray(centers, dtype=float)
        self.n_nodes, self.n_inputs = self.centers.shape
        if not (np.isfinite(width) and width > 0):
            raise ConfigError("width", width, "must be finite and > 0")
        self.width = float(width)
        self.offset = np.broadcast_to(np.asarray(offset, dtype=float), (self.n_inputs,)).copy()
        self.scale = np.broadcast_to(np.asarray(scale, dtype=float), (self.n_inputs,)).copy()
        if not np.all(np.isfinite(self.scale) & (self.scale > 0)):
            raise ConfigError("scale", self.scale.tolist(), "every entry must be finite and > 0")
        with np.errstate(over="ignore", divide="ignore"):
            self.inv_b2 = float(1.0 / np.float64(self.width) ** 2)  # 0 or inf at the extremes

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """phi(x), shape (N,)."""
        phi = np.empty(self.n_nodes)
        rbf_features(
            np.asarray(x, dtype=float), self.offset, self.scale, self.centers, self.inv_b2, phi
        )
        return phi

    def value_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(x) (N,) and d phi / d x (N, n)."""
        phi = np.empty(self.n_nodes)
        jac = np.empty((self.n_nodes, self.n_inputs))
        rbf_features_jacobian(
            np.asarray(x, dtype=float), self.offset, self.scale, self.centers, self.inv_b2, phi, jac
        )
        return phi, jac

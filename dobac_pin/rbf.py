"""Gaussian radial basis functions with their analytic Jacobian (DOBAC.md Sec. 3, item 1).

    phi_i(x) = exp(-|| (x - offset) / scale - c_i ||^2 / b^2),   i = 1..N

The input is first normalised, ``s = (x - offset) / scale``, so that the range the input
actually visits maps to about [-1, 1] in every coordinate; the centres ``c_i`` and the
width ``b`` live in those normalised units.
"""

from __future__ import annotations

import numpy as np

from .exceptions import ConfigError

LAYOUTS = ("diagonal", "random")


def rbf_centers(n_nodes: int, n_inputs: int, layout: str = "diagonal", seed: int = 0) -> np.ndarray:
    """Centres (n_nodes, n_inputs) in normalised units.

    ``diagonal``: c_i = t_i (1, ..., 1) with t_i evenly spaced on [-1, 1], the layout of
    most adaptive-NN control codes. ``random``: uniform on [-1, 1]^n (seeded).
    """
    if n_nodes < 1:
        raise ConfigError("n_nodes", n_nodes, "must be a positive integer")
    if layout == "diagonal":
        t = np.linspace(-1.0, 1.0, n_nodes) if n_nodes > 1 else np.zeros(1)
        return np.repeat(t[:, None], n_inputs, axis=1)
    if layout == "random":
        return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n_nodes, n_inputs))
    raise ConfigError("layout", layout, f"must be one of {LAYOUTS}")


class GaussianRbf:
    """A layer of N Gaussian RBFs on an n-dimensional input."""

    def __init__(self, centers: np.ndarray, width: float, offset: np.ndarray, scale: np.ndarray):
        self.centers = np.asarray(centers, dtype=float)
        self.n_nodes, self.n_inputs = self.centers.shape
        if not (np.isfinite(width) and width > 0):
            raise ConfigError("width", width, "must be finite and > 0")
        self.width = float(width)
        self.offset = np.broadcast_to(np.asarray(offset, dtype=float), (self.n_inputs,)).copy()
        self.scale = np.broadcast_to(np.asarray(scale, dtype=float), (self.n_inputs,)).copy()
        if not np.all(np.isfinite(self.scale) & (self.scale > 0)):
            raise ConfigError("scale", self.scale.tolist(), "every entry must be finite and > 0")
        self._inv_b2 = 1.0 / self.width**2

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """phi(x), shape (N,)."""
        d = (x - self.offset) / self.scale - self.centers
        return np.exp(-self._inv_b2 * np.einsum("ij,ij->i", d, d))

    def value_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(x) (N,) and d phi / d x (N, n)."""
        d = (x - self.offset) / self.scale - self.centers
        phi = np.exp(-self._inv_b2 * np.einsum("ij,ij->i", d, d))
        jac = (-2.0 * self._inv_b2) * (phi[:, None] * d) / self.scale
        return phi, jac

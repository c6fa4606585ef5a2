"""Shared fixtures: the two shipped arms, the paper's analytic 2-DOF model, a short run."""

from __future__ import annotations

import numpy as np
import pytest

import dobac_pin as dp

# The paper's Sec. 4.1 model (DOBAC.md Sec. 4), written out in numpy, independently of
# Pinocchio and of the URDF.
P1, P2, P3 = 3.473, 0.196, 0.242  # [kg m^2]
FD = np.array([5.3, 1.1])  # viscous friction [N m s]


def paper_M(q: np.ndarray) -> np.ndarray:
    """M(q) of DOBAC.md Sec. 4."""
    c2 = np.cos(q[1])
    return np.array([[P1 + 2 * P3 * c2, P2 + P3 * c2], [P2 + P3 * c2, P2]])


def paper_C(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """C(q, v) of DOBAC.md Sec. 4."""
    s2 = np.sin(q[1])
    return np.array([[-P3 * s2 * v[1], -P3 * s2 * (v[0] + v[1])], [P3 * s2 * v[0], 0.0]])


def paper_tau_d(t: float) -> np.ndarray:
    """tau_d(t) = [3 sin t, 0.2 sin t] [N m]."""
    return np.array([3.0 * np.sin(t), 0.2 * np.sin(t)])


def paper_acceleration(t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """v' = M^-1 (tau - C v - F v - tau_d) of the paper's simulated arm."""
    rhs = tau - paper_C(q, v) @ v - FD * v - paper_tau_d(t)
    return np.linalg.solve(paper_M(q), rhs)


class PaperModel:
    """The analytic model as a fixture value (tests call fixture.M(q) etc.)."""

    M = staticmethod(paper_M)
    C = staticmethod(paper_C)
    tau_d = staticmethod(paper_tau_d)
    acceleration = staticmethod(paper_acceleration)
    fd = FD
    p = (P1, P2, P3)


@pytest.fixture
def paper_model() -> type[PaperModel]:
    return PaperModel


@pytest.fixture
def two_link() -> dp.Arm:
    return dp.load_builtin("two_link_planar")


@pytest.fixture
def single_link() -> dp.Arm:
    return dp.load_builtin("single_link")


@pytest.fixture(params=["two_link_planar", "single_link"])
def any_arm(request) -> dp.Arm:
    return dp.load_builtin(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


SHORT = 2.0  # [s] the duration of the closed-loop runs in the tests


@pytest.fixture(scope="session")
def paper_run_controller1():
    """Controller 1 on the paper's simulation for SHORT seconds: (study, result)."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    ctl = dp.make_controller(
        "controller1", arm, study.law, study.reference, SHORT, gains=study.gains
    )
    return study, dp.simulate(plant, ctl, study.reference, SHORT)

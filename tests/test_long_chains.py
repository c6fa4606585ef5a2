"""Long, valid chains of light links run with the defaults (issue 12, class 9).

A chain of 5 cm links (tests/chains.py) has a mass matrix spanning many decades: the old
default friction 2 M_jj made its plant stiff beyond RK4's stability region at 0.5 ms,
the old relative eigenvalue test called a long chain singular, and 0.3 rad on every
joint curled a 200-joint chain into a whip. The defaults now keep the plant's fastest
damping mode within MAX_DAMPING_RATE and the summed swing within SWING_BUDGET, and leave
the arms that were within them unchanged.
"""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest
from chains import chain_urdf
from test_cli import run_cli

import dobac_pin as dp
from dobac_pin.exceptions import ModelError
from dobac_pin.model import check_mass_matrix, load_arm
from dobac_pin.studies import defaults_for, plant_for_arm
from dobac_pin.studies.defaults import (
    MAX_DAMPING_RATE,
    SWING_BUDGET,
    chain_depth,
    damping_rates,
    default_amplitude,
    default_viscous,
    torque_scale,
)

DT = 5e-4  # [s] the default control period
RK4_REAL_BOUND = 2.785  # h lambda on the negative real axis


@pytest.fixture(scope="module")
def chain30() -> dp.Arm:
    return load_arm(chain_urdf(30))


@pytest.fixture(scope="module")
def chain200() -> dp.Arm:
    return load_arm(chain_urdf(200))


def test_old_friction_made_the_chain_plant_stiff_and_the_new_one_does_not(chain30, chain200):
    for arm in (chain30, chain200):
        old = 2.0 * np.diag(arm.mass_matrix(arm.q_home))
        assert damping_rates(arm, old)[-1] * DT > RK4_REAL_BOUND  # what diverged
        fastest = damping_rates(arm, default_viscous(arm))[-1]
        assert fastest <= MAX_DAMPING_RATE
        assert fastest >= 0.99 * MAX_DAMPING_RATE  # capped no more than needed
        assert fastest * DT < 0.1 * RK4_REAL_BOUND


def test_capped_friction_keeps_the_light_joints_and_damps_every_mode(chain30):
    m_diag = np.diag(chain30.mass_matrix(chain30.q_home))
    viscous = default_viscous(chain30)
    assert np.all(viscous <= 2.0 * m_diag * (1 + 1e-12))
    assert viscous[-1] == pytest.approx(2.0 * m_diag[-1])  # the tip joint is not capped
    assert damping_rates(chain30, viscous)[0] > 0  # every mode is damped


PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


@pytest.mark.parametrize(
    "robot, lock", [("ur5", ()), ("z1", ()), ("double_pendulum", ()), ("panda", PANDA_FINGERS)]
)
def test_arms_within_the_bound_keep_their_friction_and_reference(robot, lock):
    arm = load_arm(robot, lock=lock)
    m_diag = np.diag(arm.mass_matrix(arm.q_home))
    np.testing.assert_array_equal(default_viscous(arm), 2.0 * m_diag)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        spec = defaults_for(arm)
    np.testing.assert_array_equal(spec.plant.friction.viscous, 2.0 * m_diag)
    assert spec.reference is None  # the 0.3 rad sine
    assert default_amplitude(arm) == 0.3


def test_unknown_torques_scale_with_the_friction_cap(chain30):
    plant = plant_for_arm(chain30)
    m_diag = np.diag(chain30.mass_matrix(chain30.q_home))
    factor = np.asarray(plant.friction.viscous) / (2.0 * m_diag)
    assert factor.min() < 0.1  # the base joints are capped
    np.testing.assert_allclose(plant.friction.coulomb, 0.05 * torque_scale(chain30) * factor)
    np.testing.assert_allclose(plant.disturbance.amplitude, 0.05 * torque_scale(chain30) * factor)


def test_swing_budget_along_deep_chains(chain30, chain200):
    assert chain_depth(chain200) == 200
    assert default_amplitude(chain200) == pytest.approx(SWING_BUDGET / 200)
    assert default_amplitude(chain30) == pytest.approx(SWING_BUDGET / 30)
    spec = defaults_for(chain200)
    amp = spec.build_reference(chain200).amplitude
    np.testing.assert_allclose(amp, SWING_BUDGET / 200)


def test_long_chain_is_not_singular_but_a_massless_link_is():
    arm = load_arm(chain_urdf(300))  # refused by the old relative test:
    eig = np.linalg.eigvalsh(arm.mass_matrix(arm.q_home))
    assert eig.min() <= 1e-9 * eig.max()
    check_mass_matrix(arm)
    massless = re.sub(r'<link name="link29">.*?</link>', '<link name="link29"/>', chain_urdf(30))
    assert massless != chain_urdf(30)
    with pytest.raises(ModelError, match="singular mass matrix: joint 'joint29'"):
        load_arm(massless)


def test_massless_tip_link_of_a_built_model_is_refused():
    """The tip link without inertia: its joint moves nothing (a zero Cholesky pivot)."""
    arm = load_arm(chain_urdf(5))
    model = arm.model.copy()
    model.inertias[5] = pin.Inertia.Zero()  # the tip link: joint4 moves nothing
    with pytest.raises(ModelError, match="joint 'joint4'"):
        check_mass_matrix(dp.Arm(model, name="chain5"))


def test_chain30_runs_2s_with_the_defaults_under_dobac_and_pd(tmp_path, capsys):
    path = tmp_path / "chain30.urdf"
    path.write_text(chain_urdf(30))
    out = tmp_path / "out"
    code, _, err = run_cli(
        [
            "simulate",
            "--robot",
            str(path),
            "--duration",
            "2",
            "--controllers",
            "dobac,pd",
            "--quiet",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0, err  # 1 if a run diverged
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    for name in ("dobac", "pd"):
        assert "Mz" in runs[name] and np.all(np.isfinite(runs[name]["Mz"])), runs[name]
        result = dp.SimulationResult.load(out / f"{name}.npz")  # (every 10th tick kept)
        assert result.divergence is None and result.meta["ticks"] == round(2.0 / DT)
        assert result.t[-1] >= 2.0 - 10 * DT and np.all(np.isfinite(result.q))


def test_chain200_runs_with_the_defaults_under_dobac_and_pd(chain200):
    """Beyond the 0.7 s at which the 0.3 rad swing whipped it (the CLI's 2 s run is in
    docs/defaults.md; its 200-joint figures take longer than the run)."""
    spec = defaults_for(chain200)
    reference = spec.build_reference(chain200)
    duration = 1.0
    for name in ("dobac", "pd"):
        plant = dp.Plant(chain200, spec.plant)
        ctrl = dp.make_controller(
            name, chain200, spec.law, reference, duration, plant=plant, gains=spec.gains
        )
        result = dp.simulate(plant, ctrl, reference, duration)  # raises if it diverges
        assert np.all(np.isfinite(result.q)) and np.abs(result.v).max() < 10.0
        assert result.t[-1] >= duration - 2 * DT

"""Payloads on the true plant: inertia, gravity and Coriolis through Pinocchio, any arm."""

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin.model import load_arm


@pytest.fixture(scope="module")
def ur5():
    return load_arm("ur5")


def point_jacobian(model, data, q, frame_id, offset):
    """World-aligned linear Jacobian of a point fixed at ``offset`` in a frame."""
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
    r = data.oMf[frame_id].rotation @ np.asarray(offset)
    # v_point = v_frame + w x r = Jv qd - [r]x Jw qd
    return J[:3] - pin.skew(r) @ J[3:]


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.05, -0.02, 0.1)])
def test_ur5_payload_mass_matrix_is_nominal_plus_point_mass(ur5, offset):
    rng = np.random.default_rng(0)
    mass = 2.5
    plant = dp.Plant(ur5, dp.PlantConfig(payloads=(dp.Payload(mass, "tool0", offset),)))
    fid = ur5.frame_id("tool0")
    model, data = ur5.model, ur5.model.createData()
    for _ in range(5):
        q = pin.randomConfiguration(model)
        Jp = point_jacobian(model, data, q, fid, offset)
        expected = ur5.mass_matrix(q) + mass * Jp.T @ Jp
        np.testing.assert_allclose(plant.mass_matrix(q), expected, atol=1e-10)
        # Gravity: the payload's weight m g pulls through the same Jacobian.
        g_nom = pin.computeGeneralizedGravity(model, data, q)
        g_true = pin.computeGeneralizedGravity(plant.model, plant.data, q)
        np.testing.assert_allclose(g_true, g_nom - mass * Jp.T @ model.gravity.linear, atol=1e-10)
        # Coriolis: C(q, v) v of the point mass is m Jp^T (dJp/dt) v; check the total
        # nonlinear effects against the nominal plus the point's, by finite differences.
        v = rng.normal(size=model.nv)
        h = 1e-6
        Jp_next = point_jacobian(model, data, pin.integrate(model, q, h * v), fid, offset)
        Jp_prev = point_jacobian(model, data, pin.integrate(model, q, -h * v), fid, offset)
        dJp = (Jp_next - Jp_prev) / (2 * h)
        nle_nom = pin.nonLinearEffects(model, data, q, v)
        nle_true = pin.nonLinearEffects(plant.model, plant.data, q, v)
        expected_nle = nle_nom + mass * Jp.T @ (dJp @ v) - mass * Jp.T @ model.gravity.linear
        np.testing.assert_allclose(nle_true, expected_nle, atol=1e-6)


def test_payload_rotational_inertia_adds_through_angular_jacobian(ur5):
    inertia = (0.01, 0.02, 0.03, 0.0, 0.0, 0.0)
    plant = dp.Plant(ur5, dp.PlantConfig(payloads=(dp.Payload(1.0, "tool0", inertia=inertia),)))
    model, data = ur5.model, ur5.model.createData()
    fid = ur5.frame_id("tool0")
    q = pin.randomConfiguration(model)
    Jp = point_jacobian(model, data, q, fid, (0, 0, 0))
    Jw = pin.getFrameJacobian(model, data, fid, pin.LOCAL)[3:]
    expected = ur5.mass_matrix(q) + Jp.T @ Jp + Jw.T @ np.diag(inertia[:3]) @ Jw
    np.testing.assert_allclose(plant.mass_matrix(q), expected, atol=1e-10)


def test_payload_leaves_the_controllers_model_alone(ur5):
    q = pin.neutral(ur5.model)
    before = ur5.mass_matrix(q)
    dp.Plant(ur5, dp.PlantConfig(payloads=(dp.Payload(3.0, "tool0"),)))
    np.testing.assert_array_equal(ur5.mass_matrix(q), before)


def test_unknown_payload_frame_names_the_valid_frames(ur5):
    with pytest.raises(dp.FrameNotFound) as err:
        dp.Plant(ur5, dp.PlantConfig(payloads=(dp.Payload(1.0, "tool9"),)))
    assert "tool0" in str(err.value)
    assert "tool0" in err.value.valid


def test_single_link_payload_study_preset_attaches_at_the_tip():
    study = dp.paper_payload(1.0)
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    q = np.zeros(1)
    L, mp, ml = 0.5, 1.0, 0.5
    np.testing.assert_allclose(plant.mass_matrix(q), [[0.3 + ml * L**2 / 3 + mp * L**2]])
    g = pin.computeGeneralizedGravity(plant.model, plant.data, q)
    np.testing.assert_allclose(g, [(ml * L / 2 + mp * L) * 9.81])
    assert dp.paper_payload(0.0).plant.payloads == ()


# A rod's inertia (C = A + B, the limit) is a rigid body's; (0.001, 0.001, 0.01) is not:
# A + B = 0.002 < C = 0.01, in any orientation (the same matrix rotated).
ROD = (0.01, 0.01, 0.0, 0.0, 0.0, 0.0)
NOT_RIGID = [
    (0.001, 0.001, 0.01, 0.0, 0.0, 0.0),
    (0.0055, 0.0055, 0.001, 0.0045, 0.0, 0.0),
]  # (0.001, 0.001, 0.01) about x = y


@pytest.mark.parametrize("inertia", NOT_RIGID)
def test_a_payload_inertia_no_rigid_body_has_is_refused_naming_its_moments(inertia):
    """Principal moments violating A + B >= C: MuJoCo refuses them, so the Pinocchio plant
    must too (the engines take the same payloads); the message shows plain numbers."""
    with pytest.raises(dp.ConfigError, match=r"payload inertia") as info:
        dp.Payload(1.0, "tool0", inertia=inertia)
    message = str(info.value)
    assert "(A, B, C) = (0.001, 0.001, 0.01) kg m^2" in message and "A + B >= C" in message
    assert "np.float64" not in message
    assert dp.Payload(1.0, "tool0", inertia=ROD).inertia == ROD  # the limit is physical


def test_a_rod_payload_is_the_same_on_both_engines():
    """C = A + B exactly (eigh may round C a hair above A + B): MuJoCo takes it, with the
    Pinocchio plant's mass matrix."""
    from dobac_pin.plant.mujoco_plant import MujocoPlant

    arm = load_arm("two_link_planar")
    config = dp.PlantConfig(
        payloads=(dp.Payload(0.5, "tool", inertia=(0.003, 0.004, 0.007, 0.0, 0.0, 0.0)),)
    )
    q = arm.q_home + 0.3
    np.testing.assert_allclose(
        MujocoPlant(arm, config).mass_matrix(q), dp.Plant(arm, config).mass_matrix(q), rtol=1e-9
    )


@pytest.mark.parametrize("engine", [[], ["--engine", "mujoco"]])
def test_a_non_rigid_payload_inertia_is_one_line_exit_2(tmp_path, capsys, engine):
    from dobac_pin.cli import main

    config = tmp_path / "run.toml"
    config.write_text(
        '[[plant.payloads]]\nmass = 1.0\nframe = "tool"\n'
        "inertia = [0.001, 0.001, 0.01, 0.0, 0.0, 0.0]\n"
    )
    out = tmp_path / "out"
    code = main(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--config",
            str(config),
            *engine,
            "--duration",
            "0.1",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "payload" in err and "A + B >= C" in err and "np.float64" not in err
    assert not out.exists()


def test_a_negative_moment_of_inertia_is_refused_in_one_line(tmp_path, capsys):
    """Even a -1e-14 kg m^2 moment (within the eigenvalues' round-off) is refused as a
    ConfigError, not left to Pinocchio's RuntimeError (a traceback, exit 1)."""
    from dobac_pin.cli.app import main
    from dobac_pin.exceptions import ConfigError

    with pytest.raises(ConfigError, match="negative moment"):
        dp.Payload(1.0, "tool", inertia=(-1e-14, 1e-3, 1e-3, 0.0, 0.0, 0.0))
    config = tmp_path / "neg.toml"
    config.write_text(
        '[[plant.payloads]]\nmass = 1.0\nframe = "tool"\ninertia = [-1e-14, 1e-3, 1e-3, 0, 0, 0]\n'
    )
    code = main(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--duration",
            "0.1",
            "--quiet",
            "--controllers",
            "pd",
            "--config",
            str(config),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "negative moment" in err

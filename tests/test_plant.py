"""dobac_pin.plant: the true model's dynamics, integrator order, payloads, validation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError, Friction, Payload, Plant, PlantConfig, SinusoidalDisturbance

L = 0.5  # single-link length [m]


def rich_config(nv: int) -> PlantConfig:
    """Friction of both kinds, a disturbance with offset and phase."""
    return PlantConfig(
        friction=Friction(viscous=(5.3, 1.1)[:nv], coulomb=(0.4, 0.2)[:nv], smoothing=0.05),
        disturbance=SinusoidalDisturbance(
            amplitude=(3.0, 0.2)[:nv], omega=(1.0, 2.0)[:nv], phase=(0.3,), offset=(0.1,)
        ),
    )


def test_inverse_dynamics_inverts_acceleration(any_arm, rng):
    plant = Plant(any_arm, rich_config(any_arm.nv))
    for _ in range(20):
        t = float(rng.uniform(0, 10))
        q = rng.uniform(-np.pi, np.pi, plant.nq)
        v = rng.uniform(-2, 2, plant.nv)
        tau = rng.uniform(-10, 10, plant.nv)
        a = plant.acceleration(t, q, v, tau)
        np.testing.assert_allclose(plant.inverse_dynamics(t, q, v, a), tau, rtol=1e-10, atol=1e-10)


def test_rnea_of_aba_on_the_plant_model(any_arm, rng):
    plant = Plant(any_arm, PlantConfig(payloads=(Payload(0.7, any_arm.tool_frame),)))
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, plant.nq)
        v = rng.uniform(-2, 2, plant.nv)
        tau = rng.uniform(-10, 10, plant.nv)
        a = pin.aba(plant.model, plant.data, q, v, tau)
        np.testing.assert_allclose(pin.rnea(plant.model, plant.data, q, v, a), tau, atol=1e-10)


def test_paper_plant_is_the_papers_equation(paper_model, rng):
    """Sec. 4.1: v' = M^-1 (tau - C v - F v - tau_d) with the printed M, C, F, tau_d."""
    study = dp.paper_simulation()
    plant = Plant(study.load_arm(), study.plant)
    for _ in range(20):
        t = float(rng.uniform(0, 40))
        q, v, tau = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-20, 20, 2)
        np.testing.assert_allclose(
            plant.acceleration(t, q, v, tau), paper_model.acceleration(t, q, v, tau), atol=1e-9
        )


def free_motion_error(integrator: str, substeps: int, reference):
    arm = dp.load_builtin("two_link_planar")
    plant = Plant(arm, PlantConfig(integrator=integrator, substeps=substeps))
    q0, v0 = np.array([0.2, 0.9]), np.array([1.5, -2.0])
    q, v, _ = plant.step(0.0, q0, v0, np.zeros(2), 1.0)
    return np.linalg.norm(np.concatenate((q, v)) - reference)


@pytest.fixture(scope="module")
def free_motion_reference():
    arm = dp.load_builtin("two_link_planar")
    plant = Plant(arm, PlantConfig(substeps=4096))
    q, v, _ = plant.step(0.0, np.array([0.2, 0.9]), np.array([1.5, -2.0]), np.zeros(2), 1.0)
    return np.concatenate((q, v))


@pytest.mark.parametrize("integrator, order", [("rk4", 4), ("euler", 1)])
def test_integrator_order(integrator, order, free_motion_reference):
    """Halving the step divides the error by 2^order (16 for RK4)."""
    steps = (16, 32, 64) if integrator == "rk4" else (256, 512, 1024)
    errors = [free_motion_error(integrator, n, free_motion_reference) for n in steps]
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert coarse / fine == pytest.approx(2.0**order, rel=0.15)


def test_free_motion_conserves_energy():
    """No torque, no friction, no gravity: kinetic energy is constant (to RK4 accuracy)."""
    arm = dp.load_builtin("two_link_planar")
    plant = Plant(arm, PlantConfig(substeps=50))
    q, v = np.array([0.2, 0.9]), np.array([1.5, -2.0])
    E0 = 0.5 * v @ plant.mass_matrix(q) @ v
    for k in range(20):
        q, v, _ = plant.step(0.1 * k, q, v, np.zeros(2), 0.1)
    assert 0.5 * v @ plant.mass_matrix(q) @ v == pytest.approx(E0, rel=1e-8)


def test_step_returns_acceleration_at_start(two_link, rng):
    plant = Plant(two_link, rich_config(2))
    q, v, tau = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2)
    for integrator in ("rk4", "euler"):
        plant.config = PlantConfig(integrator=integrator, substeps=3)
        _, _, a0 = plant.step(0.7, q, v, tau, 1e-3)
        np.testing.assert_array_equal(a0, plant.acceleration(0.7, q, v, tau))


def test_a_deep_copy_of_the_plant_steps_identically(two_link, rng):
    import copy

    plant = Plant(two_link, rich_config(2))
    twin = copy.deepcopy(plant)
    stepper, stepper_twin = plant.stepper(5e-4), twin.stepper(5e-4)
    q, v = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
    stepper.load(q, v)
    stepper_twin.load(q, v)
    for k in range(20):
        tau = rng.uniform(-5, 5, 2)
        a = stepper.advance(k * 5e-4, tau)
        at = stepper_twin.advance(k * 5e-4, tau)
        np.testing.assert_array_equal(stepper.q, stepper_twin.q)
        np.testing.assert_array_equal(a, at)
    np.testing.assert_array_equal(twin.viscous, (5.3, 1.1))


def test_plant_parameters_change_only_through_a_new_config(two_link):
    """The compiled code reads the plant's parameter matrix: a setter that did not reach
    it would be a silent no-op, so the attributes are read-only and a new config
    rebuilds the plant."""
    from dataclasses import replace

    plant = Plant(two_link, rich_config(2))
    for name, value in (
        ("smoothing", 1.0),
        ("saturate", True),
        ("viscous", 0.0),
        ("coulomb", 0.0),
        ("effort_limit", 1.0),
    ):
        with pytest.raises(AttributeError):
            setattr(plant, name, value)
    plant.viscous[:] = 0.0  # a copy: no effect
    np.testing.assert_array_equal(plant.viscous, (5.3, 1.1))
    v = np.array([1.0, -1.0])
    before = plant.external(0.3, v)
    plant.config = replace(rich_config(2), friction=Friction(viscous=(1.0, 2.0)))
    np.testing.assert_allclose(plant.external(0.3, v) - plant.disturbance(0.3), (1.0, -2.0))
    assert not np.array_equal(before, plant.external(0.3, v))
    plant.config = replace(plant.config, torque_limits=True)
    assert plant.saturate
    np.testing.assert_array_equal(
        plant.applied_torque(np.array([1e6, -1e6])),
        [two_link.model.effortLimit[0], -two_link.model.effortLimit[1]],
    )
    with pytest.raises(ConfigError):
        plant.config = "rk4"


@pytest.mark.parametrize("mp", [0.5, 1.0])
def test_tip_payload_adds_mp_L2(single_link, rng, mp):
    plant = Plant(single_link, PlantConfig(payloads=(Payload(mp, "tip"),)))
    for q in rng.uniform(-np.pi, np.pi, (5, 1)):
        J_true = plant.mass_matrix(q)[0, 0]
        assert J_true - single_link.mass_matrix(q)[0, 0] == pytest.approx(mp * L**2, abs=1e-12)
        assert J_true == pytest.approx(0.3 + 0.5 * L**2 / 3 + mp * L**2, abs=1e-12)
        G_true = pin.computeGeneralizedGravity(plant.model, plant.data, q)[0]
        expected = (0.5 * L / 2 + mp * L) * 9.81 * np.cos(q[0])
        assert G_true == pytest.approx(expected, abs=1e-9)


def test_payload_leaves_the_nominal_model_alone(single_link):
    J0 = single_link.mass_matrix(np.zeros(1))[0, 0]
    Plant(single_link, PlantConfig(payloads=(Payload(1.0, "tip"),)))
    assert single_link.mass_matrix(np.zeros(1))[0, 0] == J0
    assert single_link.model.inertias[1].mass == pytest.approx(1.5)


def test_paper_payload_preset_inertia():
    for mp in (0.0, 0.5, 1.0):
        study = dp.paper_payload(mp)
        plant = Plant(study.load_arm(), study.plant)
        J = plant.mass_matrix(np.zeros(1))[0, 0]
        assert J == pytest.approx(0.3 + 0.5 * 0.25 / 3 + mp * 0.25, abs=1e-12)


def test_payload_at_unknown_frame_raises(single_link):
    with pytest.raises(dp.FrameNotFound):
        Plant(single_link, PlantConfig(payloads=(Payload(1.0, "nowhere"),)))


def test_friction_values(two_link):
    plant = Plant(two_link, PlantConfig(friction=Friction(viscous=(5.3, 1.1))))
    v = np.array([0.5, -2.0])
    np.testing.assert_allclose(plant.friction(v), [5.3 * 0.5, -1.1 * 2.0], rtol=1e-15)
    plant = Plant(two_link, PlantConfig(friction=Friction(viscous=(0.2,), coulomb=(0.3,))))
    np.testing.assert_allclose(plant.friction(v), 0.2 * v + 0.3 * np.tanh(v / 0.01), rtol=1e-15)
    np.testing.assert_allclose(plant.friction(np.zeros(2)), 0.0, atol=0)
    assert plant.friction(np.array([1.0, -1.0])) == pytest.approx([0.5, -0.5], rel=1e-12)


def test_default_plant_has_no_friction_or_disturbance(two_link, rng):
    plant = Plant(two_link)
    v = rng.normal(size=2)
    np.testing.assert_array_equal(plant.friction(v), 0.0)
    np.testing.assert_array_equal(plant.disturbance(3.0), 0.0)


def test_disturbance_values(two_link):
    study = dp.paper_simulation()
    plant = Plant(two_link, study.plant)
    for t in (0.0, 0.5, 2.0, 7.3):
        expected = [3 * np.sin(t), 0.2 * np.sin(t)]
        np.testing.assert_allclose(plant.disturbance(t), expected, atol=1e-15)
    dist = SinusoidalDisturbance(amplitude=(1.0,), omega=(2.0,), phase=(0.5,), offset=(0.1, -0.1))
    plant = Plant(two_link, PlantConfig(disturbance=dist), disturbance=lambda t: np.array([t, 0.0]))
    t = 1.3
    np.testing.assert_allclose(
        plant.disturbance(t), np.sin(2 * t + 0.5) + np.array([0.1 + t, -0.1]), rtol=1e-14
    )


def test_disturbance_scaled():
    d = SinusoidalDisturbance(amplitude=(3.0, 0.2), offset=(0.05,)).scaled(2.0)
    assert d.amplitude == (6.0, 0.4) and d.offset == (0.1,)


def test_torque_limits(single_link):
    plant = Plant(single_link, PlantConfig(torque_limits=True))
    np.testing.assert_array_equal(plant.applied_torque(np.array([100.0])), [30.0])
    np.testing.assert_array_equal(plant.applied_torque(np.array([-100.0])), [-30.0])
    np.testing.assert_array_equal(plant.applied_torque(np.array([12.0])), [12.0])
    free = Plant(single_link, PlantConfig(torque_limits=False))
    np.testing.assert_array_equal(free.applied_torque(np.array([100.0])), [100.0])
    # Saturating actuators are the default, as the controller's own limits are.
    np.testing.assert_array_equal(Plant(single_link).applied_torque(np.array([100.0])), [30.0])


@pytest.mark.parametrize(
    "make",
    [
        lambda: PlantConfig(integrator="midpoint"),
        lambda: PlantConfig(substeps=0),
        lambda: PlantConfig(substeps=1.5),
        lambda: PlantConfig(substeps=True),
        lambda: Friction(viscous=(-1.0,)),
        lambda: Friction(coulomb=(np.nan,)),
        lambda: Friction(viscous=()),
        lambda: Friction(smoothing=0.0),
        lambda: SinusoidalDisturbance(amplitude=(np.inf,)),
        lambda: Payload(-1.0, "tip"),
        lambda: Payload(np.nan, "tip"),
        lambda: Payload(1.0, "tip", offset=(0.0, 0.0)),
        lambda: Payload(1.0, "tip", offset=(0.0, np.nan, 0.0)),
        lambda: Payload(1.0, "tip", inertia=(0.0,) * 5),
    ],
    ids=[
        "integrator",
        "substeps-0",
        "substeps-float",
        "substeps-bool",
        "viscous-negative",
        "coulomb-nan",
        "viscous-empty",
        "smoothing-0",
        "disturbance-inf",
        "payload-negative",
        "payload-nan",
        "offset-length",
        "offset-nan",
        "inertia-length",
    ],
)
def test_plant_config_validation(make):
    with pytest.raises(ConfigError):
        make()


def test_wrong_length_per_joint_vectors_raise_at_plant(two_link):
    with pytest.raises(ConfigError, match="viscous"):
        Plant(two_link, PlantConfig(friction=Friction(viscous=(1.0, 2.0, 3.0))))
    with pytest.raises(ConfigError, match="amplitude"):
        Plant(two_link, PlantConfig(disturbance=SinusoidalDisturbance(amplitude=(1.0, 2.0, 3.0))))


def test_rk4_sees_the_unknowns_of_a_plant_subclass_and_of_a_python_disturbance(two_link):
    """A plant that adds its own torque (a subclass's external, or a Python tau_d(t)) is
    integrated with it, at every RK4 stage, and equals the same torque given in the config."""
    study = dp.paper_simulation()
    base = study.plant

    class Stiction(Plant):
        def external(self, t, v):
            return super().external(t, v) + np.array([1.0, 0.5]) * np.sin(2.0 * t)

    runs = {}
    for name, plant in {
        "config": Plant(two_link, base),
        "subclass": Stiction(two_link, base),
        "function": Plant(
            two_link, base, disturbance=lambda t: np.array([1.0, 0.5]) * np.sin(2 * t)
        ),
    }.items():
        ctrl = dp.make_controller(
            "pd", two_link, study.law, study.reference, 0.5, plant=plant, gains=study.gains
        )
        runs[name] = dp.simulate(plant, ctrl, study.reference, 0.5)
        assert plant.unknowns_compiled is (name == "config")
    assert np.abs(runs["config"].q - runs["subclass"].q).max() > 1e-4
    np.testing.assert_allclose(runs["subclass"].q, runs["function"].q, atol=1e-13)
    np.testing.assert_allclose(
        runs["subclass"].lumped_true, runs["function"].lumped_true, atol=1e-10
    )

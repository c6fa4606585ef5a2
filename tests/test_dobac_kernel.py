"""dobac_pin.control.dobac_kernel: the fused step of Controllers 1 and 2 and model-aware
DOBAC is the step composed of the components' compiled equations (rbf_layer,
actor_output, critic_evaluate, actor_update, ...: benchmarks/dobac_kernel.py's
``composed_step``), bit for bit, tick after tick, on the states of closed-loop runs;
and the transposed centres it reads are the actor's."""

from __future__ import annotations

import functools
import importlib.util
import pickle
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin.control.dobac_kernel import derived_params
from dobac_pin.control.state_file import ControllerState
from dobac_pin.exceptions import ConfigError
from dobac_pin.studies import defaults_for

ROOT = Path(__file__).resolve().parents[1]
LOCKS = {"panda": ("panda_finger_joint1", "panda_finger_joint2")}  # 7 joints


@functools.cache
def composed_step():
    """benchmarks/dobac_kernel.py's composed_step (the module loaded once)."""
    spec = importlib.util.spec_from_file_location(
        "dobac_kernel_benchmark", ROOT / "benchmarks" / "dobac_kernel.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.composed_step


def closed_loop(name: str, robot: str, duration: float, **gains):
    """Two controllers of the same configuration and the ticks of a closed-loop run of
    a third (t, q, v, s, s', s'')."""
    arm = dp.load_arm(robot, lock=LOCKS.get(robot, ()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    plant = dp.Plant(arm, settings.plant)
    given = dict(settings.gains)
    if gains:
        given[name] = given.get(name, dp.DobacGains()).replace(**gains)

    def make():
        return dp.make_controller(
            name, arm, settings.law, reference, duration, plant=plant, gains=given
        )

    run = dp.simulate(plant, make(), reference, duration)
    ticks = list(zip(run.t, run.q, run.v, run.s_ref, run.v_ref, run.a_ref, strict=True))
    return make(), make(), ticks


CASES = [
    ("controller1", "ur5", {}),
    ("controller2", "ur5", {}),
    ("dobac_model", "panda", {}),
    ("controller1", "panda", {"critic_shape": "per_joint"}),
    ("dobac_model", "ur5", {"critic_shape": "per_joint"}),
]


@pytest.mark.parametrize(("name", "robot", "gains"), CASES)
@pytest.mark.parametrize("offset", [0.0, 0.5])  # [rad] 0.5: the torque saturates
def test_fused_step_is_the_composed_step_to_the_bit(name, robot, gains, offset):
    """Both steps from the same reset through the same ticks (the reference shifted by
    ``offset``, so that the anti-windup runs too): every entry of the state buffers
    equal after every tick."""
    fused, composed, ticks = closed_loop(name, robot, 0.1, **gains)
    step = composed_step()
    t0, q0, v0, *_ = ticks[0]
    for ctl in (fused, composed):
        ctl.reset(t0, q0, v0)
    clipped = 0
    for t, q, v, s, s_dot, s_ddot in ticks:
        s = s + offset
        for ctl, kernel in ((fused, type(fused).kernel), (composed, step)):
            M = pin.crba(ctl.model, ctl.data, q)
            ctl.model_terms(t, q, v)
            kernel(ctl.P, ctl.X, q, v, s, s_dot, s_ddot, M)
        assert np.array_equal(fused.X, composed.X, equal_nan=True), t
        clipped += not np.array_equal(fused.out[: q.size], fused.u_demand)
    assert (clipped > 0) == (offset > 0)  # the saturation ran where it was meant to


def test_the_derived_tail_is_the_actor_centres_transposed():
    """P ends with the actor's centres (n_nodes, n_in) as (n_in, n_nodes), which a saved
    state leaves out (its parameters are the layout's fields) and a loaded one keeps."""
    ctl, other, _ = closed_loop("controller1", "ur5", 0.01, critic_shape="scalar")
    centres = ctl.own_params("actor_centers")
    n_a, n_in = centres.shape
    tail = ctl.P[ctl.P.size - n_a * n_in :].reshape(n_in, n_a)
    assert np.array_equal(tail, centres.T)
    assert np.array_equal(derived_params(centres), centres.T.ravel())
    state = ControllerState.of(ctl)
    assert sum(a.size for a in state.params.values()) == ctl.params_layout.size
    state.apply(other)
    assert np.array_equal(other.P, ctl.P)


def test_a_controller_whose_P_lacks_the_tail_is_refused():
    """A controller restored with the P of a version without the derived tail (the step
    would read its centres from the wrong entries) raises ConfigError, and a pickled
    one of this version comes back whole."""
    ctl, _, _ = closed_loop("controller2", "ur5", 0.01)
    assert np.array_equal(pickle.loads(pickle.dumps(ctl)).P, ctl.P)
    state = dict(ctl.__dict__)
    state["_P"] = ctl.P[: ctl.P.size - ctl.own_params("actor_centers").size].copy()
    with pytest.raises(ConfigError, match="centres transposed"):
        object.__new__(type(ctl)).__setstate__(state)


@pytest.mark.parametrize("shape", ["scalar", "per_joint"])
@pytest.mark.parametrize("name", ["controller1", "dobac_model"])
@pytest.mark.parametrize("joints", [1, 6])
def test_the_fused_step_equals_the_composed_one_off_the_closed_loop(joints, name, shape):
    """Far from a closed loop's states: one joint or six, one node or two hundred, widths
    at the ends of the doubles (1 / b^2 infinite or zero), random states up to 1e5 (the
    torque saturates, the anti-windup solves), a NaN configuration, the hook's
    feed-forward on: the same bits."""
    arm = dp.load_arm("ur5")
    if joints == 1:
        arm = dp.load_arm("ur5", lock=tuple(arm.joint_names[1:]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    rng = np.random.default_rng(joints)
    nv = arm.nv
    for n_a, width in ((1, 1.0), (200, 1e-200), (7, 1e200)):
        gains = dict(settings.gains)
        gains[name] = gains[name].replace(
            critic_shape=shape,
            actor_rbf=dp.RbfConfig(n_a, width, "random", seed=2),
            critic_rbf=dp.RbfConfig(max(1, n_a // 2), width, "diagonal"),
        )
        pair = [
            dp.make_controller(name, arm, settings.law, reference, 0.1, gains=gains)
            for _ in range(2)
        ]
        for trial in range(4):
            q = np.full(nv, np.nan) if trial == 0 else pin.randomConfiguration(arm.model)
            v = 3 * rng.normal(size=nv)
            s, sd, sdd = rng.normal(size=nv), rng.normal(size=nv), 10 * rng.normal(size=nv)
            X0 = pair[0].X.copy()
            at, size = pair[0]._own_state_at, pair[0].state_layout.size
            X0[at : at + size] = rng.normal(size=size) * 10.0 ** rng.integers(-3, 6)
            if trial == 3:  # the hook's feed-forward torque, switched on
                X0[-nv - 1 : -1], X0[-1] = 100 * rng.normal(size=nv), 1.0
            for ctl, step in zip(pair, (type(pair[0]).kernel, composed_step()), strict=True):
                ctl.X[:] = X0
                M = pin.crba(ctl.model, ctl.data, np.zeros(nv) if trial == 0 else q)
                ctl.model_terms(0.0, q, v)
                step(ctl.P, ctl.X, q, v, s, sd, sdd, M)
            np.testing.assert_array_equal(pair[0].X, pair[1].X, err_msg=f"{n_a} {width} {trial}")

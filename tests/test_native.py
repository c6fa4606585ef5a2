"""The compiled tick loop (dobac_pin.sim.native, the extension dobac_pin.sim._native) as
facts: it is built and on here, it gives the Python tick's numbers bit for bit (every
controller, both arms, ideal and realistic sensing, tables of the hook, continuations,
divergence, progress reports, a degenerate nominal model's error), it is taken where it
can be and left where a run needs Python per tick, and it refuses a Pinocchio it was not
built against."""

from __future__ import annotations

import types
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin import _numba_cache
from dobac_pin.control.registry import REGISTRY, kernel_code
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.sim import native
from dobac_pin.sim.loop import final_state
from dobac_pin.studies import defaults_for

FIELDS = ("t", "q", "v", "tau", "u", "f_hat", "xi_hat", "lumped_true", "value", "wa_norm")


def setup(robot: str, name: str, duration: float):
    """(arm, plant, controller, reference) of ``name`` on the paper's arm or ``robot``."""
    if robot == "paper":
        study = dp.paper_simulation()
        arm = study.load_arm()
        law, gains, plant_config, reference = study.law, study.gains, study.plant, study.reference
    else:
        arm = dp.load_arm(robot)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            settings = defaults_for(arm)
        law, gains, plant_config = settings.law, settings.gains, settings.plant
        reference = settings.build_reference(arm)
    plant = dp.Plant(arm, plant_config)
    ctl = dp.make_controller(name, arm, law, reference, duration, plant=plant, gains=gains)
    return arm, plant, ctl, reference


def both(monkeypatch, run):
    """``run()`` with the compiled loop off, then on: their outcomes."""
    out = []
    for flag in ("0", "1"):
        monkeypatch.setenv(native.ENV, flag)
        out.append(run())
    return out


def assert_same(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.divergence == b.divergence
    assert a.meta == b.meta


def test_the_extension_is_built_and_on_here():
    """CI installs the package as the README says: the extension must have been built
    (it is optional at install, so a build that failed would pass unseen otherwise)."""
    assert native.status() == (True, "on")


def test_status_names_why_it_is_off(monkeypatch):
    monkeypatch.setenv(native.ENV, "0")
    assert native.status() == (False, f"switched off ({native.ENV}=0)")
    monkeypatch.setenv(native.ENV, "1")
    built = types.SimpleNamespace(**vars(native._native))
    built.PINOCCHIO_VERSION = "0.0.1"
    monkeypatch.setattr(native, "_native", built)
    on, why = native.status()
    assert not on and "built against Pinocchio 0.0.1" in why and pin.__version__ in why
    monkeypatch.setattr(native, "_native", None)
    assert not native.status()[0] and "not built" in native.status()[1]


@pytest.mark.parametrize("sensed", [False, True], ids=["ideal", "realistic"])
@pytest.mark.parametrize("robot", ["paper", "ur5"])
@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_controller_gives_the_python_ticks_numbers(monkeypatch, name, robot, sensed):
    sensor = SensorConfig.realistic() if sensed else None

    def run():
        _, plant, ctl, reference = setup(robot, name, 0.3)
        r = dp.simulate(plant, ctl, reference, 0.3, record_every=3, sensor=sensor)
        return r, ctl.X.copy(), np.array(ctl.M), np.array(ctl.data.M), np.array(ctl.data.nle)

    (a, Xa, Ma, Da, Ha), (b, Xb, Mb, Db, Hb) = both(monkeypatch, run)
    assert_same(a, b)
    np.testing.assert_array_equal(Xa, Xb)  # every state and scratch of the controller
    np.testing.assert_array_equal(Ma, Mb)  # the last tick's nominal M, symmetric as pin's
    np.testing.assert_array_equal(Da, Db)  # and what its data holds after the run
    np.testing.assert_array_equal(Ha, Hb)


def test_tables_of_the_hook_and_a_continuation_give_the_same_numbers(monkeypatch):
    """A feed-forward table and a reference correction (the hook), then the run's
    continuation from where it ended (t0, keep="all")."""
    n = 600  # ticks of 0.3 s at 0.5 ms

    def run():
        _, plant, ctl, reference = setup("paper", "controller1", 0.6)
        rng = np.random.default_rng(4)
        FF, DS = rng.normal(size=(n, 2)), 1e-3 * rng.normal(size=(n, 2))
        first = dp.simulate(plant, ctl, reference, 0.3, feedforward=FF, correction=DS)
        q0, v0 = final_state(plant, first)
        again = dp.simulate(plant, ctl, reference, 0.3, t0=0.3, keep="all", q0=q0, v0=v0)
        return first, again

    (a1, a2), (b1, b2) = both(monkeypatch, run)
    assert_same(a1, b1)
    assert_same(a2, b2)


def test_a_diverging_run_stops_at_the_same_tick(monkeypatch):
    def run():
        _, plant, ctl, reference = setup("ur5", "pd", 0.5)
        return dp.simulate(plant, ctl, reference, 0.5, max_velocity=0.05, on_divergence="return")

    a, b = both(monkeypatch, run)
    assert a.divergence is not None
    assert_same(a, b)


def test_progress_is_reported_at_the_same_ticks(monkeypatch):
    def run():
        _, plant, ctl, reference = setup("paper", "controller1", 0.237)
        seen = []
        dp.simulate(plant, ctl, reference, 0.237, progress=lambda d, n: seen.append((d, n)))
        return seen

    a, b = both(monkeypatch, run)
    assert a == b and a[-1][0] == a[-1][1]


@pytest.mark.parametrize("where", ["log", "kernel"])
def test_a_degenerate_nominal_model_raises_the_same_error(monkeypatch, where):
    """A link without inertia makes the nominal M singular: the log's f + d cannot be
    solved for, nor (a run that starts far off its reference, so that the torque
    saturates at once) the law's anti-windup, in the kernel: in the compiled loop as in
    Python, the same error."""

    def run():
        _, plant, _, reference = setup("paper", "pd", 0.1)
        study = dp.paper_simulation()
        bad = study.load_arm()
        bad.model.inertias[2] = pin.Inertia.Zero()
        ctl = dp.make_controller("pd", bad, study.law, reference, 0.1, gains=study.gains)
        far = {"q0": np.array([2.0, -2.0])} if where == "kernel" else {}
        with pytest.raises(dp.ModelError, match="not positive definite") as caught:
            dp.simulate(plant, ctl, reference, 0.1, **far)
        return str(caught.value), caught.traceback[-1].name

    (a, _), (b, raised_in) = both(monkeypatch, run)
    assert a == b
    assert raised_in == "__call__"  # from the compiled loop, where it reported it


class Spy:
    """The extension with its ``run`` counted."""

    def __init__(self, built):
        self.built, self.runs = built, 0

    def __getattr__(self, name):
        return getattr(self.built, name)

    def run(self, *args):
        self.runs += 1
        return self.built.run(*args)


@pytest.mark.parametrize(
    ("options", "compiled"),
    [
        ({}, True),
        ({"sensor": SensorConfig.realistic()}, True),
        ({"monitor": lambda t, q: None}, False),
        ({"sensor": SensorConfig.realistic(), "keep_measured": True}, False),
        ({"fused": False}, False),
    ],
    ids=["ideal", "sensed", "monitor", "kept-measurement", "stepper"],
)
def test_the_loop_is_taken_where_it_can_be(monkeypatch, options, compiled):
    spy = Spy(native._native)
    monkeypatch.setattr(native, "_native", spy)
    _, plant, ctl, reference = setup("paper", "controller1", 0.05)
    dp.simulate(plant, ctl, reference, 0.05, **options)
    assert (spy.runs > 0) == compiled


def test_the_oracle_runs_its_own_model_terms_in_python(monkeypatch):
    """Its terms are the true model's (three Pinocchio calls and Python): not one call the
    loop knows, so its runs take the Python tick."""
    spy = Spy(native._native)
    monkeypatch.setattr(native, "_native", spy)
    _, plant, ctl, reference = setup("paper", "oracle", 0.05)
    dp.simulate(plant, ctl, reference, 0.05)
    assert spy.runs == 0 and ctl.terms_algorithm is None


@pytest.mark.parametrize("name", ["controller1", "dobac_model", "ctc"])
def test_the_benchmarks_replayed_step_is_the_kernels_step(name):
    """CompiledLoop.steps (what benchmarks/controllers.py times) leaves the controller in
    the state the Python calls (crba, model terms, kernel) leave it in, row after row."""
    arm, plant, ctl, reference = setup("ur5", name, 0.05)
    r = dp.simulate(plant, ctl, reference, 0.05)
    Q, V = np.ascontiguousarray(r.q), np.ascontiguousarray(r.v)
    REF = np.ascontiguousarray(np.stack((r.s_ref, r.v_ref, r.a_ref), axis=1))
    loop = native.replay_loop(ctl, plant.stepper(ctl.dt), REF)
    ctl.reset(0.0, Q[0].copy(), V[0].copy())
    loop.steps(Q, V, 0, len(Q))
    compiled = ctl.X.copy()
    ctl.reset(0.0, Q[0].copy(), V[0].copy())
    kernel = type(ctl).kernel
    for k in range(len(Q)):
        M = pin.crba(ctl.model, ctl.data, Q[k])
        if ctl.terms_rows:
            ctl.model_terms(r.t[k], Q[k], V[k])
        kernel(ctl.P, ctl.X, Q[k], V[k], REF[k, 0], REF[k, 1], REF[k, 2], M)
    np.testing.assert_array_equal(compiled, ctl.X)


def test_the_loops_parts_cache_with_the_kernels_they_embed():
    """Each part's C function holds the compiled code it calls (a tick start holds the
    controller's kernel): cached beside native.py alone, an edit of a kernel would leave
    it stale; it caches in the package's folder, one per version of the compiled
    sources (dobac_pin._numba_cache), as the tick starts do."""
    for part in (native._part("stage"), native._part("start", 0)):
        assert Path(part._cache._cache_path).is_relative_to(_numba_cache.FOLDER)


def test_runs_in_threads_give_the_numbers_of_runs_one_after_another(monkeypatch):
    """Controllers on one arm share its Pinocchio data; the loop runs without the GIL, so
    it keeps data of its own: runs side by side in threads (a sweep on a thread pool)
    give what the same runs give one after another."""
    arm = dp.load_arm("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)

    def run(name):
        plant = dp.Plant(arm, settings.plant)
        ctl = dp.make_controller(
            name, arm, settings.law, reference, 0.3, plant=plant, gains=settings.gains
        )
        return dp.simulate(plant, ctl, reference, 0.3)

    names = ["controller1", "ctc", "pd", "dobac_model"]
    alone = [run(name) for name in names]
    with ThreadPoolExecutor(len(names)) as pool:
        side_by_side = list(pool.map(run, names))
    for a, b in zip(alone, side_by_side, strict=True):
        assert_same(a, b)


class GravityCtc(REGISTRY["ctc"].cls):
    """ctc whose model terms are gravity alone: its own model_terms, which a run must call
    every tick, not the nonLinearEffects its parent class declares."""

    calls = 0

    def model_terms(self, t, q, v):
        GravityCtc.calls += 1
        self.terms[0] = pin.computeGeneralizedGravity(self.model, self.data, q)
        return self.terms


def test_a_subclass_with_model_terms_of_its_own_runs_them(monkeypatch):
    spy = Spy(native._native)
    monkeypatch.setattr(native, "_native", spy)
    _, plant, ctl, reference = setup("paper", "ctc", 0.2)
    mine = GravityCtc(ctl.arm, ctl.law, ctl.gains)
    GravityCtc.calls = 0
    result = dp.simulate(plant, mine, reference, 0.2)
    assert spy.runs == 0 and GravityCtc.calls == len(result.t)


def test_a_read_only_feed_forward_table_runs(monkeypatch):
    def run():
        _, plant, ctl, reference = setup("paper", "pd", 0.1)
        FF = np.full((200, 2), 0.5)
        FF.setflags(write=False)
        return dp.simulate(plant, ctl, reference, 0.1, feedforward=FF)

    a, b = both(monkeypatch, run)
    assert_same(a, b)


def test_the_extension_refuses_arrays_smaller_than_what_it_writes():
    """Its own checks, under the Python side's: a log too small for the run's rows, a
    recording step of 0."""
    _, plant, ctl, reference = setup("paper", "pd", 0.05)
    stepper = plant.stepper(ctl.dt)
    REF = np.zeros((100, 3, 2))
    W = np.empty((3, 2))
    code = kernel_code(ctl)
    small = native.compiled_loop(ctl, stepper, code, REF, np.zeros((1, 1)), W, 1, 1e3, None)
    with pytest.raises(ValueError, match="out of bounds"):
        small(0, 100, 0, ctl.dt)
    never = native.compiled_loop(ctl, stepper, code, REF, np.zeros((100, 40)), W, 0, 1e3, None)
    with pytest.raises(ValueError, match="out of range"):
        never(0, 100, 0, ctl.dt)

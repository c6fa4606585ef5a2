"""The learned state as a file: a run saved at T and continued from the file is the run
in one piece, bit for bit; a state that does not fit is refused (StateMismatchError), a
damaged or foreign file too (StateFileError, one line and exit 2 on the command line);
the file holds plain arrays and JSON, never a pickle."""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import zipfile

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.control.layout import LAW_LIMIT, N_LAW_SCALARS
from dobac_pin.control.state_file import ControllerState, model_fingerprint
from dobac_pin.exceptions import ConfigError, StateFileError, StateMismatchError
from dobac_pin.model.loader import builtin_urdf, load_arm, load_urdf
from dobac_pin.reference import RampedSine
from dobac_pin.sim.loop import final_state
from dobac_pin.sim.result import ARRAYS
from dobac_pin.studies.runner import build_run

T = 0.25  # [s]: 500 ticks, long enough for the weights, the observer and the saturation to move


def paper(duration: float = 2 * T, **changes) -> dp.RunSpec:
    spec = dp.paper_simulation().with_duration(duration)
    law = {k: changes.pop(k) for k in ("torque_limits",) if k in changes}
    spec = spec.replace(law=spec.law.replace(**law)) if law else spec
    return with_dobac(spec, **changes) if changes else spec


def with_dobac(spec: dp.RunSpec, **changes) -> dp.RunSpec:
    """The specification with DOBAC's gains (every DOBAC controller's) changed."""
    gains = {
        n: g.replace(**changes) if isinstance(g, dp.DobacGains) else g
        for n, g in spec.gains.items()
    }
    return spec.replace(gains=gains)


def trained(name: str = "controller1", spec: dp.RunSpec | None = None, arm=None):
    """A controller of ``spec`` after one run of T, and its plant and reference."""
    spec = spec or paper()
    arm = arm or spec.load_arm()
    plant, controller, reference = build_run(spec, name, arm)
    dp.simulate(plant, controller, reference, T)
    return plant, controller, reference


@pytest.mark.parametrize("fused", [True, False])
@pytest.mark.parametrize("name", ["controller1", "controller2", "pd", "oracle"])
def test_a_run_saved_at_t_and_continued_from_the_file_is_the_run_in_one_piece(
    tmp_path, name, fused
):
    spec = paper()
    arm = spec.load_arm()
    plant, in_one_go, reference = build_run(spec, name, arm)
    whole = dp.simulate(plant, in_one_go, reference, 2 * T, fused=fused)
    plant, controller, reference = build_run(spec, name, arm)
    first = dp.simulate(plant, controller, reference, T, fused=fused)
    path = ControllerState.of(controller, time=T).save(tmp_path / "state.npz")
    n = first.n
    for key in ARRAYS:  # the first half is the same run (the same start, the same ticks)
        assert np.array_equal(getattr(first, key), getattr(whole, key)[:n]), key
    q, v = final_state(plant, first)  # where the plant ended: the whole run's state at T
    np.testing.assert_array_equal(q, whole.q[n])
    np.testing.assert_array_equal(v, whole.v[n])
    plant, fresh, reference = build_run(spec, name, arm)  # another controller, from the file
    ControllerState.load(path).apply(fresh)
    rest = dp.simulate(plant, fresh, reference, T, t0=T, q0=q, v0=v, keep="all", fused=fused)
    assert rest.n == whole.n - n and rest.start == T and rest.t[0] == whole.t[n]
    for key in ARRAYS:
        assert np.array_equal(getattr(rest, key), getattr(whole, key)[n:]), key
    np.testing.assert_array_equal(fresh.X, in_one_go.X)  # and the controllers end alike
    # and the indices over the continued half are the whole run's over that half
    np.testing.assert_array_equal(
        dp.tracking_indices(rest, T)["Mz"], dp.tracking_indices(whole, T)["Mz"]
    )


def test_a_continued_run_without_the_state_is_not_the_same_run():
    """The check above can fail: continuing from a reset controller (keep="nothing")
    gives another run."""
    spec = paper()
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "controller1", arm)
    whole = dp.simulate(plant, controller, reference, 2 * T)
    n = whole.n // 2
    plant, controller, reference = trained("controller1", spec, arm)
    rest = dp.simulate(plant, controller, reference, T, t0=T, q0=whole.q[n], v0=whole.v[n])
    assert not np.array_equal(rest.tau, whole.tau[n:])


def test_the_file_is_plain_arrays_and_json(tmp_path):
    _, controller, _ = trained()
    path = ControllerState.of(controller, time=T, meta={"note": "x"}).save(tmp_path / "s.npz")
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        for member in names:
            assert member.endswith(".npy")
            assert b"pickle" not in z.read(member)[:256]
    with np.load(path, allow_pickle=False) as z:  # every member loads without pickle
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays.pop("header")))
    assert all(a.dtype == np.float64 for a in arrays.values())
    assert header["controller"] == "controller1" and header["robot"] == "two_link_planar"
    assert header["joint_names"] == ["joint1", "joint2"] and header["time"] == T
    assert header["model"] == model_fingerprint(controller.model)
    assert header["config"]["gains"]["actor_rbf"]["n_nodes"] == 10 and header["meta"] == {
        "note": "x"
    }
    assert ["Wa", [10, 2]] in header["state_layout"]
    assert {
        "state.Wa",
        "state.Wc",
        "state.h",
        "state.x2_hat",
        "params.actor_offset",
        "params.actor_scale",
        "params.actor_centers",
    } <= set(arrays)
    np.testing.assert_array_equal(arrays["state.Wa"], controller.actor.Wa)
    np.testing.assert_array_equal(arrays["state.h"], controller.observer.h)
    np.testing.assert_array_equal(arrays["state.x2_hat"], controller.estimator.x2_hat)


def test_save_then_load_gives_the_state_back(tmp_path):
    _, controller, _ = trained()
    state = ControllerState.of(controller, time=T)
    loaded = ControllerState.load(state.save(tmp_path / "s.npz"))
    assert loaded.header == state.header and loaded.source == str(tmp_path / "s.npz")
    for name, a in state.arrays().items():
        assert np.array_equal(loaded.arrays()[name], a), name
    assert loaded.controller == "controller1" and loaded.time == T


def test_a_state_that_is_not_finite_is_not_saved(tmp_path):
    _, controller, _ = trained()
    controller.actor.Wa[0, 0] = np.nan
    with pytest.raises(ConfigError, match="not finite"):
        ControllerState.of(controller).save(tmp_path / "s.npz")
    assert not (tmp_path / "s.npz").exists()


def limits_of(state: ControllerState) -> np.ndarray:
    """The law's effort-limit row of a state's law_params (after the scalars)."""
    nv = state.header["nv"]
    return state.law_params[N_LAW_SCALARS + LAW_LIMIT * nv :][:nv]


@pytest.mark.parametrize("robot", ["two_link_planar", "double_pendulum"])
def test_infinite_effort_limits_are_saved_and_loaded(tmp_path, robot):
    """torque_limits=False (--no-torque-limits), or a URDF without effort limits
    (double_pendulum): the limits are +inf, a legitimate state that saves and loads."""
    spec = paper(torque_limits=False) if robot == "two_link_planar" else paper()
    arm = load_arm(robot)
    _, controller, _ = trained(spec=spec, arm=arm)
    state = ControllerState.of(controller, time=T)
    assert np.all(limits_of(state) == np.inf)
    loaded = ControllerState.load(state.save(tmp_path / "s.npz"))
    assert np.all(limits_of(loaded) == np.inf)
    _, fresh, _ = build_run(spec, "controller1", arm)
    loaded.apply(fresh)
    np.testing.assert_array_equal(fresh.X, controller.X)


@pytest.mark.parametrize(
    "where, value",
    [
        ("weight", np.inf),
        ("weight", -np.inf),
        ("weight", 1e300),
        ("limit", np.nan),
        ("limit", -np.inf),
        ("gain", np.inf),
    ],
)
def test_a_nan_or_an_infinity_other_than_a_limit_is_not_saved(tmp_path, where, value):
    _, controller, _ = trained()
    state = ControllerState.of(controller)
    if where == "weight":
        state.state["Wa"][0, 0] = value
    elif where == "limit":
        limits_of(state)[0] = value
    else:
        state.law_params[0] = value  # k1
    with pytest.raises(ConfigError, match="not finite"):
        state.save(tmp_path / "s.npz")
    assert not (tmp_path / "s.npz").exists()


# --- a state that does not fit ----------------------------------------------------------


def mismatch(state: ControllerState, controller) -> StateMismatchError:
    with pytest.raises(StateMismatchError) as info:
        state.apply(controller)
    return info.value


def test_another_controller_kind_is_refused():
    _, controller, _ = trained("controller1")
    state = ControllerState.of(controller)
    _, other, _ = build_run(paper(), "controller2", paper().load_arm())
    err = mismatch(state, other)
    assert (err.what, err.saved, err.current) == ("the controller", "controller1", "controller2")
    _, pd, _ = build_run(paper(), "pd", paper().load_arm())
    assert mismatch(state, pd).what == "the controller"


def test_another_arm_is_refused():
    _, controller, _ = trained()
    state = ControllerState.of(controller)
    arm = dp.load_builtin("single_link")
    spec = dp.paper_payload().with_duration(2 * T)
    _, other, _ = build_run(spec, "controller1", arm)
    err = mismatch(state, other)
    assert err.what == "the arm" and (err.saved, err.current) == ("two_link_planar", "single_link")
    assert "two_link_planar" in str(err) and "single_link" in str(err)


def test_another_nominal_model_is_refused(tmp_path):
    """The same arm's name and joints, another link mass: the fingerprint differs."""
    urdf = builtin_urdf("two_link_planar").read_text()
    first = urdf.index('<mass value="')
    end = urdf.index('"', first + len('<mass value="'))
    changed = urdf[:first] + '<mass value="1.234' + urdf[end:]
    (tmp_path / "arm.urdf").write_text(changed)
    arm = load_urdf(tmp_path / "arm.urdf", name="two_link_planar")
    _, controller, _ = trained()
    _, other, _ = build_run(paper(), "controller1", arm)
    err = mismatch(ControllerState.of(controller), other)
    assert err.what.startswith("the nominal model's fingerprint")


@pytest.mark.parametrize(
    "rbf, what",
    [
        (dp.RbfConfig(20, 1.0, "random", 0), "the config's gains.actor_rbf.n_nodes"),
        (dp.RbfConfig(10, 1.0, "random", 1), "the config's gains.actor_rbf.seed"),
        (dp.RbfConfig(10, 1.0, "diagonal", 0), "the config's gains.actor_rbf.layout"),
        (dp.RbfConfig(10, 2.0, "random", 0), "the config's gains.actor_rbf.width"),
    ],
)
def test_another_rbf_layout_is_refused(rbf, what):
    _, controller, _ = trained()
    spec = paper(actor_rbf=rbf)
    _, other, _ = build_run(spec, "controller1", spec.load_arm())
    assert mismatch(ControllerState.of(controller), other).what == what


def test_another_config_is_refused():
    _, controller, _ = trained()
    spec = paper(ka3=50.0)
    _, other, _ = build_run(spec, "controller1", spec.load_arm())
    err = mismatch(ControllerState.of(controller), other)
    assert (err.what, err.saved, err.current) == ("the config's gains.ka3", 5.0, 50.0)


def test_a_changed_layout_or_parameter_is_refused_even_with_the_config_the_same():
    """A state edited to another layout (or parameters) than its config says."""
    _, controller, _ = trained()
    state = ControllerState.of(controller)
    _, other, _ = build_run(paper(), "controller1", paper().load_arm())
    bad = ControllerState(
        {**state.header, "state_layout": [["Wa", [11, 2]]]},
        state.law_params,
        state.law_state,
        state.params,
        state.state,
    )
    assert mismatch(bad, other).what == "the state layout"
    centres = state.params["actor_centers"] + 0.1
    bad = ControllerState(
        state.header,
        state.law_params,
        state.law_state,
        {**state.params, "actor_centers": centres},
        state.state,
    )
    assert mismatch(bad, other).what == "the parameter actor_centers"
    law = state.law_params.copy()
    law[-1] += 0.1  # the home configuration of the last joint
    bad = ControllerState(state.header, law, state.law_state, state.params, state.state)
    assert mismatch(bad, other).what == "the law's home configuration of joint2"


def test_the_mismatch_error_keeps_its_facts_through_pickling():
    err = StateMismatchError("f.npz", "the arm", "a", "b")
    again = pickle.loads(pickle.dumps(err))
    assert (again.source, again.what, again.saved, again.current) == ("f.npz", "the arm", "a", "b")
    assert str(again) == str(err)


# --- what a state brings ----------------------------------------------------------------


def test_a_state_brings_its_actor_normalisation_to_another_reference():
    """Transfer: a controller built for another reference takes the saved offset and
    scale (the weights are a function of the normalised input), and its actor's RBF
    layer mirrors them; the observer and the estimator are left as they are."""
    _, controller, _ = trained()
    state = ControllerState.of(controller)
    spec = paper().replace(reference=RampedSine(amplitude=(0.3, 0.4), omega=(2.0,)))
    _, other, _ = build_run(spec, "controller1", spec.load_arm())
    assert not np.array_equal(other.own_params("actor_scale"), state.params["actor_scale"])
    h = other.observer.h.copy()
    state.apply(other, part="learned")
    for key in ("actor_offset", "actor_scale"):
        np.testing.assert_array_equal(other.own_params(key), state.params[key])
    np.testing.assert_array_equal(other.actor.rbf.offset, state.params["actor_offset"])
    np.testing.assert_array_equal(other.actor.rbf.scale, state.params["actor_scale"])
    np.testing.assert_array_equal(other.actor.Wa, controller.actor.Wa)
    np.testing.assert_array_equal(other.critic.Wc, controller.critic.Wc)
    np.testing.assert_array_equal(other.observer.h, h)
    x = np.array([0.1, -0.2, 0.3, 0.4])  # the same features, so the same f_hat
    np.testing.assert_array_equal(other.actor.features(x), controller.actor.features(x))


def test_only_the_learned_parameters_can_be_set():
    _, controller, _ = trained()
    with pytest.raises(ConfigError, match="fixed at construction"):
        controller.set_learned_params({"actor_centers": np.zeros((10, 4))})
    with pytest.raises(ConfigError, match="part"):
        ControllerState.of(controller).apply(controller, part="weights")


def test_restart_keeps_the_weights_and_restarts_the_observer_and_estimator():
    _, controller, _ = trained()
    Wa, Wc = controller.actor.Wa.copy(), controller.critic.Wc.copy()
    assert np.any(Wa) and np.any(Wc)
    v0 = np.array([0.5, -0.25])
    controller.restart(0.0, np.zeros(2), v0)
    np.testing.assert_array_equal(controller.actor.Wa, Wa)
    np.testing.assert_array_equal(controller.critic.Wc, Wc)
    np.testing.assert_array_equal(
        controller.observer.h, -controller.gains.observer_bandwidth * v0
    )  # xi_hat = 0
    np.testing.assert_array_equal(controller.estimator.x2_hat, v0)
    controller.reset(0.0, np.zeros(2), v0)
    assert not np.any(controller.actor.Wa) and not np.any(controller.critic.Wc)


def test_the_final_state_needs_every_tick_of_a_run_that_did_not_diverge():
    plant, controller, reference = build_run(paper(), "pd", paper().load_arm())
    sparse = dp.simulate(plant, controller, reference, T, record_every=2)
    with pytest.raises(ConfigError, match="every control tick"):
        final_state(plant, sparse)
    with pytest.raises(ConfigError, match="every control tick"):
        final_state(plant, dp.simulate(plant, controller, reference, T).decimated(2))
    gone = dp.simulate(plant, controller, reference, T, max_velocity=1e-3, on_divergence="return")
    with pytest.raises(ConfigError, match="diverged"):
        final_state(plant, gone)


def test_a_start_off_the_tick_grid_and_an_unknown_keep_are_refused():
    plant, controller, reference = build_run(paper(), "controller1", paper().load_arm())
    with pytest.raises(ConfigError, match="t0"):
        dp.simulate(plant, controller, reference, T, t0=1e-4)
    with pytest.raises(ConfigError, match="t0"):
        dp.simulate(plant, controller, reference, T, t0=-1.0)
    with pytest.raises(ConfigError, match="keep"):
        dp.simulate(plant, controller, reference, T, keep="weights")


# --- damaged and foreign files ----------------------------------------------------------


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> bytes:
    _, controller, _ = trained()
    path = tmp_path_factory.mktemp("state") / "good.npz"
    return ControllerState.of(controller, time=T).save(path).read_bytes()


def arrays_of(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def rewritten(arrays: dict, **changes) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **(arrays | changes))
    return buffer.getvalue()


def spoiled_header(good: bytes, change) -> bytes:
    arrays = arrays_of(good)
    header = json.loads(str(arrays["header"]))
    change(header)
    return rewritten(arrays, header=np.array(json.dumps(header)))


def resealed(good: bytes, change) -> bytes:
    """``good`` with ``change(header, arrays)`` applied and its checksum computed again,
    as the module docstring specifies it (SHA-256 of the header's canonical JSON without
    the checksum, then each array's name, shape and bytes, by name): an edit that only a
    check of the values can catch."""
    arrays = arrays_of(good)
    header = json.loads(str(arrays.pop("header")))
    change(header, arrays)
    plain = {k: v for k, v in header.items() if k != "checksum"}
    digest = hashlib.sha256(json.dumps(plain, sort_keys=True, separators=(",", ":")).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name], dtype=float)
        digest.update(f"{name} {a.shape}".encode())
        digest.update(a.tobytes())
    header["checksum"] = digest.hexdigest()
    return rewritten(arrays, header=np.array(json.dumps(header)))


def set_array(name: str, index, value):
    def change(header, arrays):
        arrays[name] = arrays[name].copy()
        arrays[name][index] = value

    return change


def test_a_resealed_file_loads_so_the_checks_below_are_of_the_values(tmp_path, good):
    path = tmp_path / "s.npz"
    path.write_bytes(resealed(good, lambda h, a: h.update(meta={"edited": True})))
    assert ControllerState.load(path).meta == {"edited": True}


def cases(good: bytes):
    arrays = arrays_of(good)
    wa = arrays["state.Wa"].copy()
    wa[0, 0] += 1e-9
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    without = {k: v for k, v in arrays.items() if k != "state.Wa"}
    return {
        "empty": (b"", "empty"),
        "not an archive": (b"not a state\n", "not an .npz archive"),
        "truncated": (good[: len(good) // 2], "damaged|not an .npz"),
        "a flipped byte": (bytes(flipped), "damaged|checksum"),
        "an edited weight": (rewritten(arrays, **{"state.Wa": wa}), "checksum"),
        "a missing array": (rewritten(without), "misses the arrays state.Wa"),
        "another shape": (rewritten(arrays, **{"state.Wa": wa[:5]}), "state.Wa"),
        "ints": (rewritten(arrays, **{"state.Wa": wa.astype(int)}), "state.Wa"),
        "a pickled array": (
            rewritten(arrays, **{"state.Wa": np.array([{"a": 1}], dtype=object)}),
            "pickled",
        ),
        "no header": (rewritten({k: v for k, v in arrays.items() if k != "header"}), "no header"),
        "bad JSON": (rewritten(arrays, header=np.array("{not json")), "not valid JSON"),
        "another format": (spoiled_header(good, lambda h: h.update(format="x")), "format"),
        "a later version": (spoiled_header(good, lambda h: h.update(version=99)), "version 99"),
        "no robot": (spoiled_header(good, lambda h: h.pop("robot")), "no 'robot'"),
        "a bad layout": (spoiled_header(good, lambda h: h.update(state_layout="Wa")), "layout"),
        "joints for nv": (spoiled_header(good, lambda h: h.update(joint_names=["a"])), "joints"),
        "an edited header": (spoiled_header(good, lambda h: h.update(time=99.0)), "checksum"),
        "an edited config": (
            spoiled_header(good, lambda h: h["config"].update(ka3=50.0)),
            "checksum",
        ),
        "version 1": (
            spoiled_header(good, lambda h: h.update(version=1)),
            "version 1, whose checksum did not cover the header.*save the state",
        ),
        "a NaN weight": (
            resealed(good, set_array("state.Wa", (0, 0), np.nan)),
            "state.Wa is not finite",
        ),
        "a huge weight": (
            resealed(good, set_array("state.Wa", (0, 0), 1e300)),
            "state.Wa is not finite",
        ),
        "an infinite gain": (
            resealed(good, set_array("law_params", 0, np.inf)),
            "law_params is not finite",
        ),
        "a NaN parameter": (
            resealed(good, set_array("params.actor_scale", 0, np.nan)),
            "params.actor_scale is not finite",
        ),
        "a NaN time": (resealed(good, lambda h, a: h.update(time=float("nan"))), "time"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "empty",
        "not an archive",
        "truncated",
        "a flipped byte",
        "an edited weight",
        "a missing array",
        "another shape",
        "ints",
        "a pickled array",
        "no header",
        "bad JSON",
        "another format",
        "a later version",
        "no robot",
        "a bad layout",
        "joints for nv",
        "an edited header",
        "an edited config",
        "version 1",
        "a NaN weight",
        "a huge weight",
        "an infinite gain",
        "a NaN parameter",
        "a NaN time",
    ],
)
def test_a_damaged_or_foreign_file_is_refused(tmp_path, good, case):
    data, match = cases(good)[case]
    path = tmp_path / "state.npz"
    path.write_bytes(data)
    with pytest.raises(StateFileError, match=match) as info:
        ControllerState.load(path)
    assert info.value.path == str(path)
    assert isinstance(info.value, dp.FileFormatError)


def test_a_result_file_or_no_file_is_refused(tmp_path):
    plant, controller, reference = build_run(paper(), "pd", paper().load_arm())
    result = dp.simulate(plant, controller, reference, T)
    with pytest.raises(StateFileError, match="result file, not a controller state"):
        ControllerState.load(result.save(tmp_path / "run.npz"))
    with pytest.raises(StateFileError, match="no file"):
        ControllerState.load(tmp_path / "missing.npz")
    with pytest.raises(StateFileError, match="folder"):
        ControllerState.load(tmp_path)


def test_the_command_line_refuses_a_bad_state_in_one_line(tmp_path, good, capsys):
    (tmp_path / "bad.npz").write_bytes(good[:100])
    (tmp_path / "good.npz").write_bytes(good)
    base = ["simulate", "--duration", "0.5", "--quiet", "--controllers", "dobac"]
    for extra in (
        ["--robot", "two_link_planar", "--initial-state", str(tmp_path / "bad.npz")],
        ["--robot", "single_link", "--initial-state", str(tmp_path / "good.npz")],
        [
            "--robot",
            "two_link_planar",
            "--dt",
            "1e-3",
            "--initial-state",
            str(tmp_path / "good.npz"),
        ],
    ):
        assert main([*base, *extra, "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("dobac-pin: error:") and "\n" not in err and "Traceback" not in err
        assert not (tmp_path / "out").exists()  # refused before anything ran

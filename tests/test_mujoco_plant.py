"""dobac_pin.plant.mujoco_plant: the MuJoCo plant is the Pinocchio plant's arm, with the
same unknowns, integrated by MuJoCo; runs, results and the command line work on it."""

from __future__ import annotations

import dataclasses
import gc
import json
import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError, Friction, Payload, PlantConfig, SinusoidalDisturbance
from dobac_pin.cli import main
from dobac_pin.model import builtin_urdf
from dobac_pin.plant import make_plant
from dobac_pin.plant.mujoco_plant import MujocoModelError, MujocoPlant
from dobac_pin.studies import RunSpec, defaults_for
from dobac_pin.studies.runner import build_run, run, run_batch

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
ARMS = {"two_link_planar": (), "single_link": (), "ur5": (), "panda": PANDA_FINGERS}
DT = 5e-4  # [s]


@pytest.fixture(scope="module", params=list(ARMS))
def arm(request) -> dp.Arm:
    return dp.load_arm(request.param, lock=ARMS[request.param])


# Viscous and smoothed Coulomb friction, a disturbance with phase and offset, every joint.
UNKNOWNS = PlantConfig(
    friction=Friction(viscous=(0.8,), coulomb=(0.3,), smoothing=0.05),
    disturbance=SinusoidalDisturbance(amplitude=(1.5,), omega=(2.0,), phase=(0.3,), offset=(0.1,)),
)


def random_state(arm: dp.Arm, rng) -> tuple[np.ndarray, np.ndarray]:
    """A configuration within the joint limits (+-pi where there are none) and a velocity."""
    lo, hi = arm.position_limits()
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    coords = rng.uniform(lo, hi) - arm.angles(arm.q_home)
    return arm.configuration(coords), rng.normal(0.0, 1.0, arm.nv)


def mujoco_terms(plant: MujocoPlant, q, v) -> tuple[np.ndarray, np.ndarray]:
    """mj_fullM and qfrc_bias at (q, v), in Pinocchio's joint order."""
    m, d = plant.mj_model, mujoco.MjData(plant.mj_model)
    plant.layout.to_mujoco(q, v, d)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    dofs = plant.layout.dofs
    return M[np.ix_(dofs, dofs)], d.qfrc_bias[dofs]


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


# --- The same arm ----------------------------------------------------------------------------


def test_mass_matrix_and_bias_equal_pinocchio(arm, rng):
    """mj_fullM = crba and qfrc_bias = rnea(q, v, 0) to 1e-8 relative at random states
    (measured: ~1e-15)."""
    plant = MujocoPlant(arm)
    data = arm.model.createData()
    for _ in range(20):
        q, v = random_state(arm, rng)
        M, bias = mujoco_terms(plant, q, v)
        M_pin = pin.crba(arm.model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert relative(M, M_pin) < 1e-8
        assert relative(bias, pin.rnea(arm.model, data, q, v, np.zeros(arm.nv))) < 1e-8
        np.testing.assert_allclose(plant.mass_matrix(q), M, rtol=0, atol=0)


BOX = (0.02, 0.03, 0.04, 0.002, -0.001, 0.003)  # [kg m^2] ixx, iyy, izz, ixy, ixz, iyz
POINT = (0.0,) * 6  # a point mass: a singular inertia


@pytest.mark.parametrize(
    "robot, frame, inertia",
    [
        ("ur5", "tool0", BOX),
        ("panda", "panda_hand_tcp", BOX),
        ("two_link_planar", "tool", BOX),
        ("single_link", "tip", POINT),
    ],
)
def test_payloads_are_where_pinocchio_attaches_them(robot, frame, inertia, rng):
    """A payload with an offset and an inertia of its own (or none), on a frame past fixed
    (and, on Panda, locked) joints: MuJoCo's M(q) and bias equal the Pinocchio plant's."""
    arm = dp.load_arm(robot, lock=ARMS[robot])
    payload = Payload(1.3, frame, offset=(0.02, -0.03, 0.05), inertia=inertia)
    config = PlantConfig(payloads=(payload,))
    plant, ref = MujocoPlant(arm, config), dp.Plant(arm, config)
    for _ in range(10):
        q, v = random_state(arm, rng)
        M, bias = mujoco_terms(plant, q, v)
        assert relative(M, ref.mass_matrix(q)) < 1e-8
        assert relative(bias, pin.rnea(ref.model, ref.data, q, v, np.zeros(arm.nv))) < 1e-8
    assert relative(plant.mass_matrix(q), dp.Plant(arm).mass_matrix(q)) > 1e-3  # it weighs


def test_acceleration_is_aba_with_the_same_unknowns(arm, rng):
    """MuJoCo's qacc with friction (viscous as damping, Coulomb through the callback) and
    the disturbance equals ABA on the Pinocchio plant with the same unknowns; the inverse
    dynamics inverts it."""
    config = UNKNOWNS
    plant, ref = MujocoPlant(arm, config), dp.Plant(arm, config)
    limit = plant.effort_limit
    for _ in range(10):
        t = float(rng.uniform(0, 10))
        q, v = random_state(arm, rng)
        tau = rng.uniform(-0.5, 0.5, arm.nv) * np.where(np.isfinite(limit), limit, 10.0)
        a = plant.acceleration(t, q, v, tau)
        np.testing.assert_allclose(
            a, ref.acceleration(t, q, v, tau), rtol=1e-9, atol=1e-9 * np.abs(a).max()
        )
        np.testing.assert_allclose(
            plant.inverse_dynamics(t, q, v, a), tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max()
        )


def test_actuators_saturate_at_the_effort_limits():
    """A torque beyond the URDF's effort limits is what MuJoCo's actuators apply clipped,
    as the Pinocchio plant clips it; with torque_limits=False, not at all."""
    arm = dp.load_builtin("two_link_planar")
    u = np.array([500.0, -80.0])  # limits 200 and 50 N m
    for limits, applied in ((True, [200.0, -50.0]), (False, [500.0, -80.0])):
        config = PlantConfig(torque_limits=limits)
        steppers = [MujocoPlant(arm, config).stepper(DT), dp.Plant(arm, config).stepper(DT)]
        for stepper in steppers:
            stepper.load(arm.q_home, np.zeros(2))
            a0 = stepper.advance(0.0, u)
            np.testing.assert_allclose(stepper.tau, applied)
        np.testing.assert_allclose(*(s.q for s in steppers), atol=1e-12)
        assert a0 is not None


def replay(arm: dp.Arm, stepper, torques, q0, v0) -> tuple[np.ndarray, np.ndarray]:
    """The open-loop trajectory (q after each tick, the acceleration at each tick start)."""
    stepper.load(q0, v0)
    qs, accs = [], []
    for k, u in enumerate(torques):
        accs.append(stepper.advance(k * DT, u).copy())
        qs.append(stepper.q.copy())
    return np.array(qs), np.array(accs)


def feedforward(arm: dp.Arm, config: PlantConfig, duration: float = 1.0) -> np.ndarray:
    """The torques that would keep the arm on a small sine about home (RNEA on the
    Pinocchio plant's model, plus its unknowns), one per tick: replayed open loop, the arm
    stays near it for a second, inside its joint limits."""
    plant = dp.Plant(arm, config)
    out = []
    for k in range(round(duration / DT)):
        t = k * DT
        s = 0.1 * np.sin(3.0 * t) * np.ones(arm.nv)
        sd = 0.3 * np.cos(3.0 * t) * np.ones(arm.nv)
        sdd = -0.9 * np.sin(3.0 * t) * np.ones(arm.nv)
        out.append(plant.inverse_dynamics(t, arm.configuration(s), sd, sdd))
    return np.array(out)


def test_open_loop_replay_agrees_to_a_micro_radian(arm):
    """A torque trajectory replayed open loop for 1 s with RK4 at 0.5 ms on both engines,
    with every unknown on: the configurations agree to 1e-6 rad (measured: ~1e-13), the
    logged accelerations to 1e-6 relative, and the arm stayed within its joint limits."""
    config = UNKNOWNS
    torques = feedforward(arm, config)
    q0, v0 = arm.q_home.copy(), 0.3 * np.ones(arm.nv)
    q_pin, a_pin = replay(arm, dp.Plant(arm, config).stepper(DT), torques, q0, v0)
    q_mj, a_mj = replay(arm, MujocoPlant(arm, config).stepper(DT), torques, q0, v0)
    assert np.abs(q_mj - q_pin).max() < 1e-6
    assert relative(a_mj, a_pin) < 1e-6
    lo, hi = arm.position_limits()
    angles = np.array([arm.angles(q) for q in q_pin])
    assert np.all(angles > lo) and np.all(angles < hi)
    assert np.abs(angles - arm.angles(q0)).max() > 0.05  # it moved


def test_implicitfast_converges_to_rk4_at_first_order():
    """implicitfast is a first-order method: halving its step about halves its distance
    to the RK4 trajectory (open loop, 1 s, the paper's friction and disturbance)."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    torques = feedforward(arm, study.plant)
    q0, v0 = arm.q_home.copy(), np.zeros(2)
    exact, _ = replay(arm, MujocoPlant(arm, study.plant).stepper(DT), torques, q0, v0)
    errors = []
    for substeps in (1, 2, 4):
        config = dataclasses.replace(study.plant, substeps=substeps)
        plant = MujocoPlant(arm, config, integrator="implicitfast")
        q, _ = replay(arm, plant.stepper(DT), torques, q0, v0)
        errors.append(np.abs(q - exact).max())
    assert errors[0] > 1e-8
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 1.6 < coarse / fine < 2.5


def test_continuous_joints_map_to_hinges(rng):
    """Pinocchio's (cos, sin) of a continuous joint is one MuJoCo hinge angle: a state
    goes there and back unchanged, and the dynamics agree."""
    arm = dp.load_arm("double_pendulum_continuous")
    assert arm.nq == 2 * arm.nv
    plant = MujocoPlant(arm, UNKNOWNS)
    stepper = plant.stepper(DT)
    ref = dp.Plant(arm, UNKNOWNS)
    for _ in range(5):
        q, v = random_state(arm, rng)
        stepper.load(q, v)
        plant.layout.from_mujoco(stepper.d, stepper.q, stepper.v)
        np.testing.assert_allclose(stepper.q, q, atol=1e-15)
        a = plant.acceleration(0.3, q, v, np.ones(2))
        np.testing.assert_allclose(
            a, ref.acceleration(0.3, q, v, np.ones(2)), rtol=1e-9, atol=1e-12
        )
    torques = feedforward(arm, UNKNOWNS)
    q_pin, _ = replay(arm, ref.stepper(DT), torques, arm.q_home, np.ones(2))
    q_mj, _ = replay(arm, plant.stepper(DT), torques, arm.q_home, np.ones(2))
    assert np.abs(q_mj - q_pin).max() < 1e-6


def test_a_nan_torque_makes_the_state_nan():
    """MuJoCo would zero every control and go on; the plant lets the loop see it."""
    arm = dp.load_builtin("two_link_planar")
    stepper = MujocoPlant(arm).stepper(DT)
    stepper.load(arm.q_home, np.zeros(2))
    assert np.all(np.isnan(stepper.advance(0.0, np.array([np.nan, 1.0]))))
    assert np.all(np.isnan(stepper.q)) and np.all(np.isnan(stepper.v))


@pytest.mark.parametrize("limits", [True, False])
def test_a_torque_beyond_mujocos_limit_is_not_zeroed(limits, tmp_path, monkeypatch, capfd):
    """u = 2e10 (> mjMAXVAL, 1e10): MuJoCo would zero every control, warn on stdout and
    write MUJOCO_LOG.TXT. Limited, the plant saturates it as the Pinocchio plant does (the
    same step); unlimited, the state is NaN (the Pinocchio plant's diverges)."""
    monkeypatch.chdir(tmp_path)
    arm = dp.load_builtin("two_link_planar")
    config = PlantConfig(torque_limits=limits)
    u = np.array([2e10, 0.0])
    plant = MujocoPlant(arm, config)
    stepper = plant.stepper(DT)
    stepper.load(arm.q_home, np.zeros(2))
    a = stepper.advance(0.0, u)
    if limits:
        pin_stepper = dp.Plant(arm, config).stepper(DT)
        pin_stepper.load(arm.q_home, np.zeros(2))
        np.testing.assert_allclose(a, pin_stepper.advance(0.0, u), rtol=1e-9)
        np.testing.assert_allclose(stepper.tau, pin_stepper.tau)
        np.testing.assert_allclose(stepper.v, pin_stepper.v, rtol=1e-9)
        np.testing.assert_allclose(plant.acceleration(0.0, arm.q_home, np.zeros(2), u), a)
    else:
        assert np.all(np.isnan(a)) and np.all(np.isnan(stepper.q)) and np.all(np.isnan(stepper.v))
        assert stepper.tau[0] == 2e10
        assert np.all(np.isnan(plant.acceleration(0.0, arm.q_home, np.zeros(2), u)))
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err and not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_mujocos_warnings_while_stepping_are_the_plants_notes(tmp_path, monkeypatch, capfd):
    """A warning MuJoCo raises inside a step (here a bad control, forced past the plant's
    own check) is kept in the plant's notes, not printed or logged to a file."""
    monkeypatch.chdir(tmp_path)
    arm = dp.load_builtin("two_link_planar")
    plant = MujocoPlant(arm)
    stepper = plant.stepper(DT)
    integrate = stepper._integrate

    def bad_control(m, d):
        d.ctrl[0] = np.inf
        mujoco.mj_forward(m, d)
        integrate(m, d)

    stepper._integrate = bad_control
    stepper.load(arm.q_home, np.zeros(2))
    stepper.advance(0.0, np.zeros(2))
    assert any("CTRL" in note for note in plant.mujoco_notes)
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err and not (tmp_path / "MUJOCO_LOG.TXT").exists()


# --- Closed loop ---------------------------------------------------------------------------


def test_paper_simulation_matches_the_pinocchio_plant():
    """The paper's simulation (4 s here; docs/engines.md has the 40 s) with MuJoCo's RK4:
    Controllers 1 and 2, pd and the oracle within 1e-6 of the Pinocchio plant's Mz (the
    issue asks 1 %; measured ~1e-14, the oracle's too: it reads the truth from the
    Pinocchio model, which MuJoCo's equals). The results record the engine."""
    study = dp.paper_simulation().with_duration(4.0)
    arm = study.load_arm()
    pin_run = run(study, arm=arm, workers=1)
    mj_run = run(study.replace(engine="mujoco"), arm=arm, workers=1)
    for name in study.controllers:
        mz_pin, mz_mj = pin_run.records[name]["Mz"], mj_run.records[name]["Mz"]
        np.testing.assert_allclose(mz_mj, mz_pin, rtol=1e-6)
        assert mj_run.results[name].meta["engine"] == "mujoco"
        assert mj_run.results[name].meta["mujoco_integrator"] == "RK4"
        assert pin_run.results[name].meta["engine"] == "pinocchio"


def test_build_run_picks_the_engine_and_the_oracle_reads_its_truth():
    spec = dp.paper_simulation().replace(engine="mujoco", mujoco_integrator="implicitfast")
    arm = spec.load_arm()
    plant, oracle, _ = build_run(spec, "oracle", arm)
    assert isinstance(plant, MujocoPlant) and plant.integrator == "implicitfast"
    assert oracle.truth is plant
    other = MujocoPlant(arm, spec.plant)
    with pytest.raises(ConfigError, match="another plant"):
        dp.simulate(other, oracle, spec.build_reference(arm), 0.01)


def test_result_files_and_figures_of_a_mujoco_run(tmp_path):
    """Saved, loaded, drawn and reported as any run: the file keeps the engine."""
    arm = dp.load_arm("ur5")
    spec = defaults_for(arm).replace(engine="mujoco", duration=0.5, controllers=("dobac", "pd"))
    outcome = run(spec, arm=arm, out_dir=tmp_path, workers=1)
    loaded = dp.SimulationResult.load(tmp_path / outcome.records["dobac"]["file"])
    assert loaded.meta["engine"] == "mujoco"
    assert np.all(np.isfinite(loaded.lumped_true))
    from dobac_pin.viz.plots import standard_figures

    standard_figures(outcome.results, tmp_path, window=0.25)
    assert (tmp_path / "tracking.png").stat().st_size > 10_000


# --- Refusals --------------------------------------------------------------------------------


def test_bad_engines_and_combinations_are_refused():
    spec = dp.paper_simulation()
    with pytest.raises(ConfigError, match="engine"):
        spec.replace(engine="bullet")
    with pytest.raises(ConfigError, match="mujoco_integrator"):
        spec.replace(engine="mujoco", mujoco_integrator="rk4")
    with pytest.raises(ConfigError, match="engine = 'mujoco' only"):
        spec.replace(mujoco_integrator="implicitfast")
    euler = dataclasses.replace(spec.plant, integrator="euler")
    with pytest.raises(ConfigError, match="Pinocchio plant's integrator"):
        spec.replace(engine="mujoco", plant=euler)
    arm = spec.load_arm()
    with pytest.raises(ConfigError, match="Pinocchio plant's integrator"):
        MujocoPlant(arm, euler)
    with pytest.raises(ConfigError, match="batched rollouts"):
        run_batch([spec.replace(engine="mujoco")], "pd", arm)
    assert type(make_plant(arm, spec.plant)) is dp.Plant


def test_an_arm_mujoco_cannot_build_is_refused_with_the_reason():
    string = dp.load_arm(builtin_urdf("single_link").read_text(), name="from_string")
    with pytest.raises(MujocoModelError, match="URDF file"):
        MujocoPlant(string)
    # A link inertia that is not positive definite: Pinocchio takes it, MuJoCo does not.
    with pytest.raises(MujocoModelError, match="finger_lower_link"):
        MujocoPlant(dp.load_arm("finger_edu"))
    # A payload inertia no rigid body has is refused by Payload itself, on either engine
    # (tests/test_payload.py): not a MuJoCo error.
    inertia = (0.01, 0.01, 0.03, 0.0, 0.0, 0.0)  # 0.01 + 0.01 < 0.03
    with pytest.raises(ConfigError, match="A \\+ B >= C") as info:
        Payload(1.0, "tip", inertia=inertia)
    assert not isinstance(info.value, MujocoModelError)


def test_another_arm_than_the_urdf_is_refused():
    """The plant checks that MuJoCo's arm is Pinocchio's: a model edited after loading
    (here a heavier link) is not the URDF's, and is refused naming a joint."""
    arm = dp.load_arm("ur5")
    inertia = arm.model.inertias[3]
    arm.model.inertias[3] = pin.Inertia(2 * inertia.mass, inertia.lever, inertia.inertia)
    with pytest.raises(MujocoModelError, match="joint '.*' .*differs from Pinocchio's"):
        MujocoPlant(arm)


def test_the_control_callback_is_shared_and_given_back():
    """A control callback set by someone else still serves their MjData, and is MuJoCo's
    again once no MuJoCo plant needs its own."""
    calls = []

    def theirs(m, d):
        calls.append(d)

    gc.collect()
    mujoco.set_mjcb_control(theirs)
    try:
        plant = MujocoPlant(dp.load_builtin("single_link"), UNKNOWNS)
        stepper = plant.stepper(DT)
        stepper.load(plant.arm.q_home, np.zeros(1))
        stepper.advance(0.0, np.zeros(1))
        assert not calls  # the plant's own data went to the plant's law
        m = plant.mj_model
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        assert calls and calls[-1] is d
        del plant, stepper
        gc.collect()
        assert mujoco.get_mjcb_control() is theirs
    finally:
        mujoco.set_mjcb_control(None)


# --- The command line ------------------------------------------------------------------------


def test_simulate_on_mujoco(tmp_path, capsys):
    """`dobac-pin simulate --robot ur5 --engine mujoco`: metrics, results, figures, the
    report and the Meshcat playback pages, as on the Pinocchio plant."""
    out = tmp_path / "ur5"
    argv = [
        "simulate",
        "--robot",
        "ur5",
        "--engine",
        "mujoco",
        "--duration",
        "0.5",
        "--controllers",
        "dobac,pd",
        "--quiet",
        "--out",
        str(out),
        "--html",
        str(out / "play"),
    ]
    assert main(argv) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["engine"] == {
        "name": "mujoco",
        "integrator": "RK4",
        "version": mujoco.__version__,
        "substeps": 1,
    }
    assert (
        f"engine mujoco {mujoco.__version__}, integrator RK4" in (out / "report.html").read_text()
    )
    for name, record in metrics["runs"].items():
        assert dp.SimulationResult.load(out / record["file"]).meta["engine"] == "mujoco"
        assert f'"{name}"' in (out / "play" / "playback.html").read_text()  # a run of the page
    assert (out / "tracking.png").stat().st_size > 10_000
    assert "play/playback.html" in (out / "report.html").read_text()
    assert "ur5" in capsys.readouterr().out


def test_toml_selects_the_engine(tmp_path):
    from dobac_pin.studies.toml import apply_toml, load_toml

    path = tmp_path / "run.toml"
    path.write_text('[simulation]\nengine = "mujoco"\nmujoco_integrator = "implicitfast"\n')
    spec = apply_toml(dp.paper_simulation(), load_toml(path))
    assert (spec.engine, spec.mujoco_integrator) == ("mujoco", "implicitfast")
    path.write_text('[simulation]\nengine = "physx"\n')
    with pytest.raises(ConfigError, match="engine"):
        apply_toml(dp.paper_simulation(), load_toml(path))


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--mujoco-integrator", "implicitfast"], "engine = 'mujoco' only"),
        (["--engine", "mujoco", "--robot", "finger_edu"], "finger_lower_link"),
        (["--engine", "bullet"], "--engine"),
        (["--engine", "mujoco", "--mujoco-integrator", "rk45"], "--mujoco-integrator"),
    ],
)
def test_bad_engine_options_are_one_line_exit_2(tmp_path, capsys, extra, fragment):
    robot = [] if "--robot" in extra else ["--robot", "two_link_planar"]
    argv = [
        "simulate",
        *robot,
        *extra,
        "--duration",
        "0.1",
        "--quiet",
        "--out",
        str(tmp_path / "out"),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's choices
            code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and fragment in err
    assert not (tmp_path / "out").exists()


def test_sweep_on_mujoco_runs_point_by_point(tmp_path, capsys):
    argv = [
        "sweep",
        "--robot",
        "single_link",
        "--engine",
        "mujoco",
        "--grid",
        "payload=0,0.5",
        "--duration",
        "0.5",
        "--controllers",
        "pd",
        "--quiet",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "sweep"),
    ]
    assert main(argv) == 0
    lines = (tmp_path / "sweep" / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2 and all("Mz" in json.loads(line)["result"] for line in lines)
    capsys.readouterr()


def test_run_spec_is_the_default_engine():
    assert (RunSpec().engine, RunSpec().mujoco_integrator) == ("pinocchio", "RK4")


def test_the_benchmark_writes_its_json(tmp_path):
    """benchmarks/mujoco_plant.py (quick, costs only) runs and writes what it says; no
    timing is asserted."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "mujoco_plant.py"
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(script), "--quick", "--no-agreement", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert set(data["plant_step_us"]["us"]) == {
        "pinocchio_rk4",
        "mujoco_rk4",
        "mujoco_implicitfast",
        "mujoco_euler",
    }
    assert set(data["tick_us"]["us"]) == {
        "pinocchio_fused",
        "pinocchio_stepper",
        "mujoco_rk4",
        "mujoco_implicitfast",
    }
    assert all(v > 0 for v in data["plant_step_us"]["us"].values())
    assert data["tick_us"]["ratio"]["pinocchio_fused"] == 1.0
    assert data["machine"]["mujoco"] == mujoco.__version__


def test_the_config_is_fixed_and_a_dropped_plant_takes_its_callback_entry_with_it():
    """A MuJoCo plant's config is fixed at construction, as the Pinocchio plant's (its
    model is compiled once, from it); another config is another plant, whose model has
    the payload, and a plant that goes takes its control-callback entry with it."""
    import gc

    from dobac_pin.plant import mujoco_callback

    arm = dp.load_builtin("single_link")
    plant = MujocoPlant(arm, UNKNOWNS)
    with pytest.raises(AttributeError, match="config is fixed at construction"):
        plant.config = dataclasses.replace(UNKNOWNS, payloads=(Payload(0.5, "tip"),))
    entries = len(mujoco_callback.HANDLERS)
    heavy = MujocoPlant(arm, dataclasses.replace(UNKNOWNS, payloads=(Payload(0.5, "tip"),)))
    assert heavy.mj_model is not plant.mj_model
    assert len(mujoco_callback.HANDLERS) == entries + 1
    q, v = arm.q_home, np.array([0.4])
    expected = dp.Plant(arm, heavy.config).acceleration(0.2, q, v, np.array([1.0]))
    np.testing.assert_allclose(heavy.acceleration(0.2, q, v, np.array([1.0])), expected, rtol=1e-9)
    del heavy
    gc.collect()
    assert len(mujoco_callback.HANDLERS) == entries


def test_mujocos_notes_on_the_urdf_are_kept_not_printed(tmp_path, monkeypatch, capfd):
    """double_pendulum's joints have equal lower and upper limits, which MuJoCo ignores and
    warns about: the note is kept on the plant, not printed or logged to a file."""
    monkeypatch.chdir(tmp_path)
    plant = MujocoPlant(dp.load_arm("double_pendulum"))
    assert any("equal lower and upper limits" in note for note in plant.mujoco_notes)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    out, err = capfd.readouterr()
    assert "limit ignored" not in out + err

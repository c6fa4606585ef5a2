"""dobac_pin.plant.mujoco_plant from an MJCF file: the arm's joints matched by name, the
plant's motors and unknowns, the MJCF's own physics kept, its gap to the Pinocchio model
measured (a warning, the results' meta, the oracle refused above 1e-8); RunSpec, TOML, the
command line and the arena take it."""

from __future__ import annotations

import json
import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError, Payload, PlantConfig
from dobac_pin.cli import main
from dobac_pin.model import builtin_urdf
from dobac_pin.plant.mujoco_plant import (
    SAME_ARM_TOLERANCE,
    MujocoModelError,
    MujocoModelGapWarning,
    MujocoPlant,
)
from dobac_pin.studies.runner import build_run, run

SHORT = 1.0  # [s] the closed-loop runs here
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def saved_mjcf(tmp_path, robot: str = "two_link_planar") -> str:
    """The MJCF MuJoCo itself saves after loading the shipped URDF (mj_saveLastXML; its
    URDF defaults fuse the fixed tool link into link2)."""
    path = tmp_path / f"{robot}_saved.xml"
    m = mujoco.MjModel.from_xml_path(str(builtin_urdf(robot)))
    mujoco.mj_saveLastXML(str(path), m)
    return str(path)


def spec_mjcf(tmp_path, arm: dp.Arm, **compiler) -> str:
    """The arm's URDF through MjSpec and to_xml, every link a body (fusestatic off), geoms
    and meshes deleted (none to find), ``compiler`` settings applied."""
    spec = mujoco.MjSpec.from_file(str(arm.urdf))
    robot = arm.name
    spec.compiler.fusestatic = False
    for name, value in compiler.items():
        setattr(spec.compiler, name, value)
    for element in (*spec.geoms, *spec.meshes):
        spec.delete(element)
    path = tmp_path / f"{robot}_spec.xml"
    path.write_text(spec.to_xml())
    return str(path)


def edited(tmp_path, source: str, name: str, old: str, new: str) -> str:
    """``source`` with ``old`` replaced by ``new`` (exactly once), written as ``name``."""
    text = open(source).read()
    assert text.count(old) == 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return str(path)


def heavier(tmp_path) -> str:
    """The saved MJCF with link2 10 % heavier (0.484 -> 0.5324 kg)."""
    return edited(tmp_path, saved_mjcf(tmp_path), "heavy.xml", 'mass="0.484"', 'mass="0.5324"')


def cli(argv, capsys) -> tuple[int, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code
    return code, capsys.readouterr().err


# --- The same arm from MuJoCo's own MJCF ---------------------------------------------------


def test_mujocos_own_mjcf_of_the_urdf_gives_the_urdf_paths_mz(tmp_path):
    """The paper's simulation (1 s) on the MJCF MuJoCo saves from the URDF: dobac and pd
    give the URDF path's Mz to 1e-9 relative; the gap is rounding, and recorded."""
    study = (
        dp.paper_simulation()
        .with_duration(SHORT)
        .replace(engine="mujoco", controllers=("dobac", "pd"))
    )
    arm = study.load_arm()
    path = saved_mjcf(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MujocoModelGapWarning)  # none for the same arm
        urdf, mjcf = (
            run(study, arm=arm, workers=1),
            run(study.replace(mujoco_model=path), arm=arm, workers=1),
        )
    for name in study.controllers:
        np.testing.assert_allclose(mjcf.records[name]["Mz"], urdf.records[name]["Mz"], rtol=1e-9)
        meta = mjcf.results[name].meta
        assert meta["mujoco_model"] == path and meta["mujoco_model_gap"] < 1e-12
        assert "mujoco_model" not in urdf.results[name].meta


def test_locked_joints_of_the_mjcf_are_welded_as_on_the_urdf_path(tmp_path, rng):
    """Panda with its fingers locked: the MJCF's finger joints are welded where the reduced
    model has them (each finger where Pinocchio's frame is, at random states). MuJoCo
    writes 6 significant digits (quat="0.707107 0.707107 0 0"): its file of Panda is
    ~2e-6 off the URDF, and warned about."""
    arm = dp.load_arm("panda", lock=PANDA_FINGERS)
    path = spec_mjcf(
        tmp_path, arm, inertiafromgeom=mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    )
    with pytest.warns(MujocoModelGapWarning, match="differ by"):
        plant = MujocoPlant(arm, mjcf=path)
    assert 1e-6 < plant.model_gap < 1e-5 and not plant.model_is_truth
    m = plant.mj_model
    assert {m.joint(i).name for i in range(m.njnt)} == set(arm.joint_names)
    d, data = mujoco.MjData(m), arm.model.createData()
    for _ in range(3):
        q = arm.q_home + rng.uniform(-0.3, 0.3, arm.nv)
        plant.layout.to_mujoco(q, np.zeros(arm.nv), d)
        mujoco.mj_kinematics(m, d)
        pin.framesForwardKinematics(arm.model, data, q)
        for finger in ("panda_leftfinger", "panda_rightfinger"):
            placement = data.oMf[arm.model.getFrameId(finger)]
            np.testing.assert_allclose(d.body(finger).xpos, placement.translation, atol=1e-5)
            np.testing.assert_allclose(
                d.body(finger).xmat.reshape(3, 3), placement.rotation, atol=1e-5
            )


def test_the_plant_replaces_the_mjcfs_actuators_and_passive_forces(tmp_path, rng):
    """An MJCF with its own position servos, damping, stiffness, frictionloss, gravity
    compensation, a keyframe and a sensor gives the same accelerations as the plain one:
    the plant's motors and the config's unknowns replace them."""
    plain = saved_mjcf(tmp_path)
    text = open(plain).read()
    text = text.replace(
        '<joint name="joint2"', '<joint name="joint2" damping="5" stiffness="3" frictionloss="1"'
    ).replace('<body name="link2"', '<body name="link2" gravcomp="1"')
    extras = (
        '<actuator><position name="servo" joint="joint1" kp="100"/></actuator>'
        '<sensor><actuatorfrc actuator="servo"/></sensor>'
        '<keyframe><key name="home" qpos="0.1 0.2" ctrl="0.3"/></keyframe></mujoco>'
    )
    busy = tmp_path / "busy.xml"
    busy.write_text(text.replace("</mujoco>", extras))
    config = dp.paper_simulation().plant
    arm = dp.load_arm("two_link_planar")
    a, b = MujocoPlant(arm, config, mjcf=plain), MujocoPlant(arm, config, mjcf=str(busy))
    for _ in range(5):
        q, v, tau = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-10, 10, 2)
        np.testing.assert_allclose(
            b.acceleration(0.3, q, v, tau), a.acceleration(0.3, q, v, tau), rtol=1e-12, atol=1e-12
        )
    assert b.mj_model.nu == 2 and b.mj_model.nkey == 0 and b.mj_model.nsensor == 0


# --- Payloads --------------------------------------------------------------------------------


def test_payloads_sit_at_the_mjcfs_body_or_site_of_the_frame(tmp_path):
    """A payload at "tool": on the MJCF body "tool", or at a site "tool" (the saved file
    fused the tool link away), the plant is Pinocchio's with the payload attached; with
    neither it is refused."""
    arm = dp.load_arm("two_link_planar")
    config = PlantConfig(
        payloads=(
            Payload(1.5, "tool", offset=(0.1, 0.0, 0.0), inertia=(0.01, 0.02, 0.02, 0.0, 0.0, 0.0)),
        )
    )
    body = spec_mjcf(tmp_path, arm)
    saved = saved_mjcf(tmp_path)
    site = edited(
        tmp_path,
        saved,
        "site.xml",
        '<frame pos="1 0 0"/>',
        '<site name="tool" pos="1 0 0" euler="0 0 0"/>',
    )
    for path in (body, site):
        plant = MujocoPlant(arm, config, mjcf=path)
        assert plant.model_gap < 1e-12, path
    with pytest.raises(MujocoModelError, match="payload frame = 'tool'.*neither a body nor a site"):
        MujocoPlant(arm, config, mjcf=saved)


# --- Another arm -----------------------------------------------------------------------------


def test_a_heavier_link_runs_warns_records_the_gap_and_refuses_the_oracle(tmp_path):
    """link2 10 % heavier in the MJCF: the runs go on against that arm, the plant warns
    with the gap (0.1 relative, in the bias forces), the results' meta records it, and the
    oracle, whose truth is the Pinocchio model, is refused."""
    path = heavier(tmp_path)
    study = (
        dp.paper_simulation()
        .with_duration(SHORT)
        .replace(engine="mujoco", mujoco_model=path, controllers=("dobac", "pd"))
    )
    arm = study.load_arm()
    with pytest.warns(MujocoModelGapWarning, match=r"heavy\.xml .*differ by 0\.1 relative"):
        outcome = run(study, arm=arm, workers=1)
    for name in study.controllers:
        assert outcome.records[name]["Mz"][0] > 0 and "error" not in outcome.records[name]
        np.testing.assert_allclose(outcome.results[name].meta["mujoco_model_gap"], 0.1, rtol=1e-6)
    with pytest.warns(MujocoModelGapWarning):
        plant, oracle, reference = build_run(study, "oracle", arm)
    assert plant.model_gap > SAME_ARM_TOLERANCE and not plant.model_is_truth
    with pytest.raises(ConfigError, match="oracle.*another arm.*differ by 0.1"):
        dp.simulate(plant, oracle, reference, SHORT)


def test_the_oracle_is_refused_on_the_command_line_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--mjcf",
        heavier(tmp_path),
        "--duration",
        "0.1",
        "--quiet",
        "--out",
        str(out),
    ]
    code, err = cli(argv, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "leave the oracle out" in err
    assert not out.exists()
    code, err = cli([*argv, "--controllers", "pd"], capsys)
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    meta = dp.SimulationResult.load(out / metrics["runs"]["pd"]["file"]).meta
    assert meta["engine"] == "mujoco" and meta["mujoco_model_gap"] == pytest.approx(0.1)
    engine = metrics["engine"]  # what readers of metrics.json and report.html see
    assert (engine["name"], engine["model"]) == ("mujoco", heavier(tmp_path))
    assert engine["model_gap"] == meta["mujoco_model_gap"]
    assert f"model {engine['model']} (gap 0.1)" in (out / "report.html").read_text()


# --- Refusals --------------------------------------------------------------------------------


def test_joint_names_that_do_not_match_are_refused_naming_them(tmp_path):
    arm = dp.load_arm("two_link_planar")
    saved = saved_mjcf(tmp_path)
    renamed = edited(tmp_path, saved, "renamed.xml", 'name="joint2"', 'name="elbow"')
    with pytest.raises(
        MujocoModelError,
        match="joint 'joint2'.*not a joint of .*renamed.xml.*its joints: joint1, elbow",
    ):
        MujocoPlant(arm, mjcf=renamed)
    extra = edited(
        tmp_path,
        saved,
        "extra.xml",
        '<frame pos="1 0 0"/>',
        '<body name="slider" pos="1 0 0"><joint name="slide" type="slide"/>'
        '<inertial pos="0 0 0" mass="0.1" diaginertia="1e-3 1e-3 1e-3"/></body>',
    )
    with pytest.raises(
        MujocoModelError, match="joint 'slide'.*has MuJoCo joints the arm does not have"
    ):
        MujocoPlant(arm, mjcf=extra)
    slide = edited(
        tmp_path, saved, "kind.xml", '<joint name="joint2"', '<joint name="joint2" type="slide"'
    )
    with pytest.raises(MujocoModelError, match="joint 'joint2'.*Pinocchio has a hinge"):
        MujocoPlant(arm, mjcf=slide)


def test_joint_names_that_do_not_match_are_one_line_exit_2(tmp_path, capsys):
    renamed = edited(tmp_path, saved_mjcf(tmp_path), "renamed.xml", 'name="joint2"', 'name="elbow"')
    out = tmp_path / "out"
    code, err = cli(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--mjcf",
            renamed,
            "--duration",
            "0.1",
            "--quiet",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "joint 'joint2'" in err and "elbow" in err
    assert not out.exists()


def test_bad_mjcf_files_are_refused_in_python_and_toml(tmp_path):
    from dobac_pin.studies.toml import apply_toml, load_toml

    saved = saved_mjcf(tmp_path)
    spec = dp.paper_simulation()
    with pytest.raises(ConfigError, match="engine = 'mujoco' only"):
        spec.replace(mujoco_model=saved)
    with pytest.raises(ConfigError, match="does not exist"):
        spec.replace(engine="mujoco", mujoco_model=str(tmp_path / "none.xml"))
    with pytest.raises(ConfigError, match="is a folder"):
        spec.replace(engine="mujoco", mujoco_model=str(tmp_path))
    with pytest.raises(ConfigError, match="root element is <robot>"):
        spec.replace(engine="mujoco", mujoco_model=str(builtin_urdf("two_link_planar")))
    toml = tmp_path / "run.toml"
    toml.write_text(f'[simulation]\nmujoco_model = "{saved}"\n')  # implies the engine
    chosen = apply_toml(spec, load_toml(toml))
    assert (chosen.engine, chosen.mujoco_model) == ("mujoco", saved)
    toml.write_text("[simulation]\nmujoco_model = 3\n")
    with pytest.raises(ConfigError, match="mujoco_model"):
        apply_toml(spec, load_toml(toml))


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--mjcf"], "--mjcf"),  # no file given
        (["--mjcf", "MISSING"], "does not exist"),
        (["--mjcf", "SAVED", "--engine", "pinocchio"], "engine = 'mujoco' only"),
        (["--mjcf", "TEXT"], "is not an XML file"),
    ],
)
def test_bad_mjcf_options_are_one_line_exit_2(tmp_path, capsys, extra, fragment):
    text = tmp_path / "notes.xml"
    text.write_text("these are not XML\n")
    files = {
        "MISSING": str(tmp_path / "none.xml"),
        "SAVED": saved_mjcf(tmp_path),
        "TEXT": str(text),
    }
    out = tmp_path / "out"
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        *[files.get(x, x) for x in extra],
        "--duration",
        "0.1",
        "--quiet",
        "--out",
        str(out),
    ]
    code, err = cli(argv, capsys)
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and fragment in err
    assert not out.exists()


# --- The arena -------------------------------------------------------------------------------

TINY = [
    "--duration",
    "0.4",
    "--controllers",
    "pd,dobac",
    "--conditions",
    "ideal,realistic_mismatch",
    "--no-encoder",
    "--workers",
    "1",
    "--no-show",
    "--quiet",
]


def test_the_arena_runs_on_an_mjcf_and_refuses_arms_it_does_not_model(tmp_path, capsys):
    """--mjcf on the paper's arm (the tool a body: the mismatch condition's payload sits
    there): every cell carries the file and gives the URDF path's Mz; arms whose joints the
    MJCF lacks are refused before anything runs."""
    path = spec_mjcf(tmp_path, dp.load_arm("two_link_planar"))
    cells = {}
    for name, extra in (("urdf", ["--engine", "mujoco"]), ("mjcf", ["--mjcf", path])):
        out = tmp_path / name
        code, err = cli(
            ["arena", "--out", str(out), "--arms", "two_link_planar", *extra, *TINY], capsys
        )
        assert code == 0, err
        records = map(json.loads, (out / "arena.jsonl").read_text().splitlines())
        cells[name] = {(r["params"]["condition"], r["params"]["controller"]): r for r in records}
    assert set(cells["mjcf"]) == set(cells["urdf"]) and len(cells["mjcf"]) == 4
    for cell, record in cells["mjcf"].items():
        assert record["params"]["mjcf"] == path and record["params"]["engine"] == "mujoco"
        np.testing.assert_allclose(
            record["result"]["Mz"],
            cells["urdf"][cell]["result"]["Mz"],
            rtol=1e-9,
            err_msg=str(cell),
        )
    out = tmp_path / "all"
    code, err = cli(["arena", "--out", str(out), "--mjcf", path, *TINY], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "cannot be the arena's single_link" in err and "--arms" in err
    assert not out.exists()


def test_sweep_takes_mjcf(tmp_path, capsys):
    """`dobac-pin sweep --mjcf FILE`: every point's plant from the file (point by point, as
    any MuJoCo sweep): the heavier link's Mz, not the URDF's."""
    mz = {}
    for name, extra in (("urdf", ["--engine", "mujoco"]), ("heavy", ["--mjcf", heavier(tmp_path)])):
        out = tmp_path / name
        code, err = cli(
            [
                "sweep",
                "--robot",
                "two_link_planar",
                *extra,
                "--grid",
                "disturbance=0.5,1",
                "--duration",
                "0.2",
                "--controllers",
                "pd",
                "--quiet",
                "--workers",
                "1",
                "--out",
                str(out),
            ],
            capsys,
        )
        assert code == 0, err
        lines = map(json.loads, (out / "results.jsonl").read_text().splitlines())
        mz[name] = {line["params"]["disturbance"]: line["result"]["Mz"] for line in lines}
    assert set(mz["heavy"]) == set(mz["urdf"]) == {0.5, 1.0}
    for point, value in mz["heavy"].items():
        assert np.abs(np.subtract(value, mz["urdf"][point])).max() > 1e-3 * np.max(value)


def test_a_sweep_checks_its_payload_frame_in_the_mjcf_before_running(tmp_path, capsys):
    """The grid's payload frame must be a body or site of the MJCF: refused in one line
    before the first point (it used to fail every point at run time, exit 1)."""
    out = tmp_path / "sweep"
    code = main(
        [
            "sweep",
            "--robot",
            "two_link_planar",
            "--duration",
            "0.3",
            "--controllers",
            "pd",
            "--grid",
            "payload=0,5",
            "--mjcf",
            saved_mjcf(tmp_path),
            "--quiet",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "tool" in err
    assert not out.exists()


def test_the_gap_warning_is_said_once_for_all_the_runs(tmp_path, capsys):
    """Each run builds its own plant, and each plant measures the gap; the command says
    it once (stderr and metrics.json), not once per controller plus the check's."""
    import json as _json

    out = tmp_path / "o"
    code = main(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--duration",
            "0.2",
            "--quiet",
            "--controllers",
            "pd,dob,ctc",
            "--mjcf",
            heavier(tmp_path),
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 0 and err.count("is not two_link_planar's Pinocchio model") == 1
    recorded = _json.loads((out / "metrics.json").read_text())["warnings"]
    assert sum("Pinocchio model" in w["message"] for w in recorded) == 1

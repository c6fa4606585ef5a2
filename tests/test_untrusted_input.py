"""Hostile input, round three (issue 23): files that expand, outputs over inputs, limits
that episodes escape, files that hang, TOML without bounds, giant names, control
characters in paths. Each class is refused in Python by a specific exception and on the
command line by one line on standard error, exit status 2, nothing written and nothing
lost."""

from __future__ import annotations

import io
import json
import os
import threading
import tracemalloc
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin import _validation
from dobac_pin._validation import SizeLimitError, WorkLimitError, check_paths, file_identity
from dobac_pin.cli.app import main
from dobac_pin.control.state_file import ControllerState, _checksum
from dobac_pin.exceptions import (
    MAX_NAME_CHARS,
    ConfigError,
    FileFormatError,
    ModelError,
    ResultFileError,
    StateFileError,
    StateMismatchError,
    one_line,
    shown,
)
from dobac_pin.io import npz_members
from dobac_pin.model.loader import builtin_urdf
from dobac_pin.plant.mjcf_files import check_mjcf_files
from dobac_pin.studies.episodes import EPISODE_STEPS, Learning, check_episodes
from dobac_pin.studies.runner import build_run
from dobac_pin.studies.toml import load_toml
from dobac_pin.studies.toml_bounds import MAX_TOML_DEPTH, nesting_depth
from dobac_pin.viz.tables import NAME_CHARS, metrics_table

SHORT = ["--robot", "two_link_planar", "--duration", "0.2", "--controllers", "controller1"]


def cli(argv, capsys) -> tuple[int, str, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse
            code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def refused(code: int, err: str, *words: str) -> None:
    """Exit 2, exactly one line on standard error, no traceback, each of ``words`` in it."""
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err and err.startswith("dobac-pin: error: ")
    for word in words:
        assert word in err, (word, err)


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A short run's result and learned state (controller1, two_link_planar)."""
    root = tmp_path_factory.mktemp("made")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(
            ["simulate", *SHORT, "--quiet", "--out", str(root / "run")]
            + ["--save-state", str(root / "state.npz")]
        )
    assert code == 0
    return root


def rewritten_state(src: Path, dst: Path, header_change=None, arrays_change=None) -> Path:
    """The state at ``src`` with its header and arrays changed, its checksum recomputed."""
    with np.load(src) as z:
        header = json.loads(str(z["header"]))
        arrays = {k: z[k] for k in z.files if k != "header"}
    header.pop("checksum")
    if header_change:
        header_change(header)
    if arrays_change:
        arrays_change(arrays)
    text = json.dumps({**header, "checksum": _checksum(header, arrays)})
    np.savez_compressed(dst, header=text, **arrays)
    return dst


def expanding_state(made, tmp_path, shape=(1500, 1000)) -> Path:
    """A state whose layout declares (and stores, compressed) a weight of ``shape``."""

    def layout(header):
        header["state_layout"] = [
            [n, list(shape)] if n == "Wa" else [n, s] for n, s in header["state_layout"]
        ]

    def arrays(a):
        a["state.Wa"] = np.zeros(shape)

    return rewritten_state(made / "state.npz", tmp_path / "big_state.npz", layout, arrays)


def peak_bytes(call) -> tuple[int, BaseException | None]:
    """The peak of Python's allocations [bytes] during ``call()``, and what it raised."""
    tracemalloc.start()
    try:
        call()
        error = None
    except BaseException as exc:  # noqa: BLE001 - returned to the test
        error = exc
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak, error


# --- 1. Archives that expand -------------------------------------------------------------


def test_a_state_that_declares_a_large_array_is_refused_before_its_data_is_read(made, tmp_path):
    path = expanding_state(made, tmp_path)  # 12 MB declared, a few kB on disk
    assert path.stat().st_size < 200_000
    members = npz_members(path)
    assert members["state.Wa"].shape == (1500, 1000) and members["state.Wa"].nbytes == 12e6
    spec = dp.paper_simulation().with_duration(0.2)
    _, controller, _ = build_run(spec, "controller1", spec.load_arm())
    peak, error = peak_bytes(lambda: ControllerState.load(path, like=controller))
    assert isinstance(error, StateMismatchError) and "state layout" in str(error)
    assert peak < 2e6  # the 12 MB were never read


def test_an_archive_over_the_memory_budget_is_refused_before_it_expands(
    made, tmp_path, monkeypatch
):
    path = expanding_state(made, tmp_path)
    monkeypatch.setenv("DOBAC_PIN_MAX_MEMORY", "4M")
    peak, error = peak_bytes(lambda: ControllerState.load(path))
    assert isinstance(error, StateFileError) and "over the memory budget" in str(error)
    assert peak < 2e6
    result = tmp_path / "big_result.npz"
    with np.load(made / "run" / "controller1.npz") as z:
        arrays = {k: z[k] for k in z.files}
    np.savez_compressed(result, **{**arrays, "t": np.zeros(1_000_000)})
    with pytest.raises(ResultFileError, match="over the memory budget"):
        dp.SimulationResult.load(result)


def test_a_result_whose_declared_shape_does_not_fit_its_run_is_refused_unread(made, tmp_path):
    with np.load(made / "run" / "controller1.npz") as z:
        arrays = {k: z[k] for k in z.files}
    path = tmp_path / "big_result.npz"
    np.savez_compressed(path, **{**arrays, "q": np.zeros((1500, 1000))})
    peak, error = peak_bytes(lambda: dp.SimulationResult.load(path))
    assert isinstance(error, ResultFileError) and "(1500, 1000)" in str(error)
    assert peak < 2e6


def test_a_member_whose_header_disagrees_with_its_size_is_refused(made, tmp_path):
    """An .npy header declaring more than its member holds is refused before numpy reads
    its count of elements from the stream."""
    path = tmp_path / "lying.npz"
    with np.load(made / "run" / "controller1.npz") as z:
        arrays = {k: z[k] for k in z.files}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, a in arrays.items():
            buffer = io.BytesIO()
            if name == "q":  # the header says a million rows, the data are the run's
                header = {"descr": "<f8", "fortran_order": False, "shape": (10**6, 2)}
                np.lib.format.write_array_header_1_0(buffer, header)
                buffer.write(np.ascontiguousarray(a).tobytes())
            else:
                np.lib.format.write_array(buffer, a)
            archive.writestr(f"{name}.npy", buffer.getvalue())
    with pytest.raises(FileFormatError, match=r"declares float64 of shape \(1000000, 2\)"):
        dp.SimulationResult.load(path)


def test_the_command_line_refuses_expanding_files_in_one_line(made, tmp_path, capsys):
    big_state = expanding_state(made, tmp_path)
    out = tmp_path / "out"
    code, _, err = cli(["simulate", *SHORT, "--initial-state", big_state, "--out", out], capsys)
    refused(code, err, "state layout")
    assert not out.exists()
    with np.load(made / "run" / "controller1.npz") as z:
        arrays = {k: z[k] for k in z.files}
    big = tmp_path / "big.npz"
    np.savez_compressed(big, **{**arrays, "q": np.zeros((1500, 1000))})
    code, _, err = cli(["play", big, "--html", tmp_path / "p.html"], capsys)
    refused(code, err, "(1500, 1000)")
    assert not (tmp_path / "p.html").exists()


# --- 2. States that pass their checksum but make no sense ---------------------------------


def zero_scale(made, tmp_path) -> Path:
    def arrays(a):
        a["params.actor_scale"] = np.zeros_like(a["params.actor_scale"])

    return rewritten_state(made / "state.npz", tmp_path / "zero.npz", None, arrays)


def test_a_learned_normalisation_is_held_to_its_rbf_layers_rule(made, tmp_path):
    spec = dp.paper_simulation().with_duration(0.2)
    _, controller, _ = build_run(spec, "controller1", spec.load_arm())
    state = ControllerState.load(zero_scale(made, tmp_path))  # its checksum holds
    with pytest.raises(StateFileError, match=r"actor_scale = .* finite and > 0"):
        state.apply(controller)
    for bad in (np.zeros(4), np.full(4, -1.0), np.full(4, np.inf), np.ones(3)):
        with pytest.raises(ConfigError, match="actor_scale"):
            controller.set_learned_params({"actor_scale": bad})
    with pytest.raises(ConfigError, match="actor_offset"):
        controller.set_learned_params({"actor_offset": np.full(4, np.nan)})
    controller.set_learned_params({"actor_scale": np.full(4, 2.0)})  # a sound one is taken
    assert np.all(controller.own_params("actor_scale") == 2.0)


def test_the_command_line_refuses_a_nonsensical_state_before_the_run(made, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = cli(
        ["simulate", *SHORT, "--initial-state", zero_scale(made, tmp_path), "--out", out],
        capsys,
    )
    refused(code, err, "actor_scale")
    assert not out.exists()


# --- 3. Outputs onto the run's own outputs or inputs ---------------------------------------


@pytest.mark.parametrize("target", ["controller1.npz", "report.html", "metrics.json"])
def test_html_onto_the_runs_own_outputs_is_refused_before_the_first_tick(tmp_path, capsys, target):
    out = tmp_path / "out"
    code, _, err = cli(["simulate", *SHORT, "--out", out, "--html", out / target], capsys)
    refused(code, err, "--html", "would replace each other")
    assert not out.exists()


def test_html_onto_the_input_urdf_is_refused_and_the_urdf_kept(tmp_path, capsys):
    mine = tmp_path / "mine.urdf"
    mine.write_text(builtin_urdf("two_link_planar").read_text())
    before = mine.read_bytes()
    link = tmp_path / "link.html"
    link.symlink_to(mine)
    argv = ["simulate", "--robot", mine, "--duration", "0.2", "--controllers", "controller1"]
    for target in (mine, link, tmp_path / "sub" / ".." / "mine.urdf"):
        code, _, err = cli([*argv, "--out", tmp_path / "out", "--html", target], capsys)
        refused(code, err, "--robot", "would overwrite it")
        assert mine.read_bytes() == before and not (tmp_path / "out").exists()


def test_play_refuses_a_playback_over_its_result_or_the_folders_report(made, capsys):
    result = made / "run" / "controller1.npz"
    before = result.read_bytes()
    code, _, err = cli(["play", result, "--html", result], capsys)
    refused(code, err, "RESULT")
    code, _, err = cli(["play", result, "--html", made / "run" / "report.html"], capsys)
    refused(code, err, "report.html")
    assert result.read_bytes() == before


def test_one_file_is_one_file_whatever_its_name(tmp_path, monkeypatch):
    a = tmp_path / "a.txt"
    a.write_text("x")
    os.link(a, tmp_path / "hard.txt")
    (tmp_path / "soft.txt").symlink_to(a)
    same = [a, tmp_path / "hard.txt", tmp_path / "soft.txt", tmp_path / "." / "a.txt"]
    assert len({file_identity(p) for p in same}) == 1
    assert file_identity(tmp_path / "new" / "x") == file_identity(tmp_path / "new" / ".." / "new/x")
    assert file_identity(tmp_path / "New.txt") != file_identity(tmp_path / "new.txt")
    monkeypatch.setattr(_validation, "_case_insensitive", lambda folder, st: True)
    assert file_identity(tmp_path / "New.txt") == file_identity(tmp_path / "new.txt")
    with pytest.raises(ConfigError, match="would replace each other"):
        check_paths(
            [("--out", tmp_path / "Report.html", "a"), ("--html", tmp_path / "report.html", "b")]
        )
    with pytest.raises(ConfigError, match="is the run's input --robot"):
        check_paths([("--html", tmp_path / "hard.txt", "p")], [("--robot", a, "the URDF")])
    check_paths(
        [("--out", tmp_path / "x", "a"), ("--html", tmp_path / "y", "b")], [("--robot", a, "u")]
    )


# --- 4. --save-state over an existing file -------------------------------------------------


def test_save_state_refuses_an_existing_file_unless_forced(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    code, _, err = cli(
        ["simulate", *SHORT, "--quiet", "--out", tmp_path / "o", "--save-state", victim], capsys
    )
    refused(code, err, "--save-state", "exists", "--force")
    assert victim.read_text() == "keep me" and not (tmp_path / "o").exists()
    spec = dp.paper_simulation().with_duration(0.2).replace(controllers=("dobac",))
    with pytest.raises(ConfigError, match="exists"):
        Learning(save={"dobac": victim}).check(spec, spec.load_arm())
    Learning(save={"dobac": victim}, force=True).check(spec, spec.load_arm())
    code, _, err = cli(
        ["simulate", *SHORT, "--quiet", "--out", tmp_path / "o", "--save-state", victim]
        + ["--force"],
        capsys,
    )
    assert code == 0, err
    assert ControllerState.load(victim).controller == "controller1"


# --- 5. Episodes around the work limit -----------------------------------------------------


def test_many_short_episodes_count_their_own_cost_and_records():
    with pytest.raises(WorkLimitError, match="integrator steps"):
        check_episodes(10**8, 2, 1, 2)  # 2e8 ticks alone: under the 1e9 limit
    assert (2 + EPISODE_STEPS) * 10**8 > 1e9
    check_episodes(1000, 2, 1, 2)
    with pytest.raises(WorkLimitError):
        check_episodes(10**8, 0, 1, 2)  # however short each episode is


def test_the_episodes_records_count_against_the_memory_budget(monkeypatch):
    monkeypatch.setenv("DOBAC_PIN_MAX_MEMORY", "10M")
    with pytest.raises(SizeLimitError, match="learning curve"):
        check_episodes(100_000, 2, 1, 2)


def test_the_command_line_refuses_1e8_short_episodes_at_once(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["simulate", "--robot", "two_link_planar", "--duration", "0.001", "--episodes"]
    code, _, err = cli([*argv, "100000000", "--controllers", "controller1", "--out", out], capsys)
    refused(code, err, "integrator steps", "over the limit")
    assert not out.exists()


# --- 6. MJCF that hangs or explodes --------------------------------------------------------


def saved_mjcf(tmp_path) -> Path:
    import mujoco

    path = tmp_path / "arm.xml"
    m = mujoco.MjModel.from_xml_path(str(builtin_urdf("two_link_planar")))
    mujoco.mj_saveLastXML(str(path), m)
    return path


def with_asset(tmp_path, name: str, xml: str) -> Path:
    text = saved_mjcf(tmp_path).read_text().replace("<worldbody>", xml + "\n  <worldbody>", 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def finishes(call, seconds: float = 20.0):
    """``call()`` in a thread: what it raised, asserted to end within ``seconds``."""
    box: list = []

    def target():
        try:
            call()
            box.append(None)
        except BaseException as exc:  # noqa: BLE001 - returned to the test
            box.append(exc)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert box, "it hung"
    return box[0]


def test_an_include_of_a_fifo_is_refused_not_waited_on(tmp_path):
    os.mkfifo(tmp_path / "fifo.xml")
    path = with_asset(tmp_path, "inc.xml", '<include file="fifo.xml"/>')
    error = finishes(lambda: check_mjcf_files(path))
    assert isinstance(error, ConfigError) and "FIFO" in str(error)
    arm = dp.load_arm("two_link_planar")
    from dobac_pin.plant.mujoco_plant import MujocoPlant

    error = finishes(lambda: MujocoPlant(arm, mjcf=str(path)))
    assert isinstance(error, ConfigError) and "FIFO" in str(error)


def test_a_huge_height_field_is_counted_against_the_budget_before_compiling(tmp_path):
    xml = '<asset><hfield name="h" nrow="20000" ncol="20000" size="1 1 1 0.1"/></asset>'
    path = with_asset(tmp_path, "hfield.xml", xml)
    peak, error = peak_bytes(lambda: check_mjcf_files(path))
    assert isinstance(error, SizeLimitError) and "4.8 GB" in str(error)
    assert peak < 5e6
    small = with_asset(tmp_path, "small.xml", xml.replace("20000", "20"))
    check_mjcf_files(small)
    texture = (
        '<asset><texture name="t" type="2d" builtin="checker" width="40000" height="40000"/>'
        "</asset>"
    )
    with pytest.raises(SizeLimitError):
        check_mjcf_files(with_asset(tmp_path, "tex.xml", texture))
    with pytest.raises(SizeLimitError):
        check_mjcf_files(with_asset(tmp_path, "arena.xml", '<size memory="100G"/>'))


def test_the_command_line_refuses_hanging_and_exploding_mjcf(tmp_path, capsys):
    os.mkfifo(tmp_path / "fifo.xml")
    for path, word in (
        (with_asset(tmp_path, "inc.xml", '<include file="fifo.xml"/>'), "FIFO"),
        (
            with_asset(
                tmp_path,
                "hf.xml",
                '<asset><hfield name="h" nrow="20000" ncol="20000" size="1 1 1 0.1"/></asset>',
            ),
            "memory",
        ),
    ):
        code, _, err = cli(["simulate", *SHORT, "--mjcf", path, "--out", tmp_path / "o"], capsys)
        refused(code, err, word)
        assert not (tmp_path / "o").exists()


# --- 7. TOML without bounds ----------------------------------------------------------------


@pytest.mark.parametrize(
    "text, words",
    [
        ("[controller]\nk1 = " + "{a = " * 100_000 + "1" + "}" * 100_000 + "\n", "deep"),
        ("[" + ".".join(["a"] * 50_000) + "]\nx = 1\n", "deep"),
        ("a" + ".a" * 50_000 + " = 1\n", "deep"),
        ("[controller]\nk1 = " + "[" * 100_000 + "]" * 100_000 + "\n", "deep"),
        ('[controller]\nk1 = "' + "x" * 2_000_000 + '"\n', "MiB"),
        ('[controller]\nk1 = "' + "x" * 100_000 + '"\n', "100,000 characters"),
        ("[controller]\n" + "k" * 10_000 + " = 1\n", "key longer"),
    ],
)
def test_toml_is_bounded_before_it_is_parsed(tmp_path, capsys, text, words):
    path = tmp_path / "run.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=words) as caught:
        load_toml(path)
    assert len(str(caught.value)) < 1000 and len(repr(caught.value)) < 1200
    code, _, err = cli(["simulate", *SHORT, "--config", path, "--out", tmp_path / "o"], capsys)
    refused(code, err, words)
    assert len(err) < 1000


def test_the_nesting_scan_counts_structure_not_strings():
    text = (
        "[controller]\nk1 = 30.0  # [[[[ a comment\nQ = [50.0, 200.0]\n"
        "[controller.actor_rbf]\nn_nodes = 10\n"
        '[reference]\nfile = "a[[[[{{{{.b.c.d.e.csv"\n'
        "[[plant.payloads]]\nmass = 1.0\nframe = 'tool0'\n"
        'x = """ [[[[ \\""" ]]]] """\n'
    )
    assert nesting_depth(text) <= 3
    assert nesting_depth("a = " + "[" * 40 + "]" * 40) > MAX_TOML_DEPTH
    assert nesting_depth("a = {b = {c = 1}}") == 3


def test_every_echoed_value_is_cut_and_escaped():
    big = "x" * 10_000_000
    assert len(shown(big)) < 200 and "10,000,000 characters" in shown(big)
    assert "\n" not in shown("a\nb") and "\\n" in shown("a\nb")
    deep: dict = {}
    node = deep
    for _ in range(100_000):
        node["a"] = {}
        node = node["a"]
    assert len(shown(deep)) < 500
    error = ConfigError("x", deep, "bad")
    assert len(str(error)) < 600 and len(repr(error)) < 700
    assert "\n" not in one_line("a\nb\r\x1b[31m") and len(one_line("y" * 10**6)) < 2100


# --- 8. Giant names ------------------------------------------------------------------------


def test_a_giant_joint_name_is_refused_on_load(tmp_path, capsys):
    text = builtin_urdf("two_link_planar").read_text()
    path = tmp_path / "bigname.urdf"
    path.write_text(text.replace('name="joint1"', 'name="' + "j" * 10_000_000 + '"'))
    with pytest.raises(ModelError, match="longer than the 256 characters") as caught:
        dp.load_arm(str(path))
    assert len(str(caught.value)) < 600
    code, out, err = cli(
        ["simulate", "--robot", path, "--duration", "0.2", "--out", tmp_path / "o"], capsys
    )
    refused(code, err, "256")
    assert len(out) + len(err) < 1000 and not (tmp_path / "o").exists()
    ok = tmp_path / "ok.urdf"
    ok.write_text(text.replace('name="joint1"', 'name="' + "j" * MAX_NAME_CHARS + '"'))
    assert dp.load_arm(str(ok)).joint_names[0] == "j" * MAX_NAME_CHARS


def test_long_names_are_cut_in_tables_and_mjcf_names_are_bounded(tmp_path):
    long = "j" * 200
    runs = {"r" * 200: {"Mz": [1.0, 2.0], "mu": [1.0, 2.0], "sigma": [1.0, 2.0]}}
    table = metrics_table(runs, joints=[long, "joint2"])
    assert long not in table and max(map(len, table.splitlines())) < 3 * NAME_CHARS + 40
    path = with_asset(
        tmp_path,
        "named.xml",
        f'<asset><texture name="{"t" * 1000}" builtin="flat" width="2" height="2"/></asset>',
    )
    with pytest.raises(ConfigError, match="longer than the 256"):
        check_mjcf_files(path)


# --- 9. Control characters in paths --------------------------------------------------------


def test_a_newline_in_a_path_stays_inside_one_escaped_line(tmp_path, capsys):
    evil = tmp_path / "evil\nname.npz"
    evil.write_bytes(b"not a zip")
    code, _, err = cli(
        ["simulate", *SHORT, "--initial-state", evil, "--out", tmp_path / "o"], capsys
    )
    refused(code, err, "evil\\nname.npz")
    code, _, err = cli(
        ["simulate", "--robot", tmp_path / "evil\nname.urdf", "--out", tmp_path / "o"], capsys
    )
    refused(code, err, "evil\\nname.urdf")
    code, _, err = cli(["play", tmp_path / "r\x1b[2J.npz"], capsys)
    refused(code, err, "\\x1b")
    with pytest.raises(StateFileError) as caught:
        ControllerState.load(evil)
    assert "\n" not in str(caught.value)


def test_sweep_and_arena_keep_their_outputs_off_their_inputs(tmp_path, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    config = out / "sweep.json"  # a TOML file where the sweep writes its identity
    config.write_text("[simulation]\nduration = 0.2\n")
    argv = ["sweep", "--robot", "two_link_planar", "--controllers", "pd", "--quiet"]
    code, _, err = cli([*argv, "--config", config, "--grid", "payload=0,0.5", "--out", out], capsys)
    refused(code, err, "--config", "would overwrite it")
    assert config.read_text() == "[simulation]\nduration = 0.2\n"
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]
    mjcf = saved_mjcf(tmp_path)
    arena = tmp_path / "arena"
    arena.mkdir()
    (arena / "arena.md").write_text(mjcf.read_text())
    code, _, err = cli(
        ["arena", "--arms", "two_link_planar", "--mjcf", arena / "arena.md", "--out", arena],
        capsys,
    )
    refused(code, err, "--mjcf", "would overwrite it")

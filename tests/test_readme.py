"""Every code block of README.md runs as written (at short durations), and the TOML
examples of docs/cli.md load on the arm they name.

- ``bash`` blocks: each command (``\\``-continued lines joined, comments dropped) runs in
  a fresh folder holding the README's TOML files and links to the checkout's ``urdf/``
  and ``scenarios/``; ``dobac-pin`` and ``.venv/bin/...`` run with this interpreter and
  this checkout, ``--duration N`` becomes a short one (or is added where the command
  simulates), and each must exit with status 0 and write what its ``--out`` promises.
  The set-up commands (venv, pip) and the test suite itself are the only ones skipped,
  and exactly those are.
- ``python`` blocks run with ``exec`` in such a folder, their ``DURATION = ...`` line
  made short.
- ``toml`` blocks start with ``# FILE: for --robot ROBOT``: they are written as FILE
  for the commands, and loaded and built against ROBOT here.
- ``text`` blocks (the layout) are not code.

``dobac-pin robots`` reads the user's cached list (4 s here; building it, once per
example-robot-data and Pinocchio version, loads every model: 69 s here).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import dobac_pin as dp
from dobac_pin.studies.defaults import spec_for
from dobac_pin.studies.runner import build_run
from dobac_pin.studies.spec import ArmSource

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CLI_DOC = ROOT / "docs" / "cli.md"
SHORT = "0.3"  # [s] every simulating command's duration here
SIMULATING = ("simulate", "sweep", "paper", "arena", "tune")  # the subcommands taking --duration
SKIPPED = {  # a command of the README that does not run here, and why
    "python3 -m venv .venv": "set-up: the tests run in the environment they are given",
    '.venv/bin/pip install -e ".[test]"': "set-up: this checkout is on PYTHONPATH",
    ".venv/bin/python -m pytest -q -n auto": "the test suite itself, of which this test is part",
}
TOML_HEADER = re.compile(r"#\s*(?P<file>[\w.-]+\.toml):\s*for --robot (?P<robot>[\w.-]+)")


def blocks(path: Path) -> list[tuple[str, str]]:
    """The fenced code blocks of a Markdown file: (language, text)."""
    found = re.findall(r"^```(\w*)\n(.*?)^```$", path.read_text(), flags=re.S | re.M)
    return [(lang, text) for lang, text in found]


def commands(text: str) -> list[str]:
    """A bash block's commands: continued lines joined, blank lines dropped, ``&&`` split."""
    joined = re.sub(r"\\\n\s*", " ", text)
    out = []
    for line in joined.splitlines():
        out += [c.strip() for c in line.split("&&") if c.strip() and not c.strip().startswith("#")]
    return out


def toml_files(path: Path) -> dict[str, tuple[str, str]]:
    """The TOML blocks of a Markdown file, by file name: (robot, text)."""
    files = {}
    for lang, text in blocks(path):
        if lang == "toml":
            match = TOML_HEADER.match(text)
            assert match, f"a TOML block of {path.name} must start with '# FILE: for --robot R'"
            files[match["file"]] = (match["robot"], text)
    return files


def argv_of(command: str) -> list[str]:
    """The command as run here: this interpreter, this checkout, a short duration."""
    tokens = shlex.split(command, comments=True)
    head, rest = tokens[0], tokens[1:]
    if head in ("dobac-pin", ".venv/bin/dobac-pin"):
        argv = [sys.executable, "-m", "dobac_pin.cli", *rest]
        simulating = bool(rest) and rest[0] in SIMULATING
    elif head in (".venv/bin/python", "python") and rest and rest[0].startswith("scenarios/"):
        argv = [sys.executable, *rest]
        simulating = True
    else:
        raise AssertionError(f"README command not understood (add a rule here): {command}")
    if "--duration" in argv:
        argv[argv.index("--duration") + 1] = SHORT
    elif simulating:
        argv += ["--duration", SHORT]
    return argv


def workdir(tmp_path: Path) -> Path:
    """A folder like a checkout's root: the README's TOML files, urdf/ and scenarios/."""
    for name, (_, text) in toml_files(README).items():
        (tmp_path / name).write_text(text)
    for name in ("urdf", "scenarios"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    return tmp_path


def environment() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return {**env, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}  # no figure opens


README_BLOCKS = blocks(README)
BASH = [text for lang, text in README_BLOCKS if lang == "bash"]
PYTHON = [text for lang, text in README_BLOCKS if lang == "python"]


def test_every_block_is_of_a_known_kind():
    langs = [lang for lang, _ in README_BLOCKS]
    assert set(langs) <= {"bash", "python", "toml", "text"}, langs
    assert langs.count("bash") >= 3 and "python" in langs and "toml" in langs


def test_exactly_the_setup_and_suite_commands_are_skipped():
    every = [c for text in BASH for c in commands(text)]
    assert {c for c in every if c in SKIPPED} == set(SKIPPED)
    for c in every:
        if c not in SKIPPED:
            argv_of(c)  # understood, so run below


def test_every_toml_file_of_the_readme_is_used_by_a_command():
    every = " ".join(c for text in BASH for c in commands(text))
    for name, (robot, _) in toml_files(README).items():
        assert re.search(rf"--robot {robot}\b[^&]*--config {re.escape(name)}", every), name


@pytest.mark.parametrize("block", range(len(BASH)), ids=lambda i: f"bash{i}")
def test_readme_commands_run(block, tmp_path):
    cwd = workdir(tmp_path)
    ran = 0
    for command in commands(BASH[block]):
        if command in SKIPPED:
            continue
        argv = argv_of(command)
        done = subprocess.run(
            argv, cwd=cwd, env=environment(), capture_output=True, text=True, timeout=900
        )
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        assert "Traceback" not in done.stderr
        if "--out" in argv:
            out = cwd / argv[argv.index("--out") + 1]
            assert any(
                (out / f).is_file() for f in ("metrics.json", "results.jsonl", "arena.jsonl")
            ), command
        ran += 1
    assert ran > 0 or all(c in SKIPPED for c in commands(BASH[block]))


@pytest.mark.parametrize("block", range(len(PYTHON)), ids=lambda i: f"python{i}")
def test_readme_python_runs(block, tmp_path, monkeypatch, capsys):
    code, count = re.subn(r"^DURATION = [\d.]+", f"DURATION = {SHORT}", PYTHON[block], flags=re.M)
    assert count == 1, "a Python block sets its length in one line: DURATION = ..."
    monkeypatch.chdir(workdir(tmp_path))
    namespace: dict = {}
    exec(compile(code, f"README.md python block {block}", "exec"), namespace)
    if "controller.compute" in code:  # your own loop: every tick of the short run, timed
        out = capsys.readouterr().out
        assert f"{int(round(float(SHORT) / 5e-4))} ticks" in out and "us per tick" in out
        assert float(out.split("= ")[-1].split()[0]) < 0.05  # [rad] it tracks
        return
    assert namespace["result"].t[-1] < float(SHORT)  # the short run, to its end
    for name in namespace["outcome"].records:
        assert (tmp_path / "out" / "panda_tour" / f"{name}.npz").is_file()
    assert "dobac" in capsys.readouterr().out


@pytest.mark.parametrize(
    "doc, name",
    [(doc, name) for doc in (README, CLI_DOC) for name in toml_files(doc)],
    ids=lambda x: x if isinstance(x, str) else x.name,
)
def test_toml_examples_load_on_their_arm(doc, name, tmp_path):
    """Every key is accepted, per-joint values fit the arm, frames exist, the reference
    and each controller build."""
    robot, text = toml_files(doc)[name]
    path = tmp_path / name
    path.write_text(text)
    source = ArmSource(robot, q_home=dp.load_toml(path).get("arm", {}).get("q_home"))  # as the CLI
    arm = source.load()
    spec = dp.apply_toml(spec_for(source, arm), dp.load_toml(path))
    for payload in spec.plant.payloads:
        arm.frame_id(payload.frame)
    for controller in spec.controllers:
        build_run(spec, controller, arm)
    assert spec.duration == dp.load_toml(path)["simulation"]["duration"]

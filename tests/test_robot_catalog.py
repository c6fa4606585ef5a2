"""dobac_pin.model.catalog and ``dobac-pin robots``: arms told apart from hands and other
fixed-base models, a progress bar on a terminal's stderr only, and a clean stdout.

The classification is checked on models that load in a second (URDF strings, the shipped
arm, UR5, Panda and an Allegro hand); the command runs on a candidate list cut down to
them, never on all of example-robot-data.
"""

from __future__ import annotations

import io
import json

import pinocchio as pin
import pytest

from dobac_pin.cli import main
from dobac_pin.model import catalog, load_arm, load_builtin

INERTIAL = (
    '<inertial><mass value="0.5"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)


def tree_model(edges: list[tuple[str, str]]) -> pin.Model:
    """A model of revolute joints, one per (parent link, child link) edge."""
    links = {"base"} | {c for _, c in edges}
    body = "".join(f'<link name="{k}">{INERTIAL}</link>' for k in sorted(links))
    body += "".join(
        f'<joint name="j_{c}" type="revolute"><parent link="{p}"/><child link="{c}"/>'
        '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-2" upper="2" effort="10" velocity="5"/></joint>'
        for p, c in edges
    )
    return pin.buildModelFromXML(f'<robot name="t">{body}</robot>')


def chain(prefix: str, parent: str, n: int) -> list[tuple[str, str]]:
    links = [parent] + [f"{prefix}{k}" for k in range(n)]
    return list(zip(links[:-1], links[1:], strict=True))


HAND = [e for f in "abcd" for e in chain(f"{f}", "base", 3)]  # 4 fingers of 3 joints
GRIPPER_ARM = chain("l", "base", 6) + [("l5", "f1"), ("l5", "f2")]
TWO_ARMS = chain("t", "base", 1) + chain("r", "t0", 6) + chain("s", "t0", 6)


@pytest.mark.parametrize(
    "edges, kind, words",
    [
        (chain("l", "base", 6), "arm", "6-joint chain"),
        (GRIPPER_ARM, "arm", "6-joint chain + 2-joint gripper"),
        (HAND, "other", "4 branches from the base"),
        (TWO_ARMS, "other", "after its first joint"),
        (chain("l", "base", 5) + chain("x", "l4", 3) + chain("y", "l4", 3), "other", "3, 3"),
        (chain("l", "base", 12), "other", "12 joints"),
        (chain("l", "base", 1), "other", "after its first joint"),
    ],
    ids=["serial", "gripper", "hand", "two-arms", "long-branches", "too-many", "one-joint"],
)
def test_classify_joint_trees(edges, kind, words):
    got, why = catalog.classify(tree_model(edges))
    assert got == kind
    assert words in why


@pytest.mark.parametrize(
    "robot, kind",
    [("two_link_planar", "arm"), ("ur5", "arm"), ("panda", "arm"), ("allegro_right_hand", "other")],
)
def test_classify_known_models(robot, kind):
    lock = ["panda_finger_joint2"] if robot == "panda" else []  # its mimic finger
    arm = load_builtin(robot) if robot == "two_link_planar" else load_arm(robot, lock=lock)
    assert catalog.classify(arm.model)[0] == kind


@pytest.fixture
def few_candidates(tmp_path, monkeypatch):
    """A fresh cache and three candidates: an arm, an arm with a gripper, a hand."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(
        catalog, "fixed_base_candidates", lambda: ["ur5", "panda", "allegro_right_hand"]
    )


def test_list_is_built_with_progress_and_then_read_from_the_cache(few_candidates, monkeypatch):
    calls = []
    models = catalog.list_fixed_base_models(
        progress=lambda done, total: calls.append((done, total))
    )
    assert [(m["name"], m["kind"], m["joints"]) for m in models] == [
        ("ur5", "arm", 6),
        ("panda", "arm", 8),
        ("allegro_right_hand", "other", 16),
    ]  # (panda: its mimic finger locked, which the entry names)
    assert models[1]["lock"] == ["panda_finger_joint2"] and "lock" not in models[0]
    assert calls[0] == (0, 3) and calls[-1] == (3, 3)
    assert json.loads(catalog._cache_file().read_text()) == models

    def no_loading(name):
        raise AssertionError(f"{name} loaded although the cache holds the list")

    monkeypatch.setattr(catalog, "load_arm", no_loading)
    calls.clear()
    assert catalog.list_fixed_base_models(progress=lambda d, t: calls.append(d)) == models
    assert calls == []  # no progress: nothing was loaded
    assert [m["name"] for m in catalog.list_fixed_base_arms()] == ["ur5", "panda"]


def test_robots_prints_two_sections_and_nothing_on_a_non_terminal_stderr(few_candidates, capsys):
    assert main(["robots"]) == 0
    out, err = capsys.readouterr()
    assert err == ""  # capsys is no terminal: no progress bar
    arms, other = out.split("\nother fixed-base models (")
    assert arms.startswith("arms")
    assert "ur5" in arms and "6-joint chain" in arms
    assert "8-joint chain  --lock panda_finger_joint2" in arms  # the mimic finger locked
    assert "allegro_right_hand" in other and "allegro_right_hand" not in arms
    assert out.splitlines()[-1] == "2 arms, 1 other fixed-base models"


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_robots_draws_a_progress_bar_on_a_terminal(few_candidates, monkeypatch, capsys):
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert main(["robots"]) == 0
    bar = terminal.getvalue()
    assert "loading robot models" in bar and "100%" in bar
    out = capsys.readouterr().out
    assert "loading" not in out and "%" not in out  # stdout holds the list only

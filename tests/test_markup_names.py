"""Names full of markup (a URDF's joints, links, frames, its file name) through ``dobac-pin
simulate --html``: the result file keeps them, the playback page and the report build in
headless Chromium, run none of it, and show the names as text."""

from __future__ import annotations

import json
import re
from pathlib import Path
from xml.sax.saxutils import quoteattr

import pytest
from browser import LoadedPage, chromium  # noqa: F401 - a fixture

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.viz import page

NAMES = {
    "j1": "j1</script><script>window.pwned = 1;</script>",
    "j2": "j2<!--&amp;\"'\u2028\u2029",
    "l1": 'l1<b onmouseover="window.pwned = 2">&amp;</b>',
    "l2": "l2'\"<!--<script>",
    "tool": "tool</script>&lt;\u2028",
}
# An arm is named after its file (no "/" in a file name): the other markup.
FILE = "arm<script>window.pwned = 3;<!--&amp;\"'\u2028.urdf"

URDF = """<?xml version="1.0"?>
<robot name={robot}>
  <link name="base"><visual><geometry><box size="0.2 0.2 0.05"/></geometry></visual></link>
  <joint name={j1} type="revolute">
    <parent link="base"/><child link={l1}/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name={l1}>
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry></visual>
  </link>
  <joint name={j2} type="revolute">
    <parent link={l1}/><child link={l2}/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name={l2}>
    <inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="0.005" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.03 0.03"/></geometry></visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link={l2}/><child link={tool}/><origin xyz="0.2 0 0"/>
  </joint>
  <link name={tool}/>
</robot>
"""

# Each visual node and its ghost exist in the page's scene with a mesh under them.
JS_MESHES = """(paths) => paths.map((p) => {
  let meshes = 0;
  const node = viewer.scene_tree.find(p.split("/").filter((x) => x.length > 0));
  node.object.traverse((o) => { if (o.isMesh) meshes += 1; });
  return meshes;
})"""


def attribute(text: str) -> str:
    """``text`` as a quoted XML attribute (line separators as character references)."""
    return quoteattr(text, {"\u2028": "&#x2028;", "\u2029": "&#x2029;"})


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """``simulate --html`` of the arm: (urdf, out folder, stdout+stderr)."""
    folder = tmp_path_factory.mktemp("markup")
    urdf = folder / FILE
    urdf.write_text(
        URDF.format(
            robot=attribute(NAMES["j1"] + NAMES["j2"]),
            **{k: attribute(v) for k, v in NAMES.items()},
        ),
        encoding="utf-8",
    )
    out = folder / "out"
    argv = [
        "simulate",
        "--robot",
        str(urdf),
        "--controllers",
        "pd,dobac",
        "--duration",
        "0.3",
        "--quiet",
        "--out",
        str(out),
        "--html",
        str(out),
    ]
    code = main(argv)
    assert code == 0
    return urdf, out


def test_the_arm_and_its_result_file_keep_the_names(written):
    urdf, out = written
    arm = dp.load_arm(urdf)
    assert arm.name == Path(FILE).stem
    assert arm.joint_names == [NAMES["j1"], NAMES["j2"]] and arm.tool_frame == NAMES["tool"]
    result = dp.SimulationResult.load(out / "pd.npz")
    assert result.joint_names == (NAMES["j1"], NAMES["j2"]) and result.robot == arm.name


def test_the_page_escapes_every_name_in_its_scripts(written):
    _, out = written
    text = (out / "playback.html").read_text(encoding="utf-8")  # the page of both runs
    assert text.count("</script>") == 4 and text.count("<script") == 4  # the page's own
    for block in re.findall(
        r'<script id="[^"]+" type="application/json">(.*?)</script>', text, flags=re.S
    ):
        assert not any(c in block for c in "<>&\u2028\u2029")
    assert "<!--" not in text.split("<body>", 1)[1]


@pytest.mark.parametrize("run", ["pd", "dobac"])
def test_the_page_builds_its_viewer_in_chromium(written, chromium, run):  # noqa: F811
    urdf, out = written
    page = (out / "playback.html").resolve().as_uri() + f"#{run}"  # each run of the page
    loaded = LoadedPage(chromium, page)
    try:
        assert loaded.errors == [] and loaded.evaluate("window.pwned") is None
        meta = json.loads(loaded.evaluate("document.getElementById('dobac-playback').textContent"))
        assert meta["robot"] == Path(FILE).stem and meta["tool_frame"] == NAMES["tool"]
        drawn = list(meta["visuals"].values())
        for link in ("l1", "l2"):
            assert any(g.startswith(NAMES[link]) for g in drawn), link
        nodes = [p for pair in meta["ghost"]["pairs"] for p in pair]
        assert len(nodes) == 2 * len(meta["visuals"]) >= 6  # base, l1, l2: robot and ghost
        assert all(n >= 1 for n in loaded.evaluate(JS_MESHES, nodes))
        legend = loaded.evaluate("document.getElementById('dobac-legend').textContent")
        assert Path(FILE).stem in legend and NAMES["tool"] in legend
        assert Path(FILE).stem in loaded.evaluate("document.title")
        assert loaded.evaluate("document.getElementById('dobac-error')") is None
    finally:
        loaded.close()


def test_the_report_shows_the_names_as_text(written, chromium):  # noqa: F811
    _, out = written
    loaded = LoadedPage(chromium, (out / "report.html").resolve().as_uri(), ready="")
    try:
        assert loaded.errors == [] and loaded.evaluate("window.pwned") is None
        heads = loaded.evaluate(
            "Array.from(document.querySelectorAll('th')).map((h) => h.textContent)"
        )
        # Mz, mu, sigma and the estimate error
        assert heads.count(NAMES["j1"]) == 4 and heads.count(NAMES["j2"]) == 4
        assert Path(FILE).stem in loaded.evaluate("document.querySelector('h1').textContent")
    finally:
        loaded.close()


def test_play_rebuilds_the_page_from_the_file(written, capsys):
    _, out = written
    assert main(["play", str(out / "pd.npz"), "--html", str(out / "again.html")]) == 0
    assert (out / "again.html").read_text(encoding="utf-8").count("</script>") == 4


@pytest.mark.parametrize("name", [*NAMES.values(), FILE, "\u2028\u2029", "<>&'\""])
def test_script_json_round_trips_any_name(name):
    text = page.script_json({"name": name, "names": [name, name]})
    assert not any(c in text for c in "<>&\u2028\u2029")
    assert json.loads(text) == {"name": name, "names": [name, name]}

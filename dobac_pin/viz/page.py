"""The self-contained playback page: Meshcat's viewer with the scene's commands inside.

The page is Meshcat's own viewer (its JavaScript bundle inlined) fed with the commands a
Meshcat server would send it. No server is started and the page fetches nothing: each
command is the msgpack blob meshcat's server would send, gzip-compressed and base64-encoded
in the page, inflated there by the browser's DecompressionStream and handed to the viewer.
The page clones the robot's objects into the ghost's nodes with a translucent material
(the meshes are stored once), points the orbit controls at the camera target, shows one
run (``#<run>`` in the address picks which) and, for several, a list that switches runs
at the time shown, keeping the camera (each run's paths and animation replace the
last's; the meshes are stored once for every run), sets
``window.dobacReady = true`` once everything is loaded, and shows an error box if
something fails. Every JSON embedded in it is escaped so that no name can close its
``<script>`` element.
"""

from __future__ import annotations

import base64
import gzip
import html
import importlib.util
import json
from pathlib import Path

import umsgpack

from ..exceptions import ModelError, shown
from .scene import GHOST_COLOR, GHOST_OPACITY, REFERENCE_COLOR

# JSON inside <script>: no "</script>" or "<!--" can appear, nor a line terminator of JS.
_SCRIPT_ESCAPES = {
    ord("<"): "\\u003c",
    ord(">"): "\\u003e",
    ord("&"): "\\u0026",
    0x2028: "\\u2028",
    0x2029: "\\u2029",
}


def meshcat_bundle() -> str:
    """Meshcat's viewer bundle (main.min.js), the one its own ``static_html`` inlines."""
    spec = importlib.util.find_spec("meshcat")  # located, not imported
    if spec is None or not spec.submodule_search_locations:
        raise ModelError("meshcat is not installed (pip install meshcat)")
    path = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    text = path.read_text(encoding="utf-8")
    if "</script" in text.lower():  # cannot happen with meshcat 0.3.2; guards the inlining
        raise ModelError(f"{shown(path)} cannot be inlined in a <script> element")
    return text


def pack(commands: list[dict]) -> list[str]:
    """Each command as meshcat's server sends it (msgpack), gzip-compressed (a Collada mesh
    shrinks to a third) and base64-encoded for the page, which inflates it with the
    browser's own DecompressionStream."""
    return [
        base64.b64encode(gzip.compress(umsgpack.packb(c), compresslevel=6, mtime=0)).decode("ascii")
        for c in commands
    ]


def script_json(obj) -> str:
    """``obj`` as JSON that is safe inside a ``<script>`` element."""
    return json.dumps(obj, separators=(",", ":")).translate(_SCRIPT_ESCAPES)


def _swatch(color: int, label: str, opacity: float | None = None) -> str:
    """One legend line: a colour bar and its (escaped) label."""
    style = f"background:#{color:06x}" + ("" if opacity is None else f";opacity:{opacity:g}")
    return f'<i style="{style}"></i>{html.escape(label)}'


def legend(
    robot: str,
    controller: str,
    duration: float,
    tool_frame: str,
    ee_color: int | None,
    ghost: bool,
) -> str:
    """The legend's HTML: what runs, the paths' colours (``ee_color`` None: no paths), the
    ghost, and where the animation controls are."""
    lines = [
        f"<b>{html.escape(robot)}</b> &middot; {html.escape(controller)} &middot; {duration:.3g} s"
    ]
    if ee_color is not None:
        lines.append(_swatch(ee_color, f"end-effector path ({tool_frame})"))
        lines.append(_swatch(REFERENCE_COLOR, "reference path"))
    if ghost:
        lines.append(
            _swatch(GHOST_COLOR, "translucent: reference configuration", GHOST_OPACITY + 0.2)
        )
    lines.append("Open Controls &rsaquo; Animations to play, pause and scrub.")
    return "<br>".join(lines)


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ margin: 0; font: 13px/1.4 system-ui, sans-serif; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden;
  background: linear-gradient(#fafafc, #c4cad6); }}
#dobac-legend {{ position: absolute; left: 10px; bottom: 10px; padding: 6px 10px;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; color: #222; pointer-events: none; }}
#dobac-legend b {{ font-weight: 600; }}
#dobac-legend i {{ display: inline-block; width: 18px; height: 3px; margin: 0 6px 3px 0;
  vertical-align: middle; }}
#dobac-runs {{ position: absolute; left: 10px; top: 10px; padding: 4px 8px;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; color: #222; }}
#dobac-runs select {{ font: inherit; }}
#dobac-error {{ position: absolute; left: 10px; top: 10px; color: #b00; background: #fff; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
{runs}<div id="dobac-legend">{legend}</div>
<script>
{bundle}
</script>
<script id="dobac-playback" type="application/json">{meta}</script>
<script id="dobac-commands" type="application/json">{commands}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  "use strict";
  var THREE = MeshCat.THREE;
  var meta = JSON.parse(document.getElementById("dobac-playback").textContent);
  var blobs = JSON.parse(document.getElementById("dobac-commands").textContent);
  function split(path) {{ return path.split("/").filter(function (x) {{ return x.length > 0; }}); }}
  function inflate(b64) {{
    var text = atob(b64), bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).arrayBuffer().then(function (b) {{ return new Uint8Array(b); }});
  }}
  function run(list) {{
    return Promise.all(list.map(inflate)).then(function (commands) {{
      commands.forEach(function (c) {{ viewer.handle_command_bytearray(c); }});
    }});
  }}
  // The ghost shares the robot's geometries (no second copy of the meshes in the file).
  function ghost(pairs) {{
    var material = new THREE.MeshPhongMaterial({{color: meta.ghost.color, transparent: true,
      opacity: meta.ghost.opacity, depthWrite: false, side: THREE.DoubleSide}});
    pairs.forEach(function (pair) {{
      var copy = viewer.scene_tree.find(split(pair[0]).concat(["<object>"])).object.clone();
      copy.traverse(function (o) {{
        if (o.isMesh) {{ o.material = material; o.castShadow = false; }}
      }});
      viewer.scene_tree.find(split(pair[1]).concat(["<object>"])).set_object(copy);
    }});
  }}
  function fail(err) {{
    var box = document.createElement("div");
    box.id = "dobac-error";
    box.textContent = "playback failed to load: " + err;
    document.body.appendChild(box);
    console.error(err);
  }}
  if (typeof DecompressionStream === "undefined") {{
    fail("this browser has no DecompressionStream: open the file in a browser from 2023 on");
    return;
  }}
  // One run at a time: its paths and first placements, then its animation, at the time
  // shown before and playing or paused as before (the camera stays where it is).
  var legendBox = document.getElementById("dobac-legend");
  function show(k) {{
    // The time shown is the clips' (a seek sets it, the scrubber's lags when paused).
    var a = viewer.animator, playing = a.playing;
    var time = a.actions.length ? a.actions[0].time : a.time;
    return run(blobs.runs[k].scene).then(function () {{
      return run([blobs.runs[k].animation]);
    }}).then(function () {{
      if (window.dobacRun !== undefined) {{
        if (!playing) a.pause();
        a.seek(time);
        a.display_progress(time);
      }}
      window.dobacRun = k;
      legendBox.innerHTML = meta.runs[k].legend;
      viewer.set_dirty();
    }});
  }}
  var picker = document.getElementById("dobac-run");
  var wanted = decodeURIComponent(window.location.hash.slice(1));
  var first = Math.max(0, meta.runs.findIndex(function (r) {{ return r.name === wanted; }}));
  run(blobs.objects).then(function () {{
    ghost(meta.ghost.pairs);
    return run(blobs.scene);
  }}).then(function () {{
    var c = meta.camera.target;  // world (x, y, z) is three.js (x, z, -y)
    viewer.controls.target.set(c[0], c[2], -c[1]);
    viewer.controls.update();
    return show(first);
  }}).then(function () {{
    if (picker) {{
      picker.value = String(first);
      picker.addEventListener("change", function () {{
        window.dobacReady = false;
        show(Number(picker.value)).then(function () {{ window.dobacReady = true; }}).catch(fail);
      }});
    }}
    window.dobacReady = true;
  }}).catch(fail);
}})();
</script>
</body>
</html>
"""


def run_picker(names: list[str]) -> str:
    """The list that switches runs (none for one run): each run's (escaped) name."""
    if len(names) < 2:
        return ""
    options = "".join(f'<option value="{k}">{html.escape(n)}</option>' for k, n in enumerate(names))
    return (
        f'<div id="dobac-runs"><label>run <select id="dobac-run">{options}</select></label>'
        f" &middot; {len(names)} runs, the same time shown on switching</div>"
    )


def render_page(
    title: str, meta: dict, objects: list[str], scene: list[str], runs: list[dict]
) -> str:
    """The page: ``objects`` (the robot's ``set_object``, packed by :func:`pack`), then the
    ghost cloned from them along ``meta["ghost"]["pairs"]``, then ``scene`` (the floor, the
    camera), then the run shown: ``runs[k]["scene"]`` (its first placements, its paths) and
    ``runs[k]["animation"]`` (one packed ``set_animation``). ``meta["runs"][k]`` names run
    k and holds its legend's HTML (see :func:`legend`); ``title`` is text."""
    blobs = {"objects": objects, "scene": scene, "runs": runs}
    return _PAGE.format(
        title=html.escape(title),
        runs=run_picker([r["name"] for r in meta["runs"]]),
        legend=meta["runs"][0]["legend"],
        bundle=meshcat_bundle(),
        meta=script_json(meta),
        commands=script_json(blobs),
    )

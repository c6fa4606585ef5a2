"""Live playback (dobac_pin.viz.live): a Meshcat server on 127.0.0.1 only, that leaves
nothing behind and draws the static page's scene, checked with psutil, real sockets,
subprocesses and a headless Chromium."""

from __future__ import annotations

import io
import math
import os
import select
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest
from browser import (  # noqa: I001
    LoadedPage,
    chromium,  # noqa: F401 - a fixture
    geometry_placements,
    synthetic_result,
    world_matrices,
)

import dobac_pin as dp
from dobac_pin.exceptions import ConfigError
from dobac_pin.model import load_arm
from dobac_pin.viz.live import LiveViewer, LocalMeshcatServer, MeshcatServerError, play
from dobac_pin.viz.scene import GHOST_COLOR, GHOST_OPACITY


def listening(pid: int) -> set[tuple[str, int]]:
    """(address, port) of every TCP socket process ``pid`` listens on."""
    return {
        (c.laddr.ip, c.laddr.port)
        for c in psutil.Process(pid).net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    }


def port_is_free(port: int) -> bool:
    """Nobody listens on the port (TIME_WAIT leftovers of closed connections do not count)."""
    listeners = [
        c
        for c in psutil.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN and c.laddr.port == port
    ]
    return not listeners and refuses("127.0.0.1", port)


def other_addresses() -> list[str]:
    """This machine's IPv4 addresses other than loopback."""
    out = []
    for addrs in psutil.net_if_addrs().values():
        out += [
            a.address
            for a in addrs
            if a.family == socket.AF_INET and not a.address.startswith("127.")
        ]
    return out


def refuses(address: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((address, port)) != 0


@pytest.fixture(scope="module")
def two_link_visual() -> dp.Arm:
    return load_arm("two_link_planar")


# --------------------------------------------------------------------------- the server


def test_server_listens_on_localhost_only_and_closes(two_link_visual):
    before = listening(os.getpid())
    children = {p.pid for p in psutil.Process().children(recursive=True)}
    viewer = LiveViewer(two_link_visual, out=io.StringIO())
    web, zmq_port = viewer.server.ports
    opened = listening(os.getpid()) - before
    assert opened == {("127.0.0.1", web), ("127.0.0.1", zmq_port)}
    assert viewer.url == f"http://127.0.0.1:{web}/static/"
    assert viewer.zmq_url == f"tcp://127.0.0.1:{zmq_port}"
    for address in other_addresses():
        assert refuses(address, web) and refuses(address, zmq_port), address
    new = {p.pid for p in psutil.Process().children(recursive=True)} - children
    assert new == set()  # no server process: the server is a thread of this one
    viewer.close()
    viewer.close()  # idempotent
    assert listening(os.getpid()) - before == set()
    assert port_is_free(web) and port_is_free(zmq_port)
    assert not viewer.server.running


def test_two_viewers_get_two_servers(two_link_visual):
    with (
        LiveViewer(two_link_visual, out=io.StringIO()) as a,
        LiveViewer(two_link_visual, out=io.StringIO()) as b,
    ):
        assert set(a.server.ports).isdisjoint(b.server.ports)
    assert all(port_is_free(p) for p in (*a.server.ports, *b.server.ports))


def test_an_existing_server_is_used_and_left_running(two_link_visual):
    server = LocalMeshcatServer()  # stands for the user's own `meshcat-server`
    try:
        out = io.StringIO()
        with LiveViewer(two_link_visual, zmq_url=server.zmq_url, out=out) as viewer:
            assert viewer.server is None and viewer.url == server.web_url
            assert viewer.show(two_link_visual.q_home)
        assert server.running and server.web_url in out.getvalue()
    finally:
        server.close()
    assert not server.running


def test_no_server_at_the_zmq_url_is_an_error(two_link_visual):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.monotonic()
    with pytest.raises(MeshcatServerError, match="no Meshcat server answers"):
        LiveViewer(
            two_link_visual, zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.5, out=io.StringIO()
        )
    assert time.monotonic() - start < 5.0  # a time-out, not meshcat's endless wait


@pytest.mark.parametrize(
    "kwargs",
    [{"speed": 0.0}, {"speed": -1.0}, {"speed": math.nan}, {"fps": 0.0}, {"fps": math.inf}],
)
def test_bad_speed_or_fps(two_link_visual, kwargs):
    with pytest.raises(ConfigError):
        LiveViewer(two_link_visual, out=io.StringIO(), **kwargs)


# --------------------------------------------------------------------------- streaming


def test_streaming_a_simulation_changes_nothing_and_keeps_the_pace(two_link_visual):
    study = dp.paper_simulation()
    duration, speed, fps = 0.6, 2.0, 25

    def run(monitor=None):
        plant = dp.Plant(two_link_visual, study.plant)
        ctrl = dp.make_controller(
            "controller1", two_link_visual, study.law, study.reference, duration, gains=study.gains
        )
        return dp.simulate(plant, ctrl, study.reference, duration, monitor=monitor)

    plain = run()
    sent = []
    with LiveViewer(two_link_visual, speed=speed, fps=fps, out=io.StringIO()) as viewer:
        draw = viewer._draw

        def spy(q, t, q_ref):
            sent.append((t, q_ref is not None))
            draw(q, t, q_ref)

        viewer._draw = spy
        start = time.perf_counter()
        streamed = run(viewer.monitor(study.reference))
        wall = time.perf_counter() - start
    np.testing.assert_array_equal(plain.q, streamed.q)
    assert wall >= duration / speed - 0.05  # simulated time ran at twice the wall clock
    times = np.array([t for t, _ in sent])
    assert all(has_ref for _, has_ref in sent)  # the ghost follows the reference
    assert len(times) == pytest.approx(duration * fps, abs=2)
    assert np.all(np.diff(times) >= 1 / fps - 1e-9)


def test_show_skips_frames_closer_than_one_over_fps(two_link_visual):
    with LiveViewer(two_link_visual, speed=math.inf, fps=10, out=io.StringIO()) as viewer:
        q = two_link_visual.q_home
        drawn = [viewer.show(q, t) for t in np.arange(0, 1.0, 0.01)]
        assert sum(drawn) == 10
        assert viewer.show(q, 0.0)  # time going back: a new run starts


# --------------------------------------------------------------------------- in a browser


JS_GHOST_MATERIALS = """(paths) => paths.map((p) => {
  const out = [];
  viewer.scene_tree.find(p.split("/").filter((x) => x)).object.traverse((o) => {
    if (o.isMesh) out.push([o.material.transparent, o.material.opacity, o.material.color.getHex()]);
  });
  return out; })"""


JS_PATH_TYPE = (
    "() => viewer.scene_tree.find(['meshcat', 'paths', 'end_effector', '<object>']).object.type"
)


def wait_for(condition, what: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout  # the tab parses the meshes first
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.2)


@pytest.mark.parametrize("robot", ["two_link_planar", "ur5"])
def test_a_browser_tab_shows_the_static_page_scene(chromium, robot):  # noqa: F811
    """Each geometry's node, robot and ghost, at Pinocchio's oMg . diag(meshScale), the
    ghost translucent green, the paths drawn, and nothing fetched from elsewhere."""
    arm = load_arm(robot)
    rng = np.random.default_rng(0)
    q = arm.configuration(rng.uniform(-1, 1, arm.nv))
    q_ref = arm.configuration(rng.uniform(-1, 1, arm.nv))
    with LiveViewer(arm, speed=math.inf, out=io.StringIO()) as viewer:
        loaded = LoadedPage(chromium, viewer.url, ready="")
        try:
            assert viewer.wait_for_browser(30)
            assert viewer.clients == 1
            viewer.show(q, 0.0, q_ref)
            viewer.show(q_ref, 1.0, q_ref)
            nodes = viewer.scene.nodes  # {robot node path: geometry name}
            for root, qq in (("robot", q_ref), ("ghost", q_ref)):
                expected = geometry_placements(arm.model, viewer.scene.geometry_model, qq)
                paths = [p.replace("/robot/", f"/{root}/", 1) for p in nodes]

                def error(paths=paths, expected=expected):
                    got = world_matrices(loaded, paths)
                    return max(
                        np.abs(M - expected[n]).max()
                        for M, n in zip(got, nodes.values(), strict=True)
                    )

                wait_for(lambda error=error: error() < 1e-4, f"{root} not at its placements")
            ghosts = [p.replace("/robot/", "/ghost/", 1) for p in nodes]
            wait_for(lambda: all(loaded.evaluate(JS_GHOST_MATERIALS, ghosts)), "no ghost meshes")
            for materials in loaded.evaluate(JS_GHOST_MATERIALS, ghosts):
                for transparent, opacity, color in materials:
                    assert transparent and color == GHOST_COLOR
                    assert opacity == pytest.approx(GHOST_OPACITY)
            viewer._draw_trails()
            wait_for(lambda: loaded.evaluate(JS_PATH_TYPE) == "Line", "no end-effector path")
            origins = {r.split("/")[2] for r in loaded.requests}
            assert origins == {f"127.0.0.1:{viewer.server.ports[0]}"}, loaded.requests
            assert loaded.errors == []
        finally:
            loaded.close()
    assert viewer.clients == 0


# --------------------------------------------------------------------------- processes


@pytest.fixture(scope="module")
def saved(tmp_path_factory, two_link_visual):
    folder = tmp_path_factory.mktemp("live")
    synthetic_result(two_link_visual, duration=60.0).save(folder / "long.npz")
    synthetic_result(two_link_visual, duration=0.5).save(folder / "short.npz")
    return folder


def start(*argv: str) -> subprocess.Popen:
    """The command line (``dobac-pin ARGV``) in a process of its own."""
    return subprocess.Popen(
        [sys.executable, "-u", "-m", "dobac_pin.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def read_url(proc: subprocess.Popen, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            line = proc.stdout.readline()
            if line.startswith("Meshcat: open "):
                return line.split()[2]
            if not line and proc.poll() is not None:
                break
    proc.kill()
    raise AssertionError(f"no URL printed; stderr: {proc.stderr.read()}")


def port_of(url: str) -> int:
    return int(url.rsplit(":", 1)[1].split("/")[0])


@pytest.mark.parametrize(
    "sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 128 + signal.SIGTERM)]
)
def test_an_interrupted_live_playback_leaves_nothing(saved, sig, status):
    proc = start("play", str(saved / "long.npz"), "--meshcat", "--speed", "1")
    try:
        url = read_url(proc)
        ports = listening(proc.pid)
        assert {p for _, p in ports} >= {port_of(url)}
        assert {a for a, _ in ports} == {"127.0.0.1"}  # and on no other address
        assert psutil.Process(proc.pid).children(recursive=True) == []
        proc.send_signal(sig)
        assert proc.wait(timeout=20) == status
    finally:
        if proc.poll() is None:
            proc.kill()
    assert all(port_is_free(p) for _, p in ports)
    assert (
        not psutil.pid_exists(proc.pid) or psutil.Process(proc.pid).status() == psutil.STATUS_ZOMBIE
    )


def test_a_finished_live_playback_leaves_nothing(saved, two_link_visual):
    code = (
        "import math, dobac_pin as dp\nfrom dobac_pin.viz.live import play\n"
        "from dobac_pin.model import load_arm\n"
        f"result = dp.SimulationResult.load({str(saved / 'short.npz')!r})\n"
        "play(result, load_arm('two_link_planar'), speed=4)\n"
        "print('done')\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = read_url(proc)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert out.strip().endswith("done")
    assert port_is_free(port_of(url))


def test_play_in_process_with_a_browser_wait_that_times_out(two_link_visual):
    result = synthetic_result(two_link_visual, duration=0.3)
    out = io.StringIO()
    start_t = time.monotonic()
    play(result, two_link_visual, speed=math.inf, wait=0.3, out=out)
    assert 0.3 <= time.monotonic() - start_t < 10
    assert "waiting for a browser" in out.getvalue()

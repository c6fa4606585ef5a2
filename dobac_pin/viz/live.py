"""Live browser playback: the arm in a browser tab, moved as a run goes or a saved run
replays.

The viewer starts a Meshcat server on 127.0.0.1 in a thread of this process
(:mod:`.server`): it ends with the run (a context manager; the command line turns
SIGTERM into a clean exit), and since it is not a process of its own it can never be
left behind, whatever kills the run. A server the user already runs is used through its
``zmq_url`` instead (and left running). The tab shows the static page's scene
(:mod:`.scene`: each geometry as Pinocchio's MeshcatVisualizer loads and places it, the
translucent ghost at the reference, the paths), each frame one ``set_transform`` per node.

    with LiveViewer(arm, speed=1.0) as viewer:      # prints the URL to open
        result = simulate(plant, controller, reference, 20.0, monitor=viewer.monitor(reference))

    play(SimulationResult.load("out/ur5/dobac.npz"), arm, speed=0.5)
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

import numpy as np

from ..exceptions import ConfigError
from ..model.arm import Arm
from ..sim.result import SimulationResult
from .animation import frame_indices
from .camera import arm_points, camera_commands, camera_fit, reach_points
from .scene import (
    EE_COLOR,
    GHOST,
    ROBOT,
    ArmScene,
    end_effector_path,
    path_color,
    reference_path,
    style_commands,
    tool_positions,
)
from .server import LocalMeshcatServer, MeshcatClient, MeshcatServerError

__all__ = ["LiveViewer", "play", "LocalMeshcatServer", "MeshcatServerError"]

TRAIL_PERIOD = 0.5  # [s] wall-clock time between redraws of the growing paths


# --------------------------------------------------------------------------- the viewer


class LiveViewer:
    """The arm in a browser tab, moved from the simulation loop.

    With no ``zmq_url`` a :class:`LocalMeshcatServer` is started (127.0.0.1 only) and
    stopped by :meth:`close`; with one, that server is used and left running. The URL to
    open is printed to ``out``. :meth:`show` draws a configuration at simulation time t,
    at most ``fps`` frames per simulated second, waiting so that simulated time runs
    ``speed`` times as fast as the wall clock (``speed=math.inf``: no waiting).
    """

    def __init__(
        self,
        arm: Arm,
        zmq_url: str | None = None,
        speed: float = 1.0,
        fps: float = 30.0,
        ghost: bool = True,
        paths: bool = True,
        out: TextIO | None = None,
        timeout: float = 10.0,
    ) -> None:
        if not (speed > 0):
            raise ConfigError(
                "speed", speed, "must be > 0 (1 = real time, inf = as fast as possible)"
            )
        if not (math.isfinite(fps) and fps > 0):
            raise ConfigError("fps", fps, "must be finite and > 0 [frames/s]")
        self.arm = arm
        self.speed = float(speed)
        self.fps = float(fps)
        self.ghost = ghost
        self.paths = paths
        self.out = out if out is not None else sys.stdout
        self.server: LocalMeshcatServer | None = None
        self._client: MeshcatClient | None = None
        self._closed = False
        self._data = arm.model.createData()  # ours: the controller may use arm.data
        self.scene = ArmScene(arm)  # the arm as the static page draws it
        self._reset_clock()
        try:
            if zmq_url is None:
                self.server = LocalMeshcatServer(timeout=timeout)
                zmq_url = self.server.zmq_url
                self.url = self.server.web_url
                self._client = MeshcatClient(zmq_url, timeout)
            else:
                self._client = MeshcatClient(zmq_url, timeout)
                self.url = self._client.web_url()
            self.zmq_url = zmq_url
            self._load_scene()
        except BaseException:
            self.close()
            raise
        where = "dobac-pin's server, 127.0.0.1 only" if self.server else f"server at {zmq_url}"
        print(f"Meshcat: open {self.url} in a browser ({where})", file=self.out, flush=True)

    # -- life cycle

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect, and stop the server if this viewer started it (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._client is not None:
            self._client.close()
        if self.server is not None:
            self.server.close()

    @property
    def clients(self) -> int | None:
        """Browser tabs connected to our own server (None for a server we did not start)."""
        return self.server.clients if self.server is not None else None

    def wait_for_browser(self, timeout: float | None = None) -> bool:
        """Wait until a browser tab is connected (own server only; unlike meshcat's
        ``wait()`` this never hangs past ``timeout``). Returns whether one is."""
        if self.server is None:
            return False
        deadline = math.inf if timeout is None else time.monotonic() + timeout
        while self.server.clients == 0:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)
        return True

    # -- drawing

    def send(self, cmd: dict) -> None:
        if self._closed or self._client is None:
            raise MeshcatServerError("the live viewer is closed")
        self._client.send(cmd)

    def _load_scene(self) -> None:
        arm = self.arm
        # A live tab is meshcat's own page, which cannot clone: the ghost has its own objects.
        objects = self.scene.objects + (self.scene.ghost_objects() if self.ghost else [])
        for cmd in style_commands() + self.scene.floor_commands() + objects:
            self.send(cmd)
        self.send_camera(reach_points(arm))
        self._place(ROBOT, arm.q_home)
        if self.ghost:
            self._place(GHOST, arm.q_home)

    def send_camera(self, points: np.ndarray) -> None:
        """Place the camera to hold the points (m, 3) in view."""
        # A live tab's orbit controls look at the world origin (see camera_commands).
        for cmd in camera_commands(*camera_fit(points, target=np.zeros(3))):
            self.send(cmd)

    def aim(self, qs: np.ndarray) -> None:
        """Place the camera to hold the arm over the configurations qs."""
        self.send_camera(arm_points(self.arm, np.asarray(qs)))

    def _place(self, root: str, q: np.ndarray) -> None:
        for cmd in self.scene.transforms(root, q):
            self.send(cmd)

    def _reset_clock(self, t: float | None = None) -> None:
        self._t0 = t
        self._t_last = None
        self._wall0 = time.perf_counter()
        self._trail: list[np.ndarray] = []
        self._trail_ref: list[np.ndarray] = []
        self._trail_wall = -math.inf
        self._ref_fixed = False  # the whole reference path is drawn (replay of a result)

    def _due(self, t: float | None) -> bool:
        """Whether a frame at simulation time t is to be drawn (a time going back starts
        a new run: clock and paths restart)."""
        if t is None or self._t_last is None:
            return True
        if t < self._t_last - 1e-12:
            self._reset_clock()
            return True
        return t - self._t_last >= 1.0 / self.fps - 1e-9

    def _draw(self, q: np.ndarray, t: float | None, q_ref: np.ndarray | None) -> None:
        if t is not None:
            if self._t0 is None:
                self._t0, self._wall0 = t, time.perf_counter()
            if math.isfinite(self.speed):
                wait = self._wall0 + (t - self._t0) / self.speed - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
            self._t_last = t
        self._place(ROBOT, q)
        if q_ref is not None and self.ghost:
            self._place(GHOST, q_ref)
        if self.paths:
            self._trail.append(tool_positions(self.arm, np.asarray([q]), self._data)[0])
            if q_ref is not None:
                self._trail_ref.append(tool_positions(self.arm, np.asarray([q_ref]), self._data)[0])
            now = time.perf_counter()
            if now - self._trail_wall >= TRAIL_PERIOD:
                self._trail_wall = now
                self._draw_trails()

    def _draw_trails(self) -> None:
        color = getattr(self, "path_color", EE_COLOR)
        if len(self._trail) >= 2:
            self.send(end_effector_path(np.array(self._trail), color))
        if len(self._trail_ref) >= 2 and not self._ref_fixed:
            self.send(reference_path(np.array(self._trail_ref)))

    def show(self, q: np.ndarray, t: float | None = None, q_ref: np.ndarray | None = None) -> bool:
        """Draw the arm at q (and the ghost at q_ref) at simulation time t [s].

        Returns False when the frame is skipped (less than 1 / fps after the last one).
        """
        if not self._due(t):
            return False
        self._draw(
            np.asarray(q, dtype=float), t, None if q_ref is None else np.asarray(q_ref, dtype=float)
        )
        return True

    def monitor(self, reference=None):
        """A per-tick callback for :func:`dobac_pin.simulate` (``monitor=``): draws each
        new state here, at most ``fps`` frames per simulated second, and the ghost at
        ``reference``'s configuration."""

        def show(t: float, q: np.ndarray) -> None:
            if self._due(t):
                q_ref = None
                if reference is not None and self.ghost:
                    q_ref = self.arm.configuration(reference.sample(t).s)
                self._draw(np.array(q, dtype=float), t, q_ref)

        return show

    def play(self, result: SimulationResult) -> None:
        """Replay a saved run at this viewer's speed, ``fps`` frames per simulated second."""
        q = np.asarray(result.q, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.arm.nq:
            raise ConfigError(
                "result",
                f"q of shape {q.shape}",
                f"does not fit {self.arm.name} (nq = {self.arm.nq})",
            )
        times, idx = frame_indices(result, self.fps)
        self.path_color = path_color(result.controller)
        self.aim(np.concatenate([q[idx], result.q_ref[idx]]))
        self._reset_clock()
        self._ref_fixed = True
        if self.paths:
            full = tool_positions(self.arm, np.asarray(result.q_ref)[idx])
            self.send(reference_path(full))
        for t, i in zip(times, idx, strict=True):
            self._draw(q[i], float(t), np.asarray(result.q_ref[i], dtype=float))
        if self.paths:
            self._draw_trails()


def play(
    result: SimulationResult,
    arm: Arm,
    speed: float = 1.0,
    zmq_url: str | None = None,
    fps: float = 30.0,
    wait: float | None = None,
    out: TextIO | None = None,
) -> None:
    """Replay ``result`` in a browser at ``speed`` times real time.

    Starts a 127.0.0.1 server unless ``zmq_url`` names a running one, prints the URL,
    waits up to ``wait`` seconds (None: not at all; math.inf: until then) for a browser
    tab to connect to it, plays, and shuts the server down, also on Ctrl-C.
    """
    with LiveViewer(arm, zmq_url=zmq_url, speed=speed, fps=fps, out=out) as viewer:
        if wait is not None and viewer.server is not None:
            stream = viewer.out
            print("waiting for a browser to connect (Ctrl-C to stop)", file=stream, flush=True)
            viewer.wait_for_browser(None if math.isinf(wait) else wait)
        viewer.play(result)

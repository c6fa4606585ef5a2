"""Shared by the browser tests: Debian's headless Chromium, a page that records what it
fetched and logged, the scene's world placements read from a page, and a synthetic result."""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
VIEWPORT = {"width": 800, "height": 600}


@contextlib.contextmanager
def chromium_context(viewport=VIEWPORT):
    """A Playwright browser context on Debian's chromium, with a fresh profile
    (Playwright downloads nothing); skips the test when chromium is not installed."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} is missing (apt-get install -y chromium)")
    # Imported here, after the skip: a machine without Chromium need not have Playwright.
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="dobac-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS, viewport=viewport
        )
        yield context
        context.close()


@pytest.fixture(scope="module")
def chromium():
    """One headless Chromium for the module (import this fixture into the test module)."""
    with chromium_context() as context:
        yield context


class LoadedPage:
    """A page with every request it made and every error it logged; ``ready`` is the JS
    condition to wait for ("": none)."""

    def __init__(self, context, url: str, ready: str = "window.dobacReady === true") -> None:
        self.page = context.new_page()
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url)
        if ready:
            self.page.wait_for_function(ready, timeout=90_000)

    def evaluate(self, script: str, arg=None):
        return self.page.evaluate(script, arg)

    def close(self) -> None:
        self.page.close()


JS_WORLD_MATRICES = """(paths) => {
  const scene = viewer.scene;
  scene.updateMatrixWorld(true);
  const toWorld = scene.matrixWorld.clone().invert();  // the scene root turns z-up into y-up
  return paths.map((p) => {
    const node = viewer.scene_tree.find(p.split("/").filter((x) => x.length > 0)).object;
    return node.matrixWorld.clone().premultiply(toWorld).elements;
  });
}"""


def world_matrices(page, paths: list[str]) -> list[np.ndarray]:
    """The world (z-up) 4x4 placement of each scene node of a Meshcat page."""
    return [np.array(m).reshape(4, 4).T for m in page.evaluate(JS_WORLD_MATRICES, paths)]


def geometry_placements(model: pin.Model, gmodel: pin.GeometryModel, q) -> dict[str, np.ndarray]:
    """{geometry name: oMg . diag(meshScale)} at q, straight from Pinocchio."""
    data, gdata = model.createData(), gmodel.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, gmodel, gdata)
    return {
        g.name: gdata.oMg[i].homogeneous @ np.diag([*g.meshScale, 1.0])
        for i, g in enumerate(gmodel.geometryObjects)
    }


def synthetic_result(
    arm: dp.Arm, duration: float = 2.0, dt: float = 5e-3, controller="controller1", seed: int = 0
) -> dp.SimulationResult:
    """A smooth motion of every joint and a reference lagging it (no dynamics needed)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration / dt))) * dt
    phase = rng.uniform(0, 2 * np.pi, arm.nv)
    s = 0.6 * np.sin(1.7 * t[:, None] + phase)
    s_ref = 0.6 * np.sin(1.7 * (t[:, None] + 0.15) + phase)
    q = np.array([arm.configuration(x) for x in s])
    q_ref = np.array([arm.configuration(x) for x in s_ref])
    n, nv = len(t), arm.nv
    zeros = np.zeros((n, nv))
    return dp.SimulationResult(
        t=t,
        q=q,
        v=zeros,
        tau=zeros,
        q_ref=q_ref,
        s_ref=s_ref,
        v_ref=zeros,
        a_ref=zeros,
        z1=s - s_ref,
        lumped_true=zeros,
        lumped_hat=zeros,
        f_hat=zeros,
        xi_hat=zeros,
        value=np.zeros(n),
        wa_norm=np.zeros(n),
        wc_norm=np.zeros(n),
        saturated=np.zeros(n, bool),
        controller=controller,
        robot=arm.name,
        dt=dt,
        joint_names=tuple(arm.joint_names),
        meta={"robot": arm.name},
    )

"""Shared by the browser tests: Debian's headless Chromium and a synthetic result."""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync",
]  # fmt: skip
VIEWPORT = {"width": 800, "height": 600}


@contextlib.contextmanager
def chromium_context(viewport=VIEWPORT):
    """A Playwright browser context on Debian's chromium, with a fresh profile
    (Playwright downloads nothing); skips the test when chromium is not installed."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} is missing (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="dobac-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS, viewport=viewport
        )
        yield context
        context.close()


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
        t=t, q=q, v=zeros, tau=zeros, q_ref=q_ref, s_ref=s_ref, v_ref=zeros, a_ref=zeros,
        e=s - s_ref, lumped_true=zeros, lumped_hat=zeros, f_hat=zeros, xi_hat=zeros,
        value=np.zeros(n), wa_norm=np.zeros(n), wc_norm=np.zeros(n),
        saturated=np.zeros(n, bool), controller=controller, robot=arm.name, dt=dt,
        joint_names=tuple(arm.joint_names), meta={"robot": arm.name},
    )  # fmt: skip

"""The paper's two studies, run in full (40 s, indices over the last 20 s), against the
numbers the project has always produced (tests/data/paper_numbers.json).

Refactors must not move them: Controllers 1 and 2, pd and oracle on the Sec. 4.1 arm,
and the four controllers at each payload of the Sec. 4.2 rig, to 1e-12 relative, and
Controllers 1 and 2 (whose computation no refactor reorders) bit for bit.

The oracle's numbers are held as far as floating point carries them. Its tracking error
(2e-5 rad at most) is the difference of two angles of about 0.6 rad, whose resolution is
1.1e-16 rad (one unit in the last place), i.e. 6e-12 of its Mz: a change in the order of
its roundings (its torque is M_true w + h_true, two Pinocchio calls, where it once called
RNEA with w) moves its Mz by half of that. Its indices are held to 1e-15 rad (ten units
in the last place of the angle), and its estimate to what it is, the truth to rounding.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp

GOLDEN = json.loads((Path(__file__).parent / "data" / "paper_numbers.json").read_text())["runs"]
STUDIES = {
    "sim": dp.paper_simulation,
    "pay0": lambda: dp.paper_payload(0.0),
    "pay0.5": lambda: dp.paper_payload(0.5),
    "pay1": lambda: dp.paper_payload(1.0),
}


@pytest.mark.parametrize("tag", list(STUDIES))
def test_paper_numbers_unchanged(tag):
    spec = STUDIES[tag]()
    outcome = dp.run(spec)
    assert tuple(outcome.results) == ("controller1", "controller2", "pd", "oracle")
    for name, result in outcome.results.items():
        golden = GOLDEN[f"{tag}/{name}"]
        indices = dp.tracking_indices(result, spec.window)
        atol = 1e-15 if name == "oracle" else 0.0  # [rad]
        for key in ("Mz", "mu", "sigma"):
            if name in ("controller1", "controller2"):  # the same computation: bit for bit
                np.testing.assert_array_equal(indices[key], golden[key], err_msg=f"{tag}/{name}")
            np.testing.assert_allclose(
                indices[key], golden[key], rtol=1e-12, atol=atol, err_msg=f"{tag}/{name} {key}"
            )
        rel = dp.estimate_rel_rms(result, spec.window)
        if name == "oracle":
            assert np.all(rel < 1e-14), rel  # the truth, to rounding (was ~2e-16, and is)
        else:
            np.testing.assert_allclose(rel, golden["estimate_rel_rms"], rtol=1e-12, atol=0)

"""The paper's two studies, run in full (40 s, indices over the last 20 s), against the
numbers the project has always produced (tests/data/paper_numbers.json).

Refactors must not move them: Controllers 1 and 2, pd and oracle on the Sec. 4.1 arm,
and the four controllers at each payload of the Sec. 4.2 rig, to 1e-12 relative.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.runner import run_one

GOLDEN = json.loads((Path(__file__).parent / "data" / "paper_numbers.json").read_text())["runs"]
STUDIES = {"sim": dp.paper_simulation, "pay0": lambda: dp.paper_payload(0.0),
           "pay0.5": lambda: dp.paper_payload(0.5), "pay1": lambda: dp.paper_payload(1.0)}  # fmt: skip
CONTROLLERS = ("controller1", "controller2", "pd", "oracle")


@pytest.mark.parametrize("tag", list(STUDIES))
def test_paper_numbers_unchanged(tag):
    study = STUDIES[tag]()
    arm = study.arm()
    for name in CONTROLLERS:
        result = run_one(study, name, arm=arm)
        golden = GOLDEN[f"{tag}/{name}"]
        indices = dp.tracking_indices(result, study.window)
        for key in ("Mz", "mu", "sigma"):
            np.testing.assert_allclose(indices[key], golden[key], rtol=1e-12, atol=0,
                                       err_msg=f"{tag}/{name} {key}")  # fmt: skip
        np.testing.assert_allclose(dp.estimate_rel_rms(result, study.window),
                                   golden["estimate_rel_rms"], rtol=1e-12, atol=0)  # fmt: skip

"""The main job's yardstick (benchmarks/numpy_controller1.py: Controller 1 written the
plain way, numpy and Pinocchio in a Python loop) implements the same equations as the
package's compiled Controller 1: the two agree to rounding on the paper's arm."""

import importlib.util
from pathlib import Path

import numpy as np

import dobac_pin as dp

ROOT = Path(__file__).resolve().parents[1]


def load_yardstick():
    spec = importlib.util.spec_from_file_location(
        "numpy_controller1", ROOT / "benchmarks" / "numpy_controller1.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_numpy_controller1_equals_the_compiled_one():
    yardstick = load_yardstick()
    duration = 3.0
    plain = yardstick.run(yardstick.setup(duration))
    study = dp.paper_simulation().with_duration(duration).replace(controllers=("controller1",))
    outcome = dp.run(study, progress=False)
    compiled = outcome.records["controller1"]["Mz"]
    assert plain["ticks"] == round(duration / study.law.dt)
    np.testing.assert_allclose(plain["Mz"], compiled, rtol=1e-9, atol=0)
    assert min(plain["Mz"]) > 0  # the comparison is not of zeros

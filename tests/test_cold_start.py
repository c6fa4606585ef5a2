"""What a first run compiles: only its own controller's kernel and the tick kind it runs,
and what importing the package pulls in: no tuner, no plotting, no viewer.

Each case runs in a fresh interpreter with a fresh numba cache folder (``NUMBA_CACHE_DIR``),
as a first run after installing does, and reads back which compiled functions hold a
signature (compiled, or loaded from the cache) once the run is over."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# In the child: a 0.01 s pd run of the paper's simulation on its fused tick, then, for
# every numba dispatcher of the package, whether it holds a signature, by
# module.qualname.
PD_RUN = """
import json, sys, types
import numba.core.registry
import dobac_pin as dp
study = dp.paper_simulation()
arm = study.load_arm()
pd = dp.make_controller("pd", arm, study.law, study.reference, 0.01, gains=study.gains)
dp.simulate(dp.Plant(arm, study.plant), pd, study.reference, 0.01)
compiled = {}
for name, module in list(sys.modules.items()):
    if not name.startswith("dobac_pin") or not isinstance(module, types.ModuleType):
        continue
    for value in vars(module).values():
        if isinstance(value, numba.core.registry.CPUDispatcher):
            py = value.py_func
            compiled[f"{py.__module__}.{py.__qualname__}"] = bool(value.signatures)
        elif isinstance(value, tuple):  # TICK_STARTS, SENSED_TICK_STARTS
            for item in value:
                if isinstance(item, numba.core.registry.CPUDispatcher):
                    py = item.py_func
                    compiled[f"{py.__module__}.{py.__qualname__}"] = bool(item.signatures)
from dobac_pin.control.registry import kernel_code
from dobac_pin.sim import native
parts = sorted([name, -1 if code is None else code] for name, code in native._PARTS)
print(json.dumps({"compiled": compiled, "parts": parts, "pd": kernel_code(pd)}))
"""


def fresh_python(code: str, cache: Path) -> str:
    """``code``'s stdout, run by this interpreter from the checkout with numba's cache in
    the empty folder ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_a_first_pd_run_compiles_no_other_controllers_kernel(tmp_path):
    out = json.loads(fresh_python(PD_RUN, tmp_path).splitlines()[-1])
    compiled = out["compiled"]
    ran = {name for name, has in compiled.items() if has}
    # what the run needed: pd's kernel and its fused tick's end, and the compiled loop's
    # C functions of pd's start (its tick start inlined there), the RK4 stage and the end
    assert {"dobac_pin.control.pd.step", "dobac_pin.sim._kernels.tick_end"} <= ran
    assert out["parts"] == [["end", -1], ["stage", -1], ["start", out["pd"]]]
    others = ("dobac_kernel", "oracle", "ctc", "mob", "adrc", "dob", "critic", "actor", "rbf")
    for module in others:
        prefix = f"dobac_pin.control.{module}."
        assert prefix + "step" in compiled or module in ("critic", "actor", "rbf")
        assert not {name for name in ran if name.startswith(prefix)}, module
    # no other controller's tick start, no sensed tick, no batch (its dispatch over
    # every kernel, its parallel loops)
    assert not {name for name in ran if "_tick_start_" in name}  # inlined, as above
    assert "dobac_pin.control.registry.controller_step" in compiled
    assert not {name for name in ran if name.startswith("dobac_pin.sim.batch.")}
    assert "dobac_pin.control.registry.controller_step" not in ran
    # and the cache folder holds nothing of the other controllers either
    written = {p.name for p in tmp_path.rglob("*.nbi")}
    assert any(name.startswith("pd.step-") for name in written), written
    kernels_of_others = tuple(f"{module}." for module in others)
    assert not [name for name in written if name.startswith(kernels_of_others)], written


def test_importing_the_package_pulls_in_no_tuner_plotting_or_viewer(tmp_path):
    code = (
        "import sys, dobac_pin\n"
        "print(sorted(m for m in ('optuna', 'sqlalchemy', 'matplotlib', 'meshcat', 'mujoco')"
        " if m in sys.modules))\n"
        "dobac_pin.tune\n"
        "print('optuna' in sys.modules)\n"
    )
    before, after_tune = fresh_python(code, tmp_path).splitlines()[-2:]
    assert before == "[]"
    assert after_tune == "True"  # and dp.tune is there when asked for

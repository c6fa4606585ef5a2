"""dobac-pin compile: what it warms up covers every kernel and every kind of tick, a
warm-up compiles what a run then finds in memory, and bad input is one line."""

from __future__ import annotations

import pytest

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.control.registry import KERNEL_CLASSES, REGISTRY, kernel_code
from dobac_pin.sim import native
from dobac_pin.sim._kernels import SENSED_TICK_STARTS, TICK_STARTS
from dobac_pin.studies.precompile import KINDS, tasks, warm_up, warm_up_runs


def test_the_warm_ups_cover_every_kernel_and_every_kind_of_tick():
    todo = tasks()
    assert todo[0][1] == "batch" and [kind for _, kind in todo].count("batch") == 1
    single = [(name, kind) for name, kind in todo if kind != "batch"]
    assert len(single) == len(set(single)) == len(KERNEL_CLASSES) * len(KINDS)
    classes = {REGISTRY[name].cls for name, _ in single}
    assert classes == set(KERNEL_CLASSES)


def pd_code() -> int:
    study = dp.paper_simulation()
    arm = study.load_arm()
    pd = REGISTRY["pd"].build(
        arm, study.law, study.gains_for("pd", arm), study.reference, 1.0, None
    )
    return kernel_code(pd)


def test_a_warm_up_leaves_its_ticks_compiled_in_the_compiled_loop(monkeypatch):
    """After warming up pd's fused and sensed ticks in this process, the compiled loop's
    C functions of pd's tick starts are made (loaded from the cache or compiled here),
    which forked runs then find in memory, and so are the Python tick's starts (a run
    with a monitor takes them)."""
    code = pd_code()
    assert native.status()[0]
    monkeypatch.setattr(native, "_PARTS", {})  # none made yet in this process
    assert warm_up(("pd", "fused")) > 0
    assert warm_up(("pd", "sensed")) > 0
    assert ("start", code) in native._PARTS and ("sensed_start", code) in native._PARTS
    assert TICK_STARTS[code].signatures and SENSED_TICK_STARTS[code].signatures


def test_a_warm_up_leaves_its_ticks_compiled_in_the_python_tick(monkeypatch):
    """The same with the compiled loop off: the starts specialised to pd's kernel hold a
    compiled signature."""
    monkeypatch.setenv(native.ENV, "0")
    code = pd_code()
    assert warm_up(("pd", "fused")) > 0
    assert warm_up(("pd", "sensed")) > 0
    assert TICK_STARTS[code].signatures and SENSED_TICK_STARTS[code].signatures


def test_a_studys_runs_warm_up_each_shared_kernel_once_and_no_other(monkeypatch):
    """Controllers 1 and 2 share DOBAC's kernel: it is warmed up once, by the first of
    them; pd and oracle, one run each, compile in their own run's process."""
    monkeypatch.setattr(native, "_PARTS", {})  # none made yet in this process
    study = dp.paper_simulation()
    arm = study.load_arm()
    reference = study.build_reference(arm)
    names = ["pd", "controller2", "oracle", "controller1"]
    assert warm_up_runs(study, arm, reference, names) == ["controller2"]
    dobac = REGISTRY["controller1"].build(
        arm, study.law, study.gains_for("controller1", arm), study.reference, 1.0, None
    )
    assert ("start", kernel_code(dobac)) in native._PARTS  # the runs take the compiled loop
    assert warm_up_runs(study, arm, reference, ["pd", "oracle"]) == []
    assert warm_up_runs(study, arm, reference, ["controller1", "ac"]) == ["controller1"]


@pytest.mark.parametrize("workers", ["0", "-1", "two"])
def test_compile_refuses_a_bad_worker_count_in_one_line(workers, capsys):
    assert main(["compile", "--workers", workers]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert err.startswith("dobac-pin: ") and "--workers" in err

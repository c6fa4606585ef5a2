"""Every arm `dobac-pin robots` lists, on the MuJoCo plant: 5 s of DOBAC with the defaults,
against pd (the table of tests/test_any_arm_table.py, on the other engine).

MuJoCo enforces the URDF's joint limits, the Pinocchio plant does not: an arm whose default
reference leaves its limits (kinova: example-robot-data's home has joint 3 at -pi/2, its
URDF range is [0.33, 5.95]; panda_collision: joint 4 at 0, its range [-3.07, -0.07]) runs
from the middle of its limits instead, so both runs stay inside them. An arm MuJoCo cannot
build is refused with a MujocoModelError; the one listed arm refused (finger_edu) has a link
inertia that is not positive definite, which Pinocchio takes and MuJoCo does not.
"""

import re
import warnings
from xml.etree import ElementTree

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.model import fixed_base_candidates, load_arm
from dobac_pin.model.catalog import classify
from dobac_pin.model.validate import MimicJointError
from dobac_pin.plant.mujoco_plant import MujocoModelError, MujocoPlant
from dobac_pin.studies import defaults_for
from dobac_pin.studies.references import ReferenceLimitWarning, check_reference_limits

DURATION = 5.0  # [s]


def load(robot: str, **kwargs) -> dp.Arm:
    try:
        return load_arm(robot, **kwargs)
    except MimicJointError as exc:  # listed with its mimic joints locked
        return load_arm(robot, lock=[joint for joint, _ in exc.joints], **kwargs)


def settings_within_limits(robot: str):
    """The arm, its defaults and reference, from the middle of its joint limits if its
    default reference leaves them."""
    arm = load(robot)
    for attempt in ("default", "mid"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            settings = defaults_for(arm)
            reference = settings.build_reference(arm)
            check_reference_limits(arm, reference, DURATION)
        outside = [w for w in caught if issubclass(w.category, ReferenceLimitWarning)]
        lo, hi = arm.position_limits()
        # MuJoCo ignores a joint's limits when they are equal (double_pendulum's [0, 0])
        if not outside or attempt == "mid" or np.all((lo == hi) | ~np.isfinite(lo)):
            return arm, settings, reference
        arm = load(robot, q_home="mid")
    raise AssertionError("unreachable")


def urdf_inertia_eigenvalues(urdf: str, link: str) -> np.ndarray:
    """The eigenvalues of a link's rotational inertia, read from the URDF file itself."""
    element = ElementTree.parse(urdf).getroot().find(f"link[@name='{link}']/inertial/inertia")
    i = {k: float(element.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    return np.linalg.eigvalsh(
        [
            [i["ixx"], i["ixy"], i["ixz"]],
            [i["ixy"], i["iyy"], i["iyz"]],
            [i["ixz"], i["iyz"], i["izz"]],
        ]
    )


@pytest.mark.parametrize("robot", fixed_base_candidates())
def test_dobac_tracks_better_than_pd_on_mujoco_on_every_listed_arm(robot):
    try:
        arm = load(robot)
    except dp.ModelError:  # not listed by `dobac-pin robots` (tests/test_any_arm_table.py)
        return
    if classify(arm.model)[0] != "arm":
        return  # listed as another fixed-base model, not an arm
    arm, settings, reference = settings_within_limits(robot)
    try:
        MujocoPlant(arm, settings.plant)
    except MujocoModelError as exc:  # the reason, checked on the URDF itself
        found = re.search(
            r"'inertia must have positive eigenvalues'.*Element name '([^']+)'", str(exc)
        )
        assert found, (robot, str(exc))
        assert urdf_inertia_eigenvalues(arm.urdf, found.group(1)).min() <= 0, str(exc)
        return
    mz = {}
    for name in ("dobac", "pd"):
        plant = MujocoPlant(arm, settings.plant)
        ctrl = dp.make_controller(
            name, arm, settings.law, reference, DURATION, plant=plant, gains=settings.gains
        )
        result = dp.simulate(plant, ctrl, reference, DURATION)  # raises if it diverges
        assert result.meta["engine"] == "mujoco"
        assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.tau))
        mz[name] = dp.tracking_indices(result, DURATION / 2)["Mz"]
    assert np.linalg.norm(mz["dobac"]) < np.linalg.norm(mz["pd"]), (robot, mz)
    assert np.all(mz["dobac"] <= mz["pd"] * 1.05), (robot, mz)

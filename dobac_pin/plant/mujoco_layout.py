"""Where each of the arm's Pinocchio coordinates lives in a MuJoCo model: the joint kinds
the MuJoCo plant maps (a continuous joint is Pinocchio's (cos, sin), nq = 2, and a MuJoCo
hinge's one angle) and the index maps of qpos, qvel and ctrl."""

from __future__ import annotations

import mujoco
import numpy as np

from ..model.arm import Arm

# Pinocchio joints and the MuJoCo joint each one is (CIRCLE: Pinocchio's (cos, sin), nq = 2,
# a MuJoCo hinge's one angle).
HINGE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
CIRCLE = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)
SLIDE = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def joint_kind(shortname: str) -> str:
    """ "hinge", "circle" (a continuous joint) or "slide" for a Pinocchio joint's short
    name; "" for a joint with no MuJoCo counterpart in the plant."""
    for kind, names in (("hinge", HINGE), ("circle", CIRCLE), ("slide", SLIDE)):
        if shortname in names:
            return kind
    return ""


class JointLayout:
    """Where each Pinocchio coordinate lives in MuJoCo's qpos, qvel and ctrl."""

    def __init__(self, arm: Arm, m: mujoco.MjModel) -> None:
        model = arm.model
        same_pin, same_mj, circle_pin, circle_mj = [], [], [], []
        self.dofs = np.empty(model.nv, dtype=int)  # MuJoCo dof of each Pinocchio velocity
        self.ctrl = np.empty(model.nv, dtype=int)  # the actuator of each Pinocchio velocity
        for jid in range(1, model.njoints):
            j = model.joints[jid]
            k = m.joint(model.names[jid]).id
            self.dofs[j.idx_v] = m.jnt_dofadr[k]
            self.ctrl[j.idx_v] = m.actuator(f"motor_{model.names[jid]}").id
            if joint_kind(j.shortname()) == "circle":
                circle_pin.append(j.idx_q)
                circle_mj.append(m.jnt_qposadr[k])
            else:
                same_pin.append(j.idx_q)
                same_mj.append(m.jnt_qposadr[k])
        self.same_pin, self.same_mj = np.array(same_pin, int), np.array(same_mj, int)
        self.circle_pin, self.circle_mj = np.array(circle_pin, int), np.array(circle_mj, int)
        self.identity = (
            len(circle_pin) == 0
            and np.array_equal(self.same_mj, np.arange(m.nq))
            and np.array_equal(self.same_pin, np.arange(m.nq))
            and np.array_equal(self.dofs, np.arange(m.nv))
        )

    def to_mujoco(self, q: np.ndarray, v: np.ndarray, d: mujoco.MjData) -> None:
        if self.identity:
            d.qpos[:] = q
            d.qvel[:] = v
            return
        qpos = d.qpos
        qpos[self.same_mj] = q[self.same_pin]
        qpos[self.circle_mj] = np.arctan2(q[self.circle_pin + 1], q[self.circle_pin])
        d.qvel[self.dofs] = v

    def from_mujoco(self, d: mujoco.MjData, q: np.ndarray, v: np.ndarray) -> None:
        if self.identity:
            q[:] = d.qpos
            v[:] = d.qvel
            return
        qpos = d.qpos
        q[self.same_pin] = qpos[self.same_mj]
        q[self.circle_pin] = np.cos(qpos[self.circle_mj])
        q[self.circle_pin + 1] = np.sin(qpos[self.circle_mj])
        v[:] = d.qvel[self.dofs]

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """A MuJoCo dof-ordered vector (qacc, qfrc_*) in Pinocchio's velocity order (a copy)."""
        return x[self.dofs]

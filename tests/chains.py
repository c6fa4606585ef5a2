"""A generator of long serial chains: N revolute joints joined by 5 cm links.

The chain hangs from its base along -z (the stable equilibrium at q = 0), its joints
alternating about x and y, each link a 5 cm rod of 0.1 kg. Every motor is sized for its
load: the effort limit of joint j is a hundred times the gravity torque of the links it
carries held horizontally (room for the inertial torques of a whole-chain swing: a
joint that saturates leaves its neighbours' torques unbalanced, and on links this light
that whips the chain beyond any velocity bound within milliseconds). A valid, well-posed
but ill-conditioned arm: the mass matrix of a long chain spans many decades.
"""

from __future__ import annotations

LINK = 0.05  # [m]
MASS = 0.1  # [kg]
RADIUS = 0.01  # [m] of the rod
EFFORT_MARGIN = 100  # effort limit / gravity torque of the carried links held horizontally


def chain_urdf(n: int, name: str | None = None) -> str:
    """The URDF text of an n-joint chain of 5 cm links (see the module docstring)."""
    iyy = MASS * (3 * RADIUS**2 + LINK**2) / 12  # a solid rod about its centre [kg m^2]
    izz = MASS * RADIUS**2 / 2
    links = ['<link name="base"/>']
    joints = []
    for i in range(n):
        carried = n - i  # links beyond joint i
        effort = EFFORT_MARGIN * 9.81 * MASS * LINK * carried**2 / 2  # [N m]
        axis = "1 0 0" if i % 2 else "0 1 0"
        parent = "base" if i == 0 else f"link{i - 1}"
        links.append(
            f'<link name="link{i}"><inertial><origin xyz="0 0 {-LINK / 2}"/>'
            f'<mass value="{MASS}"/><inertia ixx="{iyy:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        joints.append(
            f'<joint name="joint{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="0 0 {-LINK if i else 0}"/>'
            f'<axis xyz="{axis}"/><limit lower="-2.5" upper="2.5" effort="{effort:.6g}" '
            'velocity="10"/></joint>'
        )
    links.append('<link name="tip"/>')
    joints.append(
        f'<joint name="tip_joint" type="fixed"><parent link="link{n - 1}"/><child link="tip"/>'
        f'<origin xyz="0 0 {-LINK}"/></joint>'
    )
    body = "".join(links) + "".join(joints)
    return f'<?xml version="1.0"?><robot name="{name or f"chain{n}"}">{body}</robot>'

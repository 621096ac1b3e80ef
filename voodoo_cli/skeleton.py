"""The joints of the recording contract (H-Anim names) and the bones between them.

``l_`` is the person's own left side. Positions are in metres in ``world`` (z up, floor z = 0).
"""

from __future__ import annotations

#: The joints of ``recording-format.md``, in this order wherever a joint axis appears in an array.
JOINT_NAMES: tuple[str, ...] = (
    "humanoid_root",
    "vc7",
    "skullbase",
    "skull_vertex",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)

JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

#: Parent of each joint in the kinematic tree rooted at ``humanoid_root`` (None for the root).
JOINT_PARENT: dict[str, str | None] = {
    "humanoid_root": None,
    "vc7": "humanoid_root",
    "skullbase": "vc7",
    "skull_vertex": "skullbase",
    "l_shoulder": "vc7",
    "l_elbow": "l_shoulder",
    "l_wrist": "l_elbow",
    "r_shoulder": "vc7",
    "r_elbow": "r_shoulder",
    "r_wrist": "r_elbow",
    "l_hip": "humanoid_root",
    "l_knee": "l_hip",
    "l_ankle": "l_knee",
    "r_hip": "humanoid_root",
    "r_knee": "r_hip",
    "r_ankle": "r_knee",
}

#: Bones as (parent joint, child joint) pairs, in JOINT_NAMES order of the child.
BONES: tuple[tuple[str, str], ...] = tuple(
    (parent, child) for child, parent in JOINT_PARENT.items() if parent is not None
)

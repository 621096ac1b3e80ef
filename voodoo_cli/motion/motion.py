"""The Motion type: a person's joints and body-segment orientations over time, and its kinematics.

Frames: ``world`` is z up with the floor at z = 0, metres. A Motion as returned by the library
starts with the pelvis above the origin, the person facing +x.

Orientation convention (ROS body frame, right-handed): the columns of each (3, 3) orientation are
the segment's forward (x), its left (y) and up (z) axes in ``world``. In the neutral standing pose
(arms hanging at the sides, palms towards the thighs, looking straight ahead, feet pointing
forward) every orientation equals the torso's. Hence:

* a limb (upper arm, forearm, thigh, shin) runs from its joint DOWN its -z axis to its child
  joint: ``joints[child] - joints[joint]`` is parallel to ``-orientations[joint][:, 2]``;
* torso (``humanoid_root`` -> ``vc7``), neck (``vc7`` -> ``skullbase``) and head (``skullbase`` ->
  ``skull_vertex``) run UP their +z axis;
* the hips hang off the torso's frame at ``humanoid_root``, the shoulders off the torso's frame at
  ``vc7`` (a nod of the neck does not move the shoulders);
* the hand hangs from the wrist along the wrist orientation's -z, the foot points from the ankle
  along the ankle orientation's +x; the face looks along the head's +x.

``l_`` is the person's own left side (+y of the torso at rest).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES, JOINT_PARENT

#: The joints that carry a body segment (the segment that starts at the joint): every joint.
SEGMENTS: tuple[str, ...] = JOINT_NAMES

#: For each child joint: the segment whose frame its offset from the parent joint is fixed in.
OFFSET_FRAME: dict[str, str] = {
    "vc7": "humanoid_root",
    "skullbase": "vc7",
    "skull_vertex": "skullbase",
    "l_shoulder": "humanoid_root",
    "l_elbow": "l_shoulder",
    "l_wrist": "l_elbow",
    "r_shoulder": "humanoid_root",
    "r_elbow": "r_shoulder",
    "r_wrist": "r_elbow",
    "l_hip": "humanoid_root",
    "l_knee": "l_hip",
    "l_ankle": "l_knee",
    "r_hip": "humanoid_root",
    "r_knee": "r_hip",
    "r_ankle": "r_knee",
}

#: Hip joints sit this far below the pelvis centre per metre of lateral offset.
_HIP_DROP = 0.30
#: Shoulder joints sit this far below vc7 per metre of lateral offset.
_SHOULDER_DROP = 0.20


def _unit(v: tuple[float, float, float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


#: Direction of each bone (parent joint -> child joint) in the frame :data:`OFFSET_FRAME` names,
#: unit vectors; the bone's length comes from :meth:`Subject.bone_lengths`.
BONE_DIRECTION: dict[str, np.ndarray] = {
    "vc7": _unit((0, 0, 1)),
    "skullbase": _unit((0, 0, 1)),
    "skull_vertex": _unit((0, 0, 1)),
    "l_shoulder": _unit((0, 1, -_SHOULDER_DROP)),
    "l_elbow": _unit((0, 0, -1)),
    "l_wrist": _unit((0, 0, -1)),
    "r_shoulder": _unit((0, -1, -_SHOULDER_DROP)),
    "r_elbow": _unit((0, 0, -1)),
    "r_wrist": _unit((0, 0, -1)),
    "l_hip": _unit((0, 1, -_HIP_DROP)),
    "l_knee": _unit((0, 0, -1)),
    "l_ankle": _unit((0, 0, -1)),
    "r_hip": _unit((0, -1, -_HIP_DROP)),
    "r_knee": _unit((0, 0, -1)),
    "r_ankle": _unit((0, 0, -1)),
}

#: Lateral offsets (hips, shoulders) are given as a length; their lateral part is this fraction.
LATERAL_FRACTION: dict[str, float] = {
    "l_shoulder": float(BONE_DIRECTION["l_shoulder"][1]),
    "r_shoulder": float(-BONE_DIRECTION["r_shoulder"][1]),
    "l_hip": float(BONE_DIRECTION["l_hip"][1]),
    "r_hip": float(-BONE_DIRECTION["r_hip"][1]),
}

_PARENT_INDEX: dict[str, int] = {
    c: JOINT_INDEX[p] for c, p in JOINT_PARENT.items() if p is not None
}

#: Pairs of joints that swap under a left/right mirror (index into JOINT_NAMES).
MIRROR_PERMUTATION: np.ndarray = np.array(
    [
        JOINT_INDEX[n.replace("l_", "r_", 1) if n.startswith("l_") else n.replace("r_", "l_", 1)]
        for n in JOINT_NAMES
    ]
)


@dataclass(eq=False)
class Motion:
    """A person's movement: joint positions and segment orientations at a fixed frame rate.

    ``joints`` (T, 16, 3) metres in ``world``, JOINT_NAMES order; ``orientations`` (T, 16, 3, 3)
    the world rotation of the segment that starts at each joint (see the module docstring);
    ``props`` named (4, 4) poses of objects of the scene, e.g. ``"chair"``: the centre of the top
    of a seat (x = the direction the seat faces, z up) for ``sit_down``.
    """

    name: str
    fps: float
    joints: np.ndarray
    orientations: np.ndarray
    props: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Seconds covered: frame count / fps."""
        return self.joints.shape[0] / self.fps

    @property
    def times(self) -> np.ndarray:
        """(T,) seconds of each frame from the first."""
        return np.arange(self.joints.shape[0]) / self.fps

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> "Motion":
        """The motion moved rigidly: ``p' = rotation @ p + translation`` (rotation (3, 3))."""
        rot = np.asarray(rotation, dtype=float)
        trans = np.asarray(translation, dtype=float)
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = trans
        return Motion(
            name=self.name,
            fps=self.fps,
            joints=self.joints @ rot.T + trans,
            orientations=np.einsum("ij,tkjl->tkil", rot, self.orientations),
            props={k: pose @ v for k, v in self.props.items()},
        )


def forward_kinematics(
    root_position: np.ndarray, orientations: np.ndarray, bone_lengths: dict[str, float]
) -> np.ndarray:
    """Joint positions from the pelvis position and the segment orientations.

    ``root_position`` (T, 3) metres, ``orientations`` (T, 16, 3, 3), ``bone_lengths`` metres by
    child joint name. Returns (T, 16, 3): every bone has exactly its length.
    """
    joints = np.empty(orientations.shape[:2] + (3,))
    joints[:, 0] = root_position
    for child in JOINT_NAMES[1:]:
        parent = _PARENT_INDEX[child]
        frame = orientations[:, JOINT_INDEX[OFFSET_FRAME[child]]]
        offset = bone_lengths[child] * BONE_DIRECTION[child]
        joints[:, JOINT_INDEX[child]] = joints[:, parent] + frame @ offset
    return joints


# --- rotations, vectorised over any leading axes -----------------------------------------------


def rot_x(angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about x by ``angle`` (..., radians)."""
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(np.shape(c) + (3, 3))


def rot_y(angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about y by ``angle`` (..., radians)."""
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(np.shape(c) + (3, 3))


def rot_z(angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about z by ``angle`` (..., radians)."""
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(np.shape(c) + (3, 3))


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def frame_from_z_and_x(z_axis: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """(..., 3, 3) right-handed frames with +z along ``z_axis`` and +x as close to ``x_hint``.

    ``x_hint`` must not be parallel to ``z_axis``; both (..., 3).
    """
    z = normalize(z_axis)
    x = normalize(x_hint - np.sum(x_hint * z, axis=-1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def swing_to(frames: np.ndarray, z_axis: np.ndarray) -> np.ndarray:
    """Frames turned by the smallest rotation that takes their +z onto ``z_axis`` (..., 3).

    Keeps the twist of each frame about its own axis; ``frames`` (..., 3, 3).
    """
    z_old = frames[..., :, 2]
    z_new = normalize(z_axis)
    axis = np.cross(z_old, z_new)
    sin = np.linalg.norm(axis, axis=-1)
    cos = np.sum(z_old * z_new, axis=-1)
    angle = np.arctan2(sin, cos)
    return axis_angle(normalize(axis), angle) @ frames


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``angle`` (..., radians) about unit ``axis`` (..., 3), Rodrigues."""
    k = np.zeros(np.shape(axis)[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -axis[..., 2], axis[..., 1]
    k[..., 1, 0], k[..., 1, 2] = axis[..., 2], -axis[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -axis[..., 1], axis[..., 0]
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def mirrored(motion: Motion) -> Motion:
    """The motion mirrored in the x-z plane (y -> -y) with left and right exchanged."""
    flip = np.diag([1.0, -1.0, 1.0])
    joints = motion.joints[:, MIRROR_PERMUTATION] @ flip
    # A mirrored body frame keeps forward and up mirrored and its left is the mirror of the right.
    orient = flip @ motion.orientations[:, MIRROR_PERMUTATION] @ flip
    props = {k: _mirror_pose(v, flip) for k, v in motion.props.items()}
    return Motion(motion.name, motion.fps, joints, orient, props)


def _mirror_pose(pose: np.ndarray, flip: np.ndarray) -> np.ndarray:
    out = pose.copy()
    out[:3, :3] = flip @ pose[:3, :3] @ flip
    out[:3, 3] = flip @ pose[:3, 3]
    return out

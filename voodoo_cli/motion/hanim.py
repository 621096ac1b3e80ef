"""Name maps from motion-capture skeletons to the 16 H-Anim joints of the recording contract.

Three namings are known: Bandai-Namco (``Hips``, ``UpperArm_L`` ...), CMU as converted by
cgspeed/fairmotion (``Hips``, ``LeftArm`` ...) and CMU from the ASF names (``root``, ``lhumerus``
...). ``humanoid_root`` is the pelvis centre, ``vc7`` the base of the neck, ``skullbase`` the
head joint on top of the neck, ``skull_vertex`` the End Site above the head joint (or, where the
head has none, a point a head's height above it along the neck). ``l_`` is the person's left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.bvh import BvhClip, to_world
from voodoo_cli.skeleton import JOINT_NAMES

#: H-Anim joint -> BVH joint name, per naming; "toe" names the toe joint the foot points to.
NAME_MAPS: dict[str, dict[str, str]] = {
    "bandai-namco": {
        "humanoid_root": "Hips", "vc7": "Neck", "skullbase": "Head", "skull_vertex": "Head",
        "l_shoulder": "UpperArm_L", "l_elbow": "LowerArm_L", "l_wrist": "Hand_L",
        "r_shoulder": "UpperArm_R", "r_elbow": "LowerArm_R", "r_wrist": "Hand_R",
        "l_hip": "UpperLeg_L", "l_knee": "LowerLeg_L", "l_ankle": "Foot_L",
        "r_hip": "UpperLeg_R", "r_knee": "LowerLeg_R", "r_ankle": "Foot_R",
        "l_toe": "Toes_L", "r_toe": "Toes_R",
    },
    "cmu": {
        "humanoid_root": "Hips", "vc7": "Neck", "skullbase": "Head", "skull_vertex": "Head",
        "l_shoulder": "LeftArm", "l_elbow": "LeftForeArm", "l_wrist": "LeftHand",
        "r_shoulder": "RightArm", "r_elbow": "RightForeArm", "r_wrist": "RightHand",
        "l_hip": "LeftUpLeg", "l_knee": "LeftLeg", "l_ankle": "LeftFoot",
        "r_hip": "RightUpLeg", "r_knee": "RightLeg", "r_ankle": "RightFoot",
        "l_toe": "LeftToeBase", "r_toe": "RightToeBase",
    },
    "cmu-asf": {
        "humanoid_root": "root", "vc7": "lowerneck", "skullbase": "head", "skull_vertex": "head",
        "l_shoulder": "lhumerus", "l_elbow": "lradius", "l_wrist": "lwrist",
        "r_shoulder": "rhumerus", "r_elbow": "rradius", "r_wrist": "rwrist",
        "l_hip": "lfemur", "l_knee": "ltibia", "l_ankle": "lfoot",
        "r_hip": "rfemur", "r_knee": "rtibia", "r_ankle": "rfoot",
        "l_toe": "ltoes", "r_toe": "rtoes",
    },
}

#: Candidate lengths of one file unit in metres: centimetres, CMU units (inch / 0.45), inches,
#: metres, millimetres. The one that makes the skeleton closest to 1.7 m tall is taken.
UNIT_CANDIDATES_M: tuple[float, ...] = (0.01, 0.0254 / 0.45, 0.0254, 1.0, 0.001)

_TYPICAL_HEIGHT_M = 1.7


@dataclass(frozen=True)
class HanimClip:
    """A motion capture clip on the H-Anim joints, in ``world`` axes and metres.

    ``joints`` (T, 16, 3) and ``toes`` (T, 2, 3) (left, right) metres; ``rotations`` (T, 16, 3, 3)
    the mocap joint frames (NOT the orientation convention of :mod:`motion`; only their change
    over time is meaningful), ``naming`` one of :data:`NAME_MAPS`, ``unit_m`` the file unit.
    """

    joints: np.ndarray
    rotations: np.ndarray
    toes: np.ndarray
    fps: float
    naming: str
    unit_m: float

    def height(self) -> float:
        """Standing height estimate (m): the chain ankle..vertex stretched, plus an ankle height.

        Uses the first frame's bone lengths (the sum does not depend on the pose).
        """
        return skeleton_height(self.joints[0])

    def plausible(self, max_speed: float = 7.0) -> "HanimClip":
        """The longest run of frames in which no joint moves faster than ``max_speed`` (m/s).

        Drops reference poses and marker glitches (a T-pose first frame, an arm flicking).
        """
        speed = np.linalg.norm(np.diff(self.joints, axis=0), axis=2).max(axis=1) * self.fps
        cuts = np.concatenate([[-1], np.nonzero(speed > max_speed)[0], [speed.shape[0]]])
        k = int(np.argmax(np.diff(cuts)))
        start, stop = cuts[k] + 1, cuts[k + 1] + 1
        return HanimClip(self.joints[start:stop], self.rotations[start:stop],
                         self.toes[start:stop], self.fps, self.naming, self.unit_m)


def skeleton_height(joints: np.ndarray) -> float:
    """Height (m) of a person with joints (16, 3) standing upright: leg + torso + neck + head."""
    ix = {n: i for i, n in enumerate(JOINT_NAMES)}

    def bone(a: str, b: str) -> float:
        return float(np.linalg.norm(joints[ix[a]] - joints[ix[b]]))

    leg = 0.5 * (bone("l_hip", "l_knee") + bone("l_knee", "l_ankle")
                 + bone("r_hip", "r_knee") + bone("r_knee", "r_ankle"))
    hips = 0.5 * (joints[ix["l_hip"]] + joints[ix["r_hip"]])
    pelvis = float(np.linalg.norm(hips - joints[ix["humanoid_root"]]))
    upper = bone("humanoid_root", "vc7") + bone("vc7", "skullbase") + bone("skullbase",
                                                                           "skull_vertex")
    # The ankle joint sits about 4 % of the height above the floor (Drillis-Contini).
    return (leg + pelvis + upper) / (1.0 - 0.039)


def naming_of(clip: BvhClip) -> str:
    """Which of :data:`NAME_MAPS` the clip's joint names follow; VoodooError if none."""
    names = {j.name for j in clip.joints}
    for naming, table in NAME_MAPS.items():
        if set(table.values()) <= names:
            return naming
    raise VoodooError("BVH joint names are neither Bandai-Namco nor CMU: cannot map them to H-Anim")


def to_hanim(clip: BvhClip, unit_m: float | None = None) -> HanimClip:
    """The clip on the 16 H-Anim joints in ``world`` (z up, metres).

    ``unit_m`` the length of a file unit; None picks it from :data:`UNIT_CANDIDATES_M` by the
    skeleton's height.
    """
    naming = naming_of(clip)
    table = NAME_MAPS[naming]
    positions, rotations, ends = clip.forward_kinematics()
    index = [clip.index(table[name]) for name in JOINT_NAMES]
    joints = positions[:, index].copy()
    rots = rotations[:, index].copy()
    toes = positions[:, [clip.index(table["l_toe"]), clip.index(table["r_toe"])]]

    head = clip.index(table["skullbase"])
    vertex = JOINT_NAMES.index("skull_vertex")
    end = clip.end_site_of(head)
    neck = joints[:, JOINT_NAMES.index("skullbase")] - joints[:, JOINT_NAMES.index("vc7")]
    if end is not None and np.linalg.norm(clip.end_sites[end][1]) > 1e-9:
        joints[:, vertex] = ends[:, end]
    else:
        # No head End Site: put the vertex 1.6 neck lengths above the head joint along the neck.
        joints[:, vertex] = joints[:, JOINT_NAMES.index("skullbase")] + 1.6 * neck

    if unit_m is None:
        raw_height = skeleton_height(joints[0])
        if raw_height <= 0:
            raise VoodooError("BVH skeleton has no extent: cannot infer its unit")
        unit_m = min(UNIT_CANDIDATES_M,
                     key=lambda u: abs(np.log(u * raw_height / _TYPICAL_HEIGHT_M)))
    world_joints, world_rots = to_world(joints, rots, unit_m)
    world_toes, _ = to_world(toes, rots[:, :2], unit_m)
    return HanimClip(world_joints, world_rots, world_toes, clip.fps, naming, unit_m)

"""Postures of the tracker's shape (duck-typed like ``voodoo_cli.tracker.tracker.Posture``) for the
tests of ``voodoo_cli.tracks``: a person of ten limbs that walks, bows and waves.

Limb frames as in the body model: z along the limb (bottom ellipse at z = 0), x forward. Joints
are the limbs' points mapped into world, plus a few millimetres of noise so that bone lengths
vary from frame to frame as a tracker's do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from voodoo_cli.recording.frames import Transform

#: limb -> (parent limb, origin in the parent frame, rest rotation vector, points in the limb frame)
LIMBS = {
    "torso": (None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
              {"humanoid_root": (0, 0, 0), "vc7": (0, 0, 0.55), "l_shoulder": (0, 0.19, 0.50),
               "r_shoulder": (0, -0.19, 0.50), "l_hip": (0, 0.09, 0), "r_hip": (0, -0.09, 0)}),
    "head": ("torso", (0, 0, 0.55), (0, 0, 0), {"skullbase": (0, 0, 0.09), "skull_vertex": (0, 0, 0.26)}),
    "l_upper_arm": ("torso", (0, 0.19, 0.50), (np.pi, 0, 0), {"l_elbow": (0, 0, 0.30)}),
    "l_lower_arm": ("l_upper_arm", (0, 0, 0.30), (0, 0, 0), {"l_wrist": (0, 0, 0.26)}),
    "r_upper_arm": ("torso", (0, -0.19, 0.50), (np.pi, 0, 0), {"r_elbow": (0, 0, 0.30)}),
    "r_lower_arm": ("r_upper_arm", (0, 0, 0.30), (0, 0, 0), {"r_wrist": (0, 0, 0.26)}),
    "l_upper_leg": ("torso", (0, 0.09, 0), (np.pi, 0, 0), {"l_knee": (0, 0, 0.44)}),
    "l_lower_leg": ("l_upper_leg", (0, 0, 0.44), (0, 0, 0), {"l_ankle": (0, 0, 0.43)}),
    "r_upper_leg": ("torso", (0, -0.09, 0), (np.pi, 0, 0), {"r_knee": (0, 0, 0.44)}),
    "r_lower_leg": ("r_upper_leg", (0, 0, 0.44), (0, 0, 0), {"r_ankle": (0, 0, 0.43)}),
}

#: (a0, b0, a1, b1, length) per limb
SHAPES = {
    "torso": (0.10, 0.15, 0.11, 0.17, 0.55), "head": (0.06, 0.06, 0.10, 0.085, 0.26),
    "l_upper_arm": (0.05, 0.05, 0.04, 0.04, 0.30), "l_lower_arm": (0.04, 0.04, 0.035, 0.045, 0.36),
    "r_upper_arm": (0.05, 0.05, 0.04, 0.04, 0.30), "r_lower_arm": (0.04, 0.04, 0.035, 0.045, 0.36),
    "l_upper_leg": (0.08, 0.08, 0.055, 0.055, 0.44), "l_lower_leg": (0.05, 0.05, 0.04, 0.04, 0.47),
    "r_upper_leg": (0.08, 0.08, 0.055, 0.055, 0.44), "r_lower_leg": (0.05, 0.05, 0.04, 0.04, 0.47),
}

KINDS = ("free", "body", "limb", "point", "line", "band")


@dataclass
class Fit:
    n_points: int
    residual: float
    lost: bool


@dataclass
class Correspondences:
    data: np.ndarray
    model: np.ndarray
    limb: np.ndarray
    kind: np.ndarray


@dataclass
class Posture:
    stamp: float
    limb_poses: dict[str, Transform]
    joints: dict[str, np.ndarray]
    points: dict[str, np.ndarray] = field(default_factory=dict)
    fits: dict[str, Fit] = field(default_factory=dict)
    iterations: int = 0
    converged: bool = True
    correspondences: Correspondences | None = None


def _limb_angles(name: str, t: float) -> np.ndarray:
    """Rotation vector of a limb against its rest placement at time t (s): a walk with a bow and
    a wave, large enough to reach every Euler range."""
    w = 2 * np.pi * 0.8 * t
    side = 1.0 if name.startswith("l_") else -1.0
    if name == "torso":
        return np.array([0.1 * np.sin(w), 0.9 * max(0.0, np.sin(0.5 * w)), 0.3 * t])
    if name == "head":
        return np.array([0.2 * np.sin(w), 0.3 * np.cos(w), 0.4 * np.sin(0.7 * w)])
    if name.endswith("upper_leg"):
        return np.array([0.05, side * 0.6 * np.sin(w), 0.0])
    if name.endswith("lower_leg"):
        return np.array([0.0, -0.8 * max(0.0, np.sin(w + side)), 0.0])
    if name == "r_upper_arm":
        return np.array([-2.6 * (0.5 + 0.5 * np.sin(0.3 * w)), 0.3, 0.2 * np.sin(w)])
    if name.endswith("upper_arm"):
        return np.array([0.2, -0.5 * np.sin(w), 0.1])
    return np.array([0.0, -1.2 * (0.5 + 0.5 * np.sin(2 * w)), 0.0])


def make_postures(
    n: int = 12,
    period: float = 1 / 30,
    t0: float = 1_700_000_000.25,
    noise: float = 0.003,
    seed: int = 0,
    lost: dict[int, tuple[str, ...]] | None = None,
) -> list[Posture]:
    """``n`` postures at stamps t0 + k * period. ``lost`` {frame: names} leaves out those joints
    or limbs (a lost limb loses its pose; its fit says lost)."""
    rng = np.random.default_rng(seed)
    lost = lost or {}
    postures = []
    for k in range(n):
        t = k * period
        rotation: dict[str, np.ndarray] = {}
        origin: dict[str, np.ndarray] = {}
        for name, (parent, offset, rest, _) in LIMBS.items():
            local = Rotation.from_rotvec(rest).as_matrix() @ Rotation.from_rotvec(_limb_angles(name, t)).as_matrix()
            if parent is None:
                rotation[name] = local
                origin[name] = np.array([0.9 * t, 2.0, 0.95 + 0.02 * np.sin(10 * t)])
            else:
                rotation[name] = rotation[parent] @ local
                origin[name] = rotation[parent] @ np.asarray(offset, float) + origin[parent]
        joints = {}
        for name, (_, _, _, points) in LIMBS.items():
            for joint, p in points.items():
                joints[joint] = rotation[name] @ np.asarray(p, float) + origin[name] + rng.normal(0, noise, 3)
        gone = lost.get(k, ())
        poses = {name: Transform(rotation[name], origin[name]) for name in LIMBS if name not in gone}
        fits = {
            name: Fit(0 if name in gone else int(rng.integers(5, 150)),
                      float("nan") if name in gone else float(rng.uniform(0.005, 0.03)), name in gone)
            for name in LIMBS
        }
        m = 40 + 30 * k
        kinds = np.array(["free"] * (m - 9) + ["band"] * 6 + ["point"] * 2 + ["line"])
        data = rng.normal(0, 0.3, (m, 3)) + origin["torso"]
        correspondences = Correspondences(data, data + rng.normal(0, 0.01, (m, 3)), rng.integers(0, 10, m), kinds)
        postures.append(
            Posture(
                stamp=t0 + t,
                limb_poses=poses,
                joints={j: p for j, p in joints.items() if j not in gone},
                fits=fits,
                iterations=int(rng.integers(1, 9)),
                converged=bool(k % 3),
                correspondences=correspondences,
            )
        )
    return postures

#: The contract joints each limb carries (the joint at its origin and its points).
LIMB_JOINTS = {
    "torso": ["humanoid_root", "vc7", "l_shoulder", "r_shoulder", "l_hip", "r_hip"],
    "head": ["vc7", "skullbase", "skull_vertex"],
    **{f"{s}_upper_arm": [f"{s}_shoulder", f"{s}_elbow"] for s in "lr"},
    **{f"{s}_lower_arm": [f"{s}_elbow", f"{s}_wrist"] for s in "lr"},
    **{f"{s}_upper_leg": [f"{s}_hip", f"{s}_knee"] for s in "lr"},
    **{f"{s}_lower_leg": [f"{s}_knee", f"{s}_ankle"] for s in "lr"},
}

"""Settings of the body model (section III-C, III-D) and of the tracking loop (section IV-B).

Limb frames follow ROS body conventions: x forward, y to the person's left, z along the limb
(bottom ellipse at z = 0, top ellipse at z = length). Lengths are metres at ``scale`` 1.0, a
person of about 1.72 m; angles are radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

_DOWN = (math.pi, 0.0, 0.0)  # limb z pointing down, x still forward (legs at rest)
_ARM_OUT = 0.1  # arms at rest hang this far (rad) out to the side, clear of the legs


@dataclass
class LimbConfig:
    """One degenerate cylinder and its place on its parent.

    ``bottom`` and ``top`` are the (x, y) semi-axes of the two ellipses; ``offset`` and
    ``rotation`` (a rotation vector, axis times angle) place the limb frame in its parent's frame
    in the standing rest posture; ``points`` are joints and H-Anim feature points in the limb
    frame.
    """

    name: str
    parent: str | None = None
    bottom: tuple[float, float] = (0.05, 0.05)
    top: tuple[float, float] = (0.05, 0.05)
    length: float = 0.3
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    points: dict[str, tuple[float, float, float]] = field(default_factory=dict)


@dataclass
class JointConfig:
    """The elastic bands between a limb and its parent (section III-D, fig. 2).

    ``name`` is the joint point (it must be among the child's ``points``), the bands sit around
    it: ``universal`` one band at the point, ``hinge`` ``bands`` bands along ``axis`` over
    ``size[0]`` either side, ``elliptic`` ``bands`` bands on an ellipse of semi-axes ``size``
    in the plane normal to ``axis``. Axis in the child frame; ``stiffness`` is each band's weight.
    """

    name: str
    parent: str
    child: str
    type: str = "universal"
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    size: tuple[float, float] = (0.0, 0.0)
    bands: int = 1
    stiffness: float = 20.0


def _arm(side: str, sign: float) -> list[LimbConfig]:
    return [
        LimbConfig(f"{side}_upper_arm", "torso", (0.05, 0.05), (0.04, 0.04), 0.30,
                   (0.0, sign * 0.20, 0.50), (math.pi + sign * _ARM_OUT, 0.0, 0.0),
                   {f"{side}_shoulder": (0.0, 0.0, 0.0), f"{side}_elbow": (0.0, 0.0, 0.30)}),
        LimbConfig(f"{side}_lower_arm", f"{side}_upper_arm", (0.04, 0.04), (0.035, 0.045), 0.36,
                   (0.0, 0.0, 0.30), (0.0, 0.0, 0.0),
                   {f"{side}_elbow": (0.0, 0.0, 0.0), f"{side}_wrist": (0.0, 0.0, 0.26),
                    f"{side}_metacarpal_phalanx_3": (0.0, 0.0, 0.34)}),
    ]


def _leg(side: str, sign: float) -> list[LimbConfig]:
    return [
        LimbConfig(f"{side}_upper_leg", "torso", (0.08, 0.08), (0.055, 0.055), 0.44,
                   (0.0, sign * 0.09, 0.0), _DOWN,
                   {f"{side}_hip": (0.0, 0.0, 0.0), f"{side}_knee": (0.0, 0.0, 0.44)}),
        LimbConfig(f"{side}_lower_leg", f"{side}_upper_leg", (0.05, 0.05), (0.04, 0.04), 0.47,
                   (0.0, 0.0, 0.44), (0.0, 0.0, 0.0),
                   {f"{side}_knee": (0.0, 0.0, 0.0), f"{side}_ankle": (0.0, 0.0, 0.43)}),
    ]


def default_limbs() -> list[LimbConfig]:
    """The ten limbs of section III-C for a person of about 1.72 m standing upright."""
    torso = LimbConfig("torso", None, (0.10, 0.15), (0.11, 0.17), 0.55, (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0),
                       {"humanoid_root": (0.0, 0.0, 0.0), "vc7": (0.0, 0.0, 0.55),
                        "l_shoulder": (0.0, 0.20, 0.50), "r_shoulder": (0.0, -0.20, 0.50),
                        "l_hip": (0.0, 0.09, 0.0), "r_hip": (0.0, -0.09, 0.0)})
    head = LimbConfig("head", "torso", (0.06, 0.06), (0.10, 0.085), 0.26, (0.0, 0.0, 0.55),
                      (0.0, 0.0, 0.0),
                      {"vc7": (0.0, 0.0, 0.0), "skullbase": (0.0, 0.0, 0.09),
                       "skull_vertex": (0.0, 0.0, 0.26), "sellion": (0.09, 0.0, 0.17)})
    return [torso, head, *_arm("l", 1.0), *_arm("r", -1.0), *_leg("l", 1.0), *_leg("r", -1.0)]


def default_joints() -> list[JointConfig]:
    """Shoulders and hips universal, elbows and knees hinges about y, the neck elliptic."""
    joints = [JointConfig("vc7", "torso", "head", "elliptic", (0.0, 0.0, 1.0), (0.05, 0.05), 6,
                          10.0)]
    for side in ("l", "r"):
        joints += [
            JointConfig(f"{side}_shoulder", "torso", f"{side}_upper_arm", "universal"),
            JointConfig(f"{side}_elbow", f"{side}_upper_arm", f"{side}_lower_arm", "hinge",
                        (0.0, 1.0, 0.0), (0.04, 0.0), 2, 10.0),
            JointConfig(f"{side}_hip", "torso", f"{side}_upper_leg", "universal"),
            JointConfig(f"{side}_knee", f"{side}_upper_leg", f"{side}_lower_leg", "hinge",
                        (0.0, 1.0, 0.0), (0.05, 0.0), 2, 10.0),
        ]
    return joints


@dataclass
class BodyModelConfig:
    """The body model: limbs in tree order (parents first), their joints, a global scale."""

    scale: float = 1.0
    limbs: list[LimbConfig] = field(default_factory=default_limbs)
    joints: list[JointConfig] = field(default_factory=default_joints)


@dataclass
class TrackerConfig:
    """The tracking loop of section IV-B, the lost-limb rule and the initialisation."""

    floor_height: float = 0.10
    body_box_margin: float = 0.20
    kdtree_prune: bool = True
    kdtree_radius: float = 0.10
    kdtree_spacing: float = 0.05
    limb_box_margin: float = 0.05
    overlap: str = "exclusive"
    sampling_factor: float = 0.5
    min_points_per_limb: int = 30
    max_points_per_limb: int = 150
    max_distance: float = 0.10
    max_iterations: int = 10
    prediction: float = 0.5
    carry_unheld: bool = True
    epsilon: float = 1.0e-6
    prior_weight: float = 0.5
    lost_min_weight: float = 8.0
    lost_frames: int = 10
    lost_residual: float = 0.06
    reseat_lost: bool = True
    initialisation: str = "auto"
    start_position: tuple[float, float] = (0.0, 2.0)
    start_yaw: float = -1.5707963267948966
    init_floor_height: float = 0.08
    init_max_range: float = 6.0
    init_voxel: float = 0.05
    init_max_height: float = 2.3
    init_max_width: float = 2.0
    init_min_points: int = 150
    init_max_candidates: int = 5
    init_plane_distance: float = 0.03
    init_plane_min_extent: float = 2.5
    init_max_planes: int = 3
    init_floor_contact: float = 0.25
    init_arm_raises: tuple[float, ...] = (0.0, 1.47, 2.8)
    init_facings_deg: tuple[float, ...] = (0.0, 90.0, -90.0, 180.0)
    init_refine_best: int = 4
    init_away_penalty: float = 0.05
    init_unusual_penalty: float = 0.01
    init_refine_iterations: int = 4
    init_fit_distance: float = 0.10
    init_min_supported: int = 20
    init_min_score: float = 0.7
    init_retry_frames: int = 2
    view_bin: float = 0.01
    free_space_margin: float = 0.15
    loss_min_score: float = 0.5
    loss_frames: int = 10
    loss_check_points: int = 6000
    init_ray_distance: float = 2.5
    init_ray_min: float = 1.0
    init_ray_max: float = 4.0
    backward_pass: bool = True
    backward_max_frames: int = 100

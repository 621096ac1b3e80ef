"""Settings of the body model (section III-C, III-D) and of the tracking loop (section IV-B).

Limb frames follow ROS body conventions: x forward, y to the person's left, z along the limb
(bottom ellipse at z = 0, top ellipse at z = length). Lengths are metres at ``scale`` 1.0, a
person of about 1.71 m; angles are radians.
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

    Limits (the paper's future work, section VII), as artificial correspondences of the same
    stiffness: ``flexion`` (lo, hi) radians of the child's turn about ``axis`` from the rest
    posture (positive: the child's z towards its +x); ``cone_axis`` (parent frame, at rest) and
    ``cone_angle``: the child's z stays within that angle of the cone axis. None: no limit.
    """

    name: str
    parent: str
    child: str
    type: str = "universal"
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    size: tuple[float, float] = (0.0, 0.0)
    bands: int = 1
    stiffness: float = 20.0
    flexion: tuple[float, float] | None = None
    cone_axis: tuple[float, float, float] = (0.0, 0.0, -1.0)
    cone_angle: float | None = None


# Joint places of a person of about 1.71 m by the segment lengths of Drillis and Contini (1966,
# tabulated by Winter, Biomechanics and Motor Control of Human Movement) as fractions of the
# height H, the same table the generator's subjects follow (voodoo_cli/motion/subjects.py): ankle
# 0.039 H above the floor, shin 0.246 H, thigh 0.245 H, hip joints 0.050 H either side of and
# 0.015 H below the pelvis centre (humanoid_root), pelvis centre to vc7 0.285 H, glenohumeral
# centres 0.108 H either side of and 0.022 H below vc7, vc7 to the top of the head
# (skull_vertex) 0.165 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H. The torso cylinder
# runs from the hip joints' level up to vc7, the lower leg down to the sole, the lower arm to the
# finger tips (the end of its data).
_HIP_Y, _ROOT_Z = 0.086, 0.026
_SHOULDER_Y, _SHOULDER_Z, _VC7_Z = 0.186, 0.479, 0.516
_UPPER_ARM, _WRIST, _KNUCKLE, _LOWER_ARM = 0.32, 0.251, 0.344, 0.437
_THIGH, _ANKLE, _LOWER_LEG = 0.421, 0.423, 0.49
_HEAD, _SKULLBASE, _SELLION = 0.284, 0.117, (0.09, 0.0, 0.17)
# The skull's base and its vertex lie above the neck, behind the middle of the head (the face is
# in front of them): the head cylinder, fitted to the head's surface, runs from vc7 up through
# that middle, so both sit behind its axis, the vertex by 0.0105 H, the skull base by its share
# of that up the axis.
_VERTEX_BACK = 0.018
_SKULLBASE_BACK = round(_VERTEX_BACK * _SKULLBASE / _HEAD, 4)
# The torso's depth from the body-depth tables (NASA RP-1024, 1978: chest depth about 24 cm,
# buttock depth about 23 cm for adults of this stature): a depth sensor sees the front, and the
# joints sit this far behind it.
_TORSO_BOTTOM, _TORSO_TOP = (0.115, 0.15), (0.12, 0.17)


def _arm(side: str, sign: float) -> list[LimbConfig]:
    return [
        LimbConfig(f"{side}_upper_arm", "torso", (0.05, 0.05), (0.04, 0.04), _UPPER_ARM,
                   (0.0, sign * _SHOULDER_Y, _SHOULDER_Z), (math.pi + sign * _ARM_OUT, 0.0, 0.0),
                   {f"{side}_shoulder": (0.0, 0.0, 0.0), f"{side}_elbow": (0.0, 0.0, _UPPER_ARM)}),
        LimbConfig(f"{side}_lower_arm", f"{side}_upper_arm", (0.04, 0.04), (0.035, 0.045),
                   _LOWER_ARM, (0.0, 0.0, _UPPER_ARM), (0.0, 0.0, 0.0),
                   {f"{side}_elbow": (0.0, 0.0, 0.0), f"{side}_wrist": (0.0, 0.0, _WRIST),
                    f"{side}_metacarpal_phalanx_3": (0.0, 0.0, _KNUCKLE)}),
    ]


def _leg(side: str, sign: float) -> list[LimbConfig]:
    return [
        LimbConfig(f"{side}_upper_leg", "torso", (0.08, 0.08), (0.055, 0.055), _THIGH,
                   (0.0, sign * _HIP_Y, 0.0), _DOWN,
                   {f"{side}_hip": (0.0, 0.0, 0.0), f"{side}_knee": (0.0, 0.0, _THIGH)}),
        LimbConfig(f"{side}_lower_leg", f"{side}_upper_leg", (0.05, 0.05), (0.04, 0.04),
                   _LOWER_LEG, (0.0, 0.0, _THIGH), (0.0, 0.0, 0.0),
                   {f"{side}_knee": (0.0, 0.0, 0.0), f"{side}_ankle": (0.0, 0.0, _ANKLE)}),
    ]


def default_limbs() -> list[LimbConfig]:
    """The ten limbs of section III-C for a person of about 1.71 m standing upright."""
    torso = LimbConfig("torso", None, _TORSO_BOTTOM, _TORSO_TOP, _VC7_Z, (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0),
                       {"humanoid_root": (0.0, 0.0, _ROOT_Z), "vc7": (0.0, 0.0, _VC7_Z),
                        "l_shoulder": (0.0, _SHOULDER_Y, _SHOULDER_Z),
                        "r_shoulder": (0.0, -_SHOULDER_Y, _SHOULDER_Z),
                        "l_hip": (0.0, _HIP_Y, 0.0), "r_hip": (0.0, -_HIP_Y, 0.0)})
    head = LimbConfig("head", "torso", (0.06, 0.06), (0.10, 0.085), _HEAD, (0.0, 0.0, _VC7_Z),
                      (0.0, 0.0, 0.0),
                      {"vc7": (0.0, 0.0, 0.0), "skullbase": (-_SKULLBASE_BACK, 0.0, _SKULLBASE),
                       "skull_vertex": (-_VERTEX_BACK, 0.0, _HEAD), "sellion": _SELLION})
    return [torso, head, *_arm("l", 1.0), *_arm("r", -1.0), *_leg("l", 1.0), *_leg("r", -1.0)]


# Joint ranges of motion after the AAOS tables (American Academy of Orthopaedic Surgeons,
# Joint Motion: Method of Measuring and Recording, 1965; Greene and Heckman 1994): elbow flexion
# 0-150 deg (a few degrees of hyperextension), knee flexion 0-135 deg; shoulder flexion 0-180,
# extension 0-60, abduction 0-180, adduction to about 30-45 across the body; hip flexion 0-120,
# extension 0-30, abduction 0-45, adduction 0-30. The universal joints' ranges are cones around
# a centre direction that take in those extremes: the shoulder's points out and forward
# (115 deg around it excludes the arm behind the back and through the torso), the hip's
# forward and down (75 deg: flexion 120, extension 30, abduction 60).
_ELBOW_FLEXION = (-0.09, 2.62)  # rad: -5 .. 150 deg (the forearm's z turns towards +x, forward)
_KNEE_FLEXION = (-2.36, 0.09)  # rad: -135 .. 5 deg (the shin's z turns towards -x, backward)
_SHOULDER_CONE, _SHOULDER_CONE_ANGLE = (0.5, 0.866, 0.0), 2.0  # left; y mirrored on the right
_HIP_CONE, _HIP_CONE_ANGLE = (0.707, 0.0, -0.707), 1.31


def default_joints() -> list[JointConfig]:
    """Shoulders and hips universal, elbows and knees hinges about y, the neck elliptic; human
    ranges of motion on all but the neck."""
    joints = [JointConfig("vc7", "torso", "head", "elliptic", (0.0, 0.0, 1.0), (0.05, 0.05), 6,
                          10.0)]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        shoulder_cone = (_SHOULDER_CONE[0], sign * _SHOULDER_CONE[1], _SHOULDER_CONE[2])
        joints += [
            JointConfig(f"{side}_shoulder", "torso", f"{side}_upper_arm", "universal",
                        cone_axis=shoulder_cone, cone_angle=_SHOULDER_CONE_ANGLE),
            JointConfig(f"{side}_elbow", f"{side}_upper_arm", f"{side}_lower_arm", "hinge",
                        (0.0, 1.0, 0.0), (0.04, 0.0), 2, 10.0, flexion=_ELBOW_FLEXION),
            JointConfig(f"{side}_hip", "torso", f"{side}_upper_leg", "universal",
                        cone_axis=_HIP_CONE, cone_angle=_HIP_CONE_ANGLE),
            JointConfig(f"{side}_knee", f"{side}_upper_leg", f"{side}_lower_leg", "hinge",
                        (0.0, 1.0, 0.0), (0.05, 0.0), 2, 10.0, flexion=_KNEE_FLEXION),
        ]
    return joints


@dataclass
class BodyModelConfig:
    """The body model: limbs in tree order (parents first), their joints, a global scale."""

    scale: float = 1.0
    limbs: list[LimbConfig] = field(default_factory=default_limbs)
    joints: list[JointConfig] = field(default_factory=default_joints)


@dataclass
class BodySizeConfig:
    """Body-size estimation (voodoo_cli/tracker/body_size.py): the person's own proportions.

    Ranges are factors on the prior (the default proportions at the person's height). Adult
    segment lengths vary about 5 % (one standard deviation) of their stature-scaled mean and
    breadths 6-8 % (NASA Anthropometric Source Book, NASA RP-1024, 1978; Winter's tables of
    Drillis-Contini); the ranges take in about three standard deviations.
    """

    enabled: bool = True
    prior_frames: float = 3.0
    window_frames: int = 8
    min_points: int = 15
    max_residual: float = 0.03
    data_iterations: int = 1
    data_trim: float = math.inf
    facing_spread: float = 0.7
    min_bend: float = 0.5
    max_standing_tilt: float = 0.25
    min_change: float = 0.005
    length_range: tuple[float, float] = (0.8, 1.2)
    width_range: tuple[float, float] = (0.75, 1.25)
    share_range: tuple[float, float] = (0.9, 1.1)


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
    limb_free_share: float = 0.6
    limb_free_min_samples: int = 10
    reseat_lost: bool = True
    limb_recovery: bool = True
    limb_recovery_min_gain: float = 0.03
    limb_recovery_retry_frames: int = 5
    limb_recovery_lost: bool = True
    out_of_view_rest: bool = True
    hip_rotation_deg: float = 45.0
    facing_trial_frames: int = 15
    face_facing_min_weight: float = 15.0
    facing_min_gain: float = 0.01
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
    init_top_points: int = 5
    init_arm_raises: tuple[float, ...] = (0.0, 1.47, 2.8)
    init_facings_deg: tuple[float, ...] = (0.0, 90.0, -90.0)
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
    point_sigma_m: float = 0.014
    evidence_sigmas: float = 3.0
    loss_min_score: float = 0.5
    loss_frames: int = 10
    loss_check_points: int = 6000
    init_tof_only: bool = True
    init_ray_distance: float = 2.5
    init_ray_min: float = 1.0
    init_ray_max: float = 4.0
    kernels: str = "numba"
    body_size: BodySizeConfig = field(default_factory=BodySizeConfig)
    backward_pass: bool = True
    backward_max_frames: int = 100
    backward_agree_m: float = 0.15
    heading_min_speed: float = 0.5
    heading_window_s: float = 0.5
    heading_tolerance_deg: float = 15.0
    heading_gain: float = 1.0
    heading_path_order: int = 2
    walk_prediction: bool = True
    walk_uncross_legs: bool = True
    nearer_person: bool = True
    floor_contact_weight: float = 10.0
    data_end_points: tuple[str, ...] = ("l_ankle", "r_ankle")

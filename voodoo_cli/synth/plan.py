"""A sequence plan: every choice of one planned sequence (wide set, test scenes) written down.

The default set fixes a sequence by (movement, subject, seed) and draws the rest from its own
ranges (:mod:`generate`). The wide set and the hand-made test scenes instead spell out what the
sensor head, the camera, the room, the people and their placement are in a
:class:`SequencePlan`; :func:`realise_plan` turns it into the placed motions, the cameras and
the room, and :meth:`SequencePlan.metadata` writes it all down (with what the ground truth
really shows: head or legs out of view) so that an evaluation can report by category.

Placement: the robot stands at the origin looking along +x, world z up. ``distance_m`` and
``lateral_m`` place the first person's pelvis at the first frame; ``yaw_deg`` turns the person
(180 = facing the robot; a walker walks along its facing).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.library import REST_S, procedural_motion
from voodoo_cli.motion.motion import Motion, rot_z
from voodoo_cli.motion.movements import MOVEMENTS, default_mocap_dir, make_motion, mocap_clips
from voodoo_cli.motion.subjects import Subject, make_subjects
from voodoo_cli.skeleton import JOINT_INDEX
from voodoo_cli.synth.cameras import Camera, SensorHead, sensor_head
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.room import CABINET, Box, build_chair, clear_of, room_boxes, room_mesh
from voodoo_cli.synth.surface import SurfaceMesh, merge

#: Number of subjects of the fixed cast (``make_subjects`` with seed 0).
CAST = 10
#: Walk paths: the default set's loop, straight at the robot, across the view from outside it.
WALK_PATHS = ("none", "loop", "toward", "from_side")
#: Furniture and people keep this far apart on the floor (m).
CLEARANCE_M = 0.35
#: Partial-view flags hold where their condition holds in at least this share of the frames.
FLAG_SHARE = 0.5


@dataclass(frozen=True)
class SecondPerson:
    """Someone walking across the view behind the first person."""

    subject_index: int
    distance_m: float  #: in front of the robot, along its view
    start_s: float  #: starts walking this long after the first frame
    speed_m_s: float
    side: float  #: +1 starts on the robot's left (+y) and walks to its right


@dataclass(frozen=True)
class SequencePlan:
    """Everything one planned sequence is made of (metres, degrees, seconds, Hz)."""

    name: str  #: file stem
    set_name: str  #: "wide" or "scenario"
    index: int
    seed: int
    movement: str  #: what the metadata calls it: one of MOVEMENTS, or "stand"
    #: What the motion library renders: the movement, or "walk_line" (a straight walk)
    motion: str
    walk_path: str  #: one of WALK_PATHS
    subject_index: int | None  #: None: nobody in the scene
    duration_s: float
    camera: str  #: name of the depth camera model
    tof_width: int
    tof_height: int
    tof_fov_x_deg: float
    tof_rate_hz: float
    stereo_rate_hz: float
    head_height_m: float
    head_pitch_deg: float
    distance_m: float
    lateral_m: float
    yaw_deg: float
    room: str  #: a room kind of :data:`room.ROOM_KINDS`
    room_seed: int
    view: str  #: the view it was planned for: full, head_out, legs_out, upper_body
    start_pose: str = "arms_down"
    start_hold_s: float = 1.0
    walk_speed_m_s: float = 1.0
    walk_start_s: float = REST_S
    second_person: SecondPerson | None = None
    #: Extra boxes (centre, size, yaw; metres, radians) standing in the room.
    boxes: tuple[tuple[tuple[float, float, float], tuple[float, float, float], float], ...] = ()
    #: Distance of the wall the robot faces (None: the room's own, at least behind everyone).
    back_wall_m: float | None = None
    #: Free further metadata (e.g. a scene's name).
    notes: tuple[tuple[str, str], ...] = field(default_factory=tuple)

    def sensor_config(self, config: SynthConfig) -> SynthConfig:
        """``config`` with this plan's camera, rates, head and duration."""
        return dataclasses.replace(
            config,
            duration_s=self.duration_s,
            tof=dataclasses.replace(config.tof, width=self.tof_width, height=self.tof_height,
                                    fov_x_deg=self.tof_fov_x_deg, rate_hz=self.tof_rate_hz),
            stereo=dataclasses.replace(config.stereo, rate_hz=self.stereo_rate_hz),
            head=dataclasses.replace(config.head, height_m=self.head_height_m, pitch_deg=self.head_pitch_deg),
        )

    def head(self, config: SynthConfig) -> SensorHead:
        c = self.sensor_config(config)
        return sensor_head(c.head, c.tof, c.stereo)


@dataclass(frozen=True)
class RealisedPlan:
    """A plan's people and room: ``motions`` placed in world (the first is the tracked person;
    empty where nobody is there), their subjects, the static scene, and the plan's metadata
    record (:func:`plan_metadata`)."""

    plan: SequencePlan
    subjects: tuple[Subject, ...]
    motions: tuple[Motion, ...]
    motion_source: str
    static: SurfaceMesh
    metadata: dict[str, str]


def cast(set_name: str = "wide") -> list[Subject]:
    """The fixed cast of ten subjects: in the wide set with their own proportions (issue 9:
    bodies unlike the model), in the test scenes with the proportions at their heights."""
    return make_subjects(CAST, seed=0, varied=set_name == "wide")


def person_motion(plan: SequencePlan, subject: Subject, fps: float) -> tuple[Motion, str]:
    """The first person's motion (not yet placed) and its source ("procedural" or "mocap")."""
    if plan.motion == "walk_line":
        rng = np.random.default_rng([plan.seed, 7001, plan.index])
        motion = procedural_motion("walk_line", subject, rng, plan.duration_s, fps, start_pose=plan.start_pose,
                                   start_hold_s=plan.start_hold_s, walk_speed_m_s=plan.walk_speed_m_s,
                                   walk_start_s=plan.walk_start_s)
        return motion, "procedural"
    if plan.motion in MOVEMENTS:
        mocap = default_mocap_dir()
        motion = make_motion(plan.motion, subject, seed=plan.seed, duration_s=plan.duration_s, fps=fps,
                             mocap_dir=mocap, start_pose=plan.start_pose, start_hold_s=plan.start_hold_s)
        mocap_used = plan.seed % 2 == 1 and plan.start_pose == "arms_down" and mocap_clips(plan.motion, mocap)
        return motion, "mocap" if mocap_used else "procedural"
    rng = np.random.default_rng([plan.seed, 7002, plan.index])
    return procedural_motion(plan.motion, subject, rng, plan.duration_s, fps, start_pose=plan.start_pose,
                             start_hold_s=plan.start_hold_s), "procedural"


def place(motion: Motion, distance_m: float, lateral_m: float, yaw_deg: float) -> Motion:
    """``motion`` turned by ``yaw_deg`` about z with its first pelvis position moved to
    (``distance_m``, ``lateral_m``) on the floor."""
    rot = rot_z(np.radians(yaw_deg))
    start = rot @ motion.joints[0, 0]
    return motion.transformed(rot, np.array([distance_m - start[0], lateral_m - start[1], 0.0]))


def second_person_motion(plan: SequencePlan, fps: float) -> Motion:
    """The second person's walk across the view, placed (its path's middle on the view axis)."""
    other = plan.second_person
    subject = cast(plan.set_name)[other.subject_index]
    rng = np.random.default_rng([plan.seed, 7003, plan.index])
    motion = procedural_motion("walk_line", subject, rng, plan.duration_s, fps,
                               walk_speed_m_s=other.speed_m_s, walk_start_s=other.start_s)
    length = float(motion.joints[-1, 0, 0] - motion.joints[0, 0, 0])
    return place(motion, other.distance_m, other.side * 0.5 * length, -other.side * 90.0)


def image_positions(joints: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (T, J, 2) and depths (T, J) of joints (T, J, 3) in ``camera``."""
    uv, z = camera.project(joints.reshape(-1, 3))
    return uv.reshape(joints.shape[:-1] + (2,)), z.reshape(joints.shape[:-1])


def view_flags(joints: np.ndarray, camera: Camera) -> dict[str, bool | float]:
    """What of a person the depth camera sees, from ground-truth joints (T, 16, 3).

    A joint is in view where it lies in front of the camera and projects inside the image.
    Flags hold in at least :data:`FLAG_SHARE` of the frames: ``head_out_of_view`` (the skull
    base above the image), ``legs_out_of_view`` (both knees below it), ``upper_body_only``
    (the pelvis below it while the top of the head and a shoulder are in view);
    ``enters_from_side``: the pelvis starts beside the image and is in view later;
    ``in_view_fraction``: share of frames with the pelvis or the neck base in view.
    """
    uv, z = image_positions(joints, camera)
    w, h = camera.model.width, camera.model.height
    ahead = z > 0.05
    inside = ahead & (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
    above = ahead & (uv[..., 1] < 0)
    below = ahead & (uv[..., 1] > h - 1)
    j = JOINT_INDEX
    root, knees = j["humanoid_root"], [j["l_knee"], j["r_knee"]]
    shoulders = [j["l_shoulder"], j["r_shoulder"]]
    upper = below[:, root] & inside[:, j["skull_vertex"]] & inside[:, shoulders].any(axis=1)
    pelvis_in = inside[:, root]
    beside = ahead[0, root] & ((uv[0, root, 0] < 0) | (uv[0, root, 0] > w - 1))
    return {
        "head_out_of_view": bool(above[:, j["skullbase"]].mean() >= FLAG_SHARE),
        "legs_out_of_view": bool(below[:, knees].all(axis=1).mean() >= FLAG_SHARE),
        "upper_body_only": bool(upper.mean() >= FLAG_SHARE),
        "enters_from_side": bool(beside and pelvis_in.any()),
        "in_view_fraction": float((pelvis_in | inside[:, j["vc7"]]).mean()),
        "all_in_view_fraction": float(inside.all(axis=1).mean()),
    }


def extra_box(centre, size, yaw: float) -> Box:
    return (np.asarray(centre, dtype=float), np.asarray(size, dtype=float), float(yaw), CABINET)


def realise_plan(plan: SequencePlan, config: SynthConfig) -> RealisedPlan:
    """The placed motions, the room (no furniture where people walk) and the metadata."""
    fps = plan.tof_rate_hz
    subjects, motions, source = [], [], "none"
    if plan.subject_index is not None:
        if not 0 <= plan.subject_index < CAST:
            raise VoodooError(f"subject index must be 0 to {CAST - 1}, not {plan.subject_index}")
        subject = cast(plan.set_name)[plan.subject_index]
        motion, source = person_motion(plan, subject, fps)
        subjects.append(subject)
        motions.append(place(motion, plan.distance_m, plan.lateral_m, plan.yaw_deg))
        if plan.second_person is not None:
            subjects.append(cast(plan.set_name)[plan.second_person.subject_index])
            motions.append(second_person_motion(plan, fps))
    static = planned_room(plan, motions)
    head = plan.head(config)
    flags = view_flags(motions[0].joints, head.tof) if motions else {"in_view_fraction": 0.0}
    return RealisedPlan(plan, tuple(subjects), tuple(motions), source, static, plan_metadata(plan, flags))


def planned_room(plan: SequencePlan, motions: list[Motion]) -> SurfaceMesh:
    """The room of ``plan`` around ``motions``: deep and wide enough for all of them, its
    furniture kept off their floor paths and off the robot's line of sight to the first person;
    the extra boxes and a chair where a motion sits."""
    if motions:
        joints = np.concatenate([m.joints.reshape(-1, 3) for m in motions])
        back_min, half_min = float(joints[:, 0].max()) + 0.8, float(np.abs(joints[:, 1]).max()) + 0.6
    else:
        back_min, half_min = 0.0, 0.0
    materials, groups = room_boxes(plan.room_seed, plan.room, back_min_m=back_min, half_width_min_m=half_min,
                                   back_m=plan.back_wall_m)
    if motions:
        floor_xy = np.concatenate([m.joints[:, [JOINT_INDEX["humanoid_root"], JOINT_INDEX["l_ankle"],
                                                JOINT_INDEX["r_ankle"]], :2].reshape(-1, 2) for m in motions])
        # Nor does it stand between the robot and the person (occlusion is not what these test).
        pelvis = motions[0].joints[:, JOINT_INDEX["humanoid_root"], :2]
        sight = (np.linspace(0.1, 0.9, 9)[:, None, None] * pelvis[None]).reshape(-1, 2)
        groups = clear_of(groups, np.concatenate([floor_xy, sight]), CLEARANCE_M)
    groups = groups + [[extra_box(*b)] for b in plan.boxes]
    static = [room_mesh(materials, groups)]
    for m in motions:
        if "chair" in m.props:
            static.append(build_chair(m.props["chair"], plan.room_seed))
    return merge(static) if len(static) > 1 else static[0]


def _yes(flag: bool) -> str:
    return "true" if flag else "false"


def plan_metadata(plan: SequencePlan, flags: dict[str, bool | float]) -> dict[str, str]:
    """What the plan drew and what its view shows, as strings (``voodoo.sequence`` keys beyond
    the default set's; :func:`categories` sums them up)."""
    other = plan.second_person
    meta = {
        "set": plan.set_name,
        "set_index": str(plan.index),
        "walk_path": plan.walk_path,
        "camera_model": plan.camera,
        "tof_width": str(plan.tof_width),
        "tof_height": str(plan.tof_height),
        "tof_fov_x_deg": f"{plan.tof_fov_x_deg:g}",
        "head_height_m": f"{plan.head_height_m:.3f}",
        "head_pitch_deg": f"{plan.head_pitch_deg:.1f}",
        "lateral_m": f"{plan.lateral_m:.3f}",
        "room": plan.room,
        "view": plan.view,
        "start_pose": plan.start_pose,
        "second_person": _yes(other is not None),
        "second_person_subject": f"subject{other.subject_index:02d}" if other else "",
        "second_person_distance_m": f"{other.distance_m:.3f}" if other else "",
        "extra_boxes": str(len(plan.boxes)),
    }
    for key in ("head_out_of_view", "legs_out_of_view", "upper_body_only", "enters_from_side"):
        meta[key] = _yes(bool(flags.get(key, False)))
    for key in ("in_view_fraction", "all_in_view_fraction"):
        meta[key] = f"{float(flags.get(key, 0.0)):.3f}"
    meta.update(dict(plan.notes))
    meta["categories"] = ",".join(categories(meta))
    return meta


def categories(meta: dict[str, str]) -> list[str]:
    """Failure categories a sequence belongs to, from its metadata (empty: a plain one)."""
    out = [key for key in ("head_out_of_view", "legs_out_of_view", "upper_body_only", "enters_from_side",
                           "second_person") if meta.get(key) == "true"]
    if meta.get("walk_path") in ("toward", "from_side"):
        out.append(f"walk_{meta['walk_path']}")
    if meta.get("start_pose", "arms_down") != "arms_down":
        out.append(f"start_{meta['start_pose']}")
    if meta.get("room") in ("bare", "one_box"):
        out.append(f"room_{meta['room']}")
    if meta.get("in_view_fraction") == "0.000":
        out.append("nobody_in_view")
    return out

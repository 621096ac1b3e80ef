"""The procedural motion library: a movement as smooth curves of a few body parameters.

A movement is written as a :class:`BodyPlan`: the pelvis path and heading, torso bend, neck and
head angles, where each wrist should be relative to its shoulder (in the torso's frame) and where
each ankle should be on the floor. :func:`realise` turns a plan into a :class:`Motion` for a
subject: the legs and arms reach their targets by two-bone inverse kinematics (so the feet stay
planted and the bone lengths are exactly the subject's), the pelvis is lowered where a leg could
not reach the floor, and every segment orientation follows the convention of :mod:`motion`.

Curves are built from keyframes with smoothstep interpolation (zero velocity at every key), so
movements start and end at rest. Stepping (walk, turn) places footprints along the pelvis path.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from voodoo_cli.motion.motion import (
    BONE_DIRECTION,
    Motion,
    forward_kinematics,
    frame_from_z_and_x,
    normalize,
    rot_x,
    rot_y,
    rot_z,
)
from voodoo_cli.motion.subjects import Subject
from voodoo_cli.skeleton import JOINT_INDEX

#: Legs and arms are never stretched beyond this fraction of their length (a soft knee).
REACH_LIMIT = 0.999
#: Seconds of neutral stance at the start and the end of every movement.
REST_S = 0.6


@dataclass
class BodyPlan:
    """Curves over T frames describing a movement (metres, radians, the start frame of the person).

    ``root_xy`` (T, 2) pelvis position on the floor plane; ``root_z`` (T,) pelvis height (it is
    lowered further where a leg cannot reach its ankle target); ``yaw``, ``pitch`` (forward bend),
    ``roll`` (T,) of the torso; ``neck`` and ``head`` (T, 2) pitch (nod down > 0) and yaw (turn
    left > 0) relative to the segment below; ``wrist_targets`` (T, 2, 3) wrist minus shoulder in
    the torso frame (left, right); ``elbow_poles`` (T, 2, 3) the direction the elbows point to, in
    the torso frame; ``hand_twist`` (T, 2) rotation of each hand about the forearm axis;
    ``ankle_targets`` (T, 2, 3) world; ``foot_yaw`` (T, 2); ``props`` named (4, 4) poses.
    """

    root_xy: np.ndarray
    root_z: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    neck: np.ndarray
    head: np.ndarray
    wrist_targets: np.ndarray
    elbow_poles: np.ndarray
    hand_twist: np.ndarray
    ankle_targets: np.ndarray
    foot_yaw: np.ndarray
    props: dict[str, np.ndarray] = field(default_factory=dict)


# --- curves ------------------------------------------------------------------------------------


def smoothstep(x: np.ndarray) -> np.ndarray:
    """3x^2 - 2x^3 on [0, 1], clamped outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def keyframes(t: np.ndarray, key_times: list[float], key_values: list) -> np.ndarray:
    """Values at times ``t`` (T,) through keys (K times ascending, K values of shape (...)).

    Smoothstep between neighbouring keys, the first / last value outside. Returns (T, ...).
    """
    times = np.asarray(key_times, dtype=float)
    values = np.asarray(key_values, dtype=float)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
    k1 = np.minimum(k + 1, len(times) - 1)
    span = np.where(k1 > k, times[k1] - times[k], 1.0)
    w = smoothstep((t - times[k]) / span).reshape((-1,) + (1,) * (values.ndim - 1))
    return (1 - w) * values[k] + w * values[k1]


def repeated_holds(t: np.ndarray, rng: np.random.Generator, *, start_s: tuple[float, float],
                   go_s: float, hold_s: tuple[float, float], back_s: float,
                   level: tuple[float, float, float], pause_s: tuple[float, float],
                   rest: float = 0.0) -> np.ndarray:
    """(T,) a value at times ``t`` that goes from ``rest`` to a level, holds it and comes back,
    again and again while a whole repeat ends ``REST_S`` before the last time.

    The first repeat starts at ``REST_S`` plus a draw from ``start_s``; each one goes over
    ``go_s`` seconds, holds a drawn ``hold_s``, comes back over ``back_s`` and pauses a drawn
    ``pause_s``. Its level is ``factor * uniform(low, high)`` with ``level = (low, high, factor)``.
    Draws in the order start, then per repeat hold, level, pause.
    """
    key_t, key_v = [0.0], [rest]
    now = REST_S + rng.uniform(*start_s)
    while True:
        hold = rng.uniform(*hold_s)
        if now + go_s + hold + back_s > t[-1] - REST_S:
            break
        peak = level[2] * rng.uniform(level[0], level[1])
        key_t += [now, now + go_s, now + go_s + hold, now + go_s + hold + back_s]
        key_v += [rest, peak, peak, rest]
        now += go_s + hold + back_s + rng.uniform(*pause_s)
    return keyframes(t, key_t, key_v)


def envelope(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """(T,) 0 before ``start``, 1 from ``start + ramp`` to ``end - ramp``, 0 after ``end``."""
    return smoothstep((t - start) / ramp) * smoothstep((end - t) / ramp)


def idle_sway(t: np.ndarray, rng: np.random.Generator, amplitude: float) -> np.ndarray:
    """(T, 3) slow smooth wobble (yaw, pitch, roll radians) of standing still."""
    freqs = rng.uniform(0.15, 0.45, size=(3, 2))
    phases = rng.uniform(0, 2 * np.pi, size=(3, 2))
    waves = np.sin(2 * np.pi * freqs[None] * t[:, None, None] + phases[None]).sum(axis=2)
    return 0.5 * amplitude * waves


# --- kinematics --------------------------------------------------------------------------------


def two_bone_ik(start: np.ndarray, target: np.ndarray, upper: float, lower: float,
                pole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Middle joint and reached end of a two-bone chain from ``start`` towards ``target``.

    ``start``, ``target``, ``pole`` (T, 3): the middle joint bends towards ``pole`` (a direction).
    Targets out of reach are approached along the line (the chain kept at :data:`REACH_LIMIT`).
    Returns ``middle`` and ``end`` (T, 3) with |middle - start| = upper, |end - middle| = lower.
    """
    delta = target - start
    dist = np.linalg.norm(delta, axis=-1)
    axis = normalize(delta)
    total = upper + lower
    reach = np.clip(dist, abs(upper - lower) + 0.02 * total, REACH_LIMIT * total)
    along = (upper**2 - lower**2 + reach**2) / (2 * reach)
    height = np.sqrt(np.maximum(upper**2 - along**2, 0.0))
    side = normalize(pole - np.sum(pole * axis, axis=-1, keepdims=True) * axis)
    middle = start + along[:, None] * axis + height[:, None] * side
    end = start + reach[:, None] * axis
    return middle, end


def limb_frames(start: np.ndarray, middle: np.ndarray, end: np.ndarray, hint: np.ndarray,
                bend: float) -> tuple[np.ndarray, np.ndarray]:
    """Orientations (T, 3, 3) of the upper and lower segment of a hinged limb hanging down -z.

    The hinge bends the lower segment towards ``bend`` * x of the upper one (+1 elbow, -1 knee);
    where the limb is straight, ``hint`` (T, 3) (the forward direction) fixes the twist.
    """
    upper_dir = normalize(middle - start)
    lower_dir = normalize(end - middle)
    perp = lower_dir - np.sum(lower_dir * upper_dir, axis=-1, keepdims=True) * upper_dir
    x_upper = bend * perp + 0.05 * hint
    upper = frame_from_z_and_x(-upper_dir, x_upper)
    hinge = upper[..., :, 1]
    lower = frame_from_z_and_x(-lower_dir, np.cross(hinge, -lower_dir))
    return upper, lower


def realise(plan: BodyPlan, subject: Subject, name: str, fps: float) -> Motion:
    """The Motion of ``subject`` following ``plan`` (see the module docstring)."""
    lengths = subject.bone_lengths()
    count = plan.yaw.shape[0]
    torso = rot_z(plan.yaw) @ rot_y(plan.pitch) @ rot_x(plan.roll)
    root = np.column_stack([plan.root_xy, plan.root_z])

    thigh, shin = lengths["l_knee"], lengths["l_ankle"]
    hip_offsets = np.stack([lengths[n] * BONE_DIRECTION[n] for n in ("l_hip", "r_hip")])
    # Lower the pelvis where an ankle target is out of the leg's reach (a few passes converge).
    for _ in range(4):
        hips = root[:, None] + np.einsum("tij,lj->tli", torso, hip_offsets)
        delta = plan.ankle_targets - hips
        dist = np.linalg.norm(delta, axis=-1)
        excess = dist - REACH_LIMIT * (thigh + shin)
        vertical = np.maximum(-delta[..., 2], 0.2 * (thigh + shin))
        drop = np.max(np.maximum(excess, 0.0) * dist / vertical, axis=1)
        if not np.any(drop > 1e-7):
            break
        root[:, 2] -= drop + 1e-6

    hips = root[:, None] + np.einsum("tij,lj->tli", torso, hip_offsets)
    orient = np.empty((count, 16, 3, 3))
    orient[:, JOINT_INDEX["humanoid_root"]] = torso
    neck = torso @ rot_y(plan.neck[:, 0]) @ rot_z(plan.neck[:, 1])
    head = neck @ rot_y(plan.head[:, 0]) @ rot_z(plan.head[:, 1])
    orient[:, JOINT_INDEX["vc7"]] = neck
    orient[:, JOINT_INDEX["skullbase"]] = head
    orient[:, JOINT_INDEX["skull_vertex"]] = head

    for leg, side in enumerate("lr"):
        foot = rot_z(plan.foot_yaw[:, leg])
        forward = foot[..., :, 0]
        knee, ankle = two_bone_ik(hips[:, leg], plan.ankle_targets[:, leg], thigh, shin, forward)
        upper, lower = limb_frames(hips[:, leg], knee, ankle, forward, bend=-1.0)
        orient[:, JOINT_INDEX[f"{side}_hip"]] = upper
        orient[:, JOINT_INDEX[f"{side}_knee"]] = lower
        orient[:, JOINT_INDEX[f"{side}_ankle"]] = foot

    vc7 = root + torso @ (lengths["vc7"] * BONE_DIRECTION["vc7"])
    upper_arm, forearm = lengths["l_elbow"], lengths["l_wrist"]
    for arm, side in enumerate("lr"):
        name_sh = f"{side}_shoulder"
        shoulder = vc7 + torso @ (lengths[name_sh] * BONE_DIRECTION[name_sh])
        target = shoulder + np.einsum("tij,tj->ti", torso, plan.wrist_targets[:, arm])
        pole = np.einsum("tij,tj->ti", torso, plan.elbow_poles[:, arm])
        elbow, wrist = two_bone_ik(shoulder, target, upper_arm, forearm, pole)
        upper, lower = limb_frames(shoulder, elbow, wrist, torso[..., :, 0], bend=1.0)
        orient[:, JOINT_INDEX[name_sh]] = upper
        orient[:, JOINT_INDEX[f"{side}_elbow"]] = lower
        orient[:, JOINT_INDEX[f"{side}_wrist"]] = lower @ rot_z(plan.hand_twist[:, arm])

    joints = forward_kinematics(root, orient, lengths)
    return Motion(name=name, fps=fps, joints=joints, orientations=orient,
                  props={k: v.copy() for k, v in plan.props.items()})


# --- the neutral stance and its parts -------------------------------------------------------------


@dataclass(frozen=True)
class Body:
    """Dimensions of a subject that movements are written in (metres)."""

    subject: Subject

    @property
    def leg(self) -> float:
        lengths = self.subject.bone_lengths()
        return lengths["l_knee"] + lengths["l_ankle"]

    @property
    def arm(self) -> float:
        lengths = self.subject.bone_lengths()
        return lengths["l_elbow"] + lengths["l_wrist"]

    @property
    def hip_half_width(self) -> float:
        return float(self.subject.bone_lengths()["l_hip"] * BONE_DIRECTION["l_hip"][1])

    @property
    def shoulder_half_width(self) -> float:
        return float(self.subject.bone_lengths()["l_shoulder"] * BONE_DIRECTION["l_shoulder"][1])

    @property
    def standing_root_z(self) -> float:
        """Pelvis height standing straight (legs at the reach limit)."""
        drop = -self.subject.bone_lengths()["l_hip"] * BONE_DIRECTION["l_hip"][2]
        return self.subject.ankle_height_m + REACH_LIMIT * self.leg + drop


def hanging_arms(count: int, body: Body) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2, 3) wrist targets and elbow poles of arms hanging at the sides, palms inwards."""
    reach = 0.995 * body.arm
    targets = reach * np.array([[0.02, 0.04, -1.0], [0.02, -0.04, -1.0]])
    poles = np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    return (np.broadcast_to(targets, (count, 2, 3)).copy(),
            np.broadcast_to(poles, (count, 2, 3)).copy())


def standing_plan(t: np.ndarray, body: Body, rng: np.random.Generator, sway: float = 0.012
                  ) -> BodyPlan:
    """A person standing at the origin facing +x, with a little idle sway: the base of a plan."""
    count = t.shape[0]
    wobble = idle_sway(t, rng, sway)
    targets, poles = hanging_arms(count, body)
    feet = np.array([[0.0, body.hip_half_width * 1.1, body.subject.ankle_height_m],
                     [0.0, -body.hip_half_width * 1.1, body.subject.ankle_height_m]])
    return BodyPlan(
        root_xy=np.zeros((count, 2)),
        root_z=np.full(count, body.standing_root_z),
        yaw=wobble[:, 0],
        pitch=wobble[:, 1],
        roll=wobble[:, 2],
        neck=np.zeros((count, 2)),
        head=0.5 * wobble[:, :2] * [1.0, -1.0],
        wrist_targets=targets,
        elbow_poles=poles,
        hand_twist=np.zeros((count, 2)),
        ankle_targets=np.broadcast_to(feet, (count, 2, 3)).copy(),
        foot_yaw=np.zeros((count, 2)),
    )


def arm_target(direction: np.ndarray, reach: float) -> np.ndarray:
    """Wrist target (..., 3) ``reach`` metres from the shoulder along ``direction`` (..., 3)."""
    return reach * normalize(np.asarray(direction, dtype=float))


# --- stepping -------------------------------------------------------------------------------------


def stepping(t: np.ndarray, path_xy: np.ndarray, heading: np.ndarray, activity: np.ndarray,
             body: Body, step_hz: float, lift: float) -> tuple[np.ndarray, np.ndarray]:
    """Ankle targets (T, 2, 3) and foot yaw (T, 2) of feet stepping along a pelvis path.

    ``path_xy`` (T, 2) and ``heading`` (T,) of the pelvis, ``activity`` (T,) 0..1 scales the
    step height (0 = feet stay down). Each foot is planted for 60 % of a stride, under its hip at
    mid-stance; in the swing it moves to its next footprint on a smooth arc ``lift`` metres high.
    """
    phase = np.concatenate([[0.0], np.cumsum(np.diff(t) * step_hz / 2.0)])  # strides
    ankle_z = body.subject.ankle_height_m
    lateral = 1.1 * body.hip_half_width
    targets = np.empty((t.shape[0], 2, 3))
    yaws = np.empty((t.shape[0], 2))
    for foot, (offset, side) in enumerate(((0.0, 1.0), (0.5, -1.0))):
        local = phase + offset
        stride = np.floor(local)
        frac = local - stride
        marks = np.arange(stride.min() - 1, stride.max() + 2)
        mid_times = np.interp(marks + 0.3 - offset, phase, t)
        mid_xy = np.column_stack([np.interp(mid_times, t, path_xy[:, 0]),
                                  np.interp(mid_times, t, path_xy[:, 1])])
        mid_yaw = np.interp(mid_times, t, heading)
        prints = mid_xy + side * lateral * np.column_stack([-np.sin(mid_yaw), np.cos(mid_yaw)])
        k = (stride - marks[0]).astype(int)
        swing = smoothstep((frac - 0.6) / 0.4)
        xy = (1 - swing)[:, None] * prints[k] + swing[:, None] * prints[k + 1]
        targets[:, foot, :2] = xy
        targets[:, foot, 2] = ankle_z + lift * activity * np.sin(np.pi * swing) ** 2
        yaws[:, foot] = (1 - swing) * mid_yaw[k] + swing * mid_yaw[k + 1]
    return targets, yaws


# --- the movements ------------------------------------------------------------------------------
#
# Each takes the frame times t (T,), the body, a random generator (the timing and targets vary
# with it) and the Style drawn from the same generator, and returns a BodyPlan.


@dataclass(frozen=True)
class Style:
    """What a seed varies: ``tempo`` (> 1 faster), ``amplitude`` (x the nominal), ``side`` of
    the acting arm or the turning direction (+1 left, -1 right)."""

    tempo: float
    amplitude: float
    side: float

    @staticmethod
    def draw(rng: np.random.Generator) -> "Style":
        return Style(tempo=float(rng.uniform(0.85, 1.2)), amplitude=float(rng.uniform(0.8, 1.1)),
                     side=1.0 if rng.random() < 0.5 else -1.0)


def _arm_index(side: float) -> int:
    return 0 if side > 0 else 1


def plan_point(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Point somewhere: the arm rises straight towards a target, holds, moves to another, drops."""
    plan = standing_plan(t, body, rng)
    arm, s = _arm_index(style.side), style.side
    rest_target = plan.wrist_targets[0, arm].copy()
    rest_pole = plan.elbow_poles[0, arm].copy()
    key_t, key_v, key_h = [0.0], [np.r_[rest_target, rest_pole]], [[0.0, 0.0]]
    now = REST_S + rng.uniform(0.0, 0.4)
    while True:
        targets = rng.integers(1, 4)
        plan_len = (0.9 + targets * (0.8 + 1.8) + 0.9) / style.tempo
        if now + plan_len > t[-1] - REST_S:
            break
        key_t += [now]
        key_v += [key_v[-1]]
        key_h += [[0.0, 0.0]]
        now += 0.9 / style.tempo
        for _ in range(targets):
            azimuth = s * rng.uniform(-0.3, 1.2)
            elevation = rng.uniform(-0.3, 0.35) * style.amplitude
            direction = np.array([np.cos(elevation) * np.cos(azimuth),
                                  np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
            value = np.r_[arm_target(direction, 0.99 * body.arm), [0.0, 0.3 * s, -1.0]]
            head = [-0.4 * elevation, 0.5 * azimuth]
            hold = rng.uniform(1.0, 1.8) / style.tempo
            key_t += [now, now + hold]
            key_v += [value, value]
            key_h += [head, head]
            now += hold + 0.8 / style.tempo
        key_t += [now + 0.1]
        key_v += [np.r_[rest_target, rest_pole]]
        key_h += [[0.0, 0.0]]
        now += rng.uniform(0.8, 1.6) / style.tempo
    curve = keyframes(t, key_t, key_v)
    plan.wrist_targets[:, arm] = curve[:, :3]
    plan.elbow_poles[:, arm] = curve[:, 3:]
    plan.head += keyframes(t, key_t, key_h)
    return plan


def plan_wave(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Wave: the upper arm out to the side, forearm up, the hand swinging side to side."""
    plan = standing_plan(t, body, rng)
    arm, s = _arm_index(style.side), style.side
    lengths = body.subject.bone_lengths()
    upper, fore = lengths["l_elbow"], lengths["l_wrist"]
    lift = 0.25 + 0.2 * style.amplitude  # elevation of the upper arm above horizontal (rad)
    elbow = upper * np.array([0.15, s * np.cos(lift), np.sin(lift)])
    raised = elbow + fore * np.array([0.1, -s * 0.15, 1.0]) / np.linalg.norm([0.1, 0.15, 1.0])
    rest = np.r_[plan.wrist_targets[0, arm], plan.elbow_poles[0, arm]]
    up = np.r_[raised, [0.0, s, -0.6]]
    key_t, key_v = [0.0], [rest]
    wave = np.zeros_like(t)
    hz = rng.uniform(2.0, 2.8) * style.tempo
    now = REST_S + rng.uniform(0.0, 0.4)
    while True:
        span = rng.uniform(2.0, 3.5)
        if now + (1.8 + span) / style.tempo > t[-1] - REST_S:
            break
        raise_s, lower_s = 0.9 / style.tempo, 0.9 / style.tempo
        key_t += [now, now + raise_s, now + raise_s + span, now + 2 * raise_s + span]
        key_v += [rest, up, up, rest]
        wave += envelope(t, now + 0.6 * raise_s, now + raise_s + span, 0.3)
        now += raise_s + span + lower_s + rng.uniform(0.8, 1.8)
    curve = keyframes(t, key_t, key_v)
    swing = 0.11 * style.amplitude * wave * np.sin(2 * np.pi * hz * t)
    plan.wrist_targets[:, arm] = curve[:, :3] + swing[:, None] * [0.0, 1.0, -0.25 * s]
    plan.elbow_poles[:, arm] = curve[:, 3:]
    return plan


def plan_shake_hands(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style
                     ) -> BodyPlan:
    """Shake hands: reach forward at waist height, pump the hand a few times, let go."""
    plan = standing_plan(t, body, rng)
    arm, s = _arm_index(style.side), style.side
    rest = np.r_[plan.wrist_targets[0, arm], plan.elbow_poles[0, arm]]
    grip = np.r_[body.arm * np.array([0.62, -0.08 * s, -0.5]), [-0.3, 0.6 * s, -1.0]]
    key_t, key_v, key_p = [0.0], [rest], [0.0]
    pump = np.zeros_like(t)
    hz = rng.uniform(1.8, 2.6) * style.tempo
    now = REST_S + rng.uniform(0.0, 0.5)
    while True:
        span = rng.uniform(1.5, 2.5)
        reach_s = 1.0 / style.tempo
        if now + 2 * reach_s + span > t[-1] - REST_S:
            break
        key_t += [now, now + reach_s, now + reach_s + span, now + 2 * reach_s + span]
        key_v += [rest, grip, grip, rest]
        key_p += [0.0, 0.12, 0.12, 0.0]
        pump += envelope(t, now + reach_s, now + reach_s + span, 0.25)
        now += 2 * reach_s + span + rng.uniform(1.0, 2.0)
    curve = keyframes(t, key_t, key_v)
    plan.wrist_targets[:, arm] = curve[:, :3]
    plan.wrist_targets[:, arm, 2] += 0.045 * style.amplitude * pump * np.sin(2 * np.pi * hz * t)
    plan.elbow_poles[:, arm] = curve[:, 3:]
    lean = keyframes(t, key_t, key_p)
    plan.pitch += lean
    plan.head[:, 0] += 0.5 * lean
    return plan


def plan_bow(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Bow: the torso bends forward at the hips, holds, straightens; the hips shift back."""
    plan = standing_plan(t, body, rng)
    bend = repeated_holds(t, rng, start_s=(0.0, 0.5), go_s=1.1 / style.tempo, hold_s=(0.5, 1.2),
                          back_s=1.3 / style.tempo, level=(0.65, 1.0, style.amplitude),
                          pause_s=(0.8, 1.6))
    plan.pitch += bend
    plan.neck[:, 0] += 0.25 * bend
    plan.root_xy[:, 0] -= 0.12 * body.leg * np.sin(bend)
    return plan


def plan_clap(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Clap: both hands in front of the chest, meeting and parting a few times a second."""
    plan = standing_plan(t, body, rng)
    rest = np.concatenate([plan.wrist_targets[0], plan.elbow_poles[0]], axis=1)  # (2, 6)
    closed, opened = 0.045, 0.22 + 0.1 * style.amplitude
    height, ahead = -0.42 * body.arm, 0.55 * body.arm
    hz = rng.uniform(1.8, 2.6) * style.tempo
    key_t, key_v = [0.0], [rest]
    clapping = np.zeros_like(t)
    ready = np.stack([np.r_[ahead, s * (0.5 * opened - body.shoulder_half_width), height,
                            -0.2, s, -0.6] for s in (1.0, -1.0)])
    now = REST_S + rng.uniform(0.0, 0.4)
    while True:
        span = rng.uniform(2.0, 4.0)
        lift = 0.8 / style.tempo
        if now + 2 * lift + span > t[-1] - REST_S:
            break
        key_t += [now, now + lift, now + lift + span, now + 2 * lift + span]
        key_v += [rest, ready, ready, rest]
        clapping += envelope(t, now + lift, now + lift + span, 0.3)
        now += 2 * lift + span + rng.uniform(0.8, 1.5)
    curve = keyframes(t, key_t, key_v)
    # Gap between the wrists: cosine between open and closed while clapping.
    close = clapping * 0.5 * (1 - np.cos(2 * np.pi * hz * t))
    inward = 0.5 * (opened - closed) * close
    plan.wrist_targets = curve[:, :, :3].copy()
    plan.wrist_targets[:, 0, 1] -= inward
    plan.wrist_targets[:, 1, 1] += inward
    plan.elbow_poles = curve[:, :, 3:].copy()
    return plan


def plan_sit_down(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Sit down on a chair behind oneself, sit a while, stand up again (feet stay planted)."""
    plan = standing_plan(t, body, rng)
    lengths = body.subject.bone_lengths()
    thigh, shin = lengths["l_knee"], lengths["l_ankle"]
    hip_drop = -lengths["l_hip"] * BONE_DIRECTION["l_hip"][2]
    seat_x = -0.97 * thigh
    seat_z = body.subject.ankle_height_m + shin + hip_drop + 0.01
    stand_z = body.standing_root_z
    transit = 1.7 / style.tempo
    start = REST_S + rng.uniform(0.2, 0.8)
    sit_s = max(min(rng.uniform(2.5, 4.0), t[-1] - 2 * REST_S - 2 * transit - start), 0.5)
    rise = start + transit + sit_s
    down = smoothstep((t - start) / transit) - smoothstep((t - rise) / transit)
    sink = (smoothstep((t - start - 0.25 * transit) / (0.75 * transit))
            - smoothstep((t - rise) / (0.75 * transit)))
    plan.root_xy[:, 0] += seat_x * down
    plan.root_z += (seat_z - stand_z) * sink
    # Lean forward while moving over the feet, sit slightly forward.
    moving = (np.sin(np.pi * np.clip((t - start) / transit, 0, 1))
              + np.sin(np.pi * np.clip((t - rise) / transit, 0, 1)))
    plan.pitch += (0.45 + 0.1 * style.amplitude) * moving + 0.12 * down
    hands = np.array([[0.42, 0.0, -0.72], [0.42, 0.0, -0.72]]) * body.arm
    plan.wrist_targets += down[:, None, None] * (hands - plan.wrist_targets[0])
    chair = np.eye(4)
    chair[:3, 3] = [seat_x + 0.05 * body.subject.height_m, 0.0,
                    seat_z - 0.055 * body.subject.height_m]
    plan.props["chair"] = chair
    return plan


def plan_raise_arms(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style
                    ) -> BodyPlan:
    """Raise both arms above the head, sideways or forwards, and lower them again."""
    plan = standing_plan(t, body, rng)
    forwards = rng.random() < 0.5
    # Up to about vertical (elevation 90 deg), never over to the other side.
    elevation = repeated_holds(t, rng, start_s=(0.0, 0.4), go_s=1.5 / style.tempo,
                               hold_s=(0.6, 1.4), back_s=1.5 / style.tempo,
                               level=(0.9, 1.0, (0.38 + 0.1 * style.amplitude) * np.pi),
                               pause_s=(0.6, 1.4), rest=-np.pi / 2)
    # Off the body's plane a little once raised, hanging straight at rest.
    off = 0.02 + 0.1 * smoothstep((elevation + np.pi / 2) / (np.pi / 2))
    for arm, s in enumerate((1.0, -1.0)):
        if forwards:
            direction = np.column_stack([np.cos(elevation) + off, 2 * s * off, np.sin(elevation)])
        else:
            direction = np.column_stack([off, s * (np.cos(elevation) + 2 * off),
                                         np.sin(elevation)])
        plan.wrist_targets[:, arm] = arm_target(direction, 0.995 * body.arm)
        plan.elbow_poles[:, arm] = [-1.0, 0.2 * s, 0.0]
    return plan


def plan_squat(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Squat: hips back and down with the heels on the floor, arms forward for balance."""
    plan = standing_plan(t, body, rng)
    depth = repeated_holds(t, rng, start_s=(0.0, 0.4), go_s=1.3 / style.tempo, hold_s=(0.3, 0.9),
                           back_s=1.3 / style.tempo, level=(0.75, 1.0, style.amplitude),
                           pause_s=(0.6, 1.2))
    plan.root_z -= 0.38 * body.leg * depth
    plan.root_xy[:, 0] -= 0.22 * body.leg * depth
    plan.pitch += 0.55 * depth
    forward = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for arm, s in enumerate((1.0, -1.0)):
        forward[arm] = arm_target([1.0, -0.05 * s, 0.1], 0.98 * body.arm)
    # Arms come forward in the world, so against the torso's forward bend.
    lift = np.clip(depth / 0.6, 0.0, 1.0)[:, None, None]
    plan.wrist_targets = (1 - lift) * plan.wrist_targets + lift * forward
    return plan


def plan_turn(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Turn on the spot by stepping round (a quarter or half turn), look, turn back."""
    plan = standing_plan(t, body, rng)
    angle = style.side * (np.pi if rng.random() < 0.6 else np.pi / 2)
    key_t, key_v = [0.0], [0.0]
    now = REST_S + rng.uniform(0.0, 0.4)
    heading = 0.0
    while True:
        turn, hold = 2.4 * abs(angle) / np.pi / style.tempo + 1.0, rng.uniform(1.0, 2.0)
        if now + turn + hold > t[-1] - REST_S:
            break
        heading = angle if heading == 0.0 else 0.0
        key_t += [now, now + turn]
        key_v += [key_v[-1], heading]
        now += turn + hold
    yaw = keyframes(t, key_t, key_v)
    rate = np.abs(np.gradient(yaw, t)) if t.shape[0] > 1 else np.zeros_like(t)
    activity = np.clip(rate / 0.5, 0.0, 1.0)
    plan.yaw += yaw
    plan.ankle_targets, plan.foot_yaw = stepping(t, plan.root_xy, yaw, activity, body,
                                                 step_hz=2.2, lift=0.07)
    return plan


def rounded_rectangle(half_x: float, half_y: float, radius: float, left: bool, step: float = 0.01
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed walking route starting at the origin heading +x, turning left or right.

    Returns points (N, 2), tangent headings (N,) (unwrapped, radians) and arc length (N,).
    """
    r = min(radius, half_x, half_y)
    sign = 1.0 if left else -1.0
    centre = np.array([0.0, sign * half_y])
    inner_x, inner_y = half_x - r, half_y - r
    # From the middle of the bottom edge (relative to the centre) going +x, the corners in turn
    # anticlockwise; each corner arc sweeps a quarter turn.
    corners = [(inner_x, -inner_y), (inner_x, inner_y), (-inner_x, inner_y), (-inner_x, -inner_y)]
    pieces = []
    for i, (cx, cy) in enumerate(corners):
        theta = np.linspace(-np.pi / 2 + i * np.pi / 2, i * np.pi / 2, 40)
        pieces.append(np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)]))
    loop = np.vstack([[0.0, -half_y]] + pieces + [[0.0, -half_y]])
    loop[:, 1] *= sign
    loop += centre
    seg = np.linalg.norm(np.diff(loop, axis=0), axis=1)
    arc_len = np.concatenate([[0.0], np.cumsum(seg)])
    fine = np.arange(0.0, arc_len[-1], step)
    points = np.column_stack([np.interp(fine, arc_len, loop[:, 0]),
                              np.interp(fine, arc_len, loop[:, 1])])
    tangent = np.gradient(points, axis=0)
    heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    return points, heading, fine


def plan_walk(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Walk a loop of about 2 x 1 m: towards, sideways, away, sideways, turning at the corners."""
    plan = standing_plan(t, body, rng, sway=0.004)
    scale = body.subject.height_m / 1.75
    half_x = rng.uniform(0.8, 1.1)
    half_y = rng.uniform(0.3, 0.6)
    points, heading, arc = rounded_rectangle(half_x, half_y, 0.3, left=style.side > 0)
    curvature = np.abs(np.gradient(heading, arc))
    speed_at = 1.0 * scale * style.tempo * (1.0 - 0.45 * np.clip(curvature * 0.3, 0.0, 1.0))
    walking = envelope(t, REST_S, t[-1] - REST_S, 1.0)
    travelled = np.zeros_like(t)
    dt = np.diff(t, prepend=t[0])
    for i in range(1, t.shape[0]):  # integrate ds/dt = v(s) frame by frame
        s_prev = travelled[i - 1] % arc[-1]
        travelled[i] = travelled[i - 1] + walking[i] * np.interp(s_prev, arc, speed_at) * dt[i]
    lap, where = np.divmod(travelled, arc[-1])
    plan.root_xy = np.column_stack([np.interp(where, arc, points[:, 0]),
                                    np.interp(where, arc, points[:, 1])])
    yaw = np.interp(where, arc, heading) + lap * (heading[-1] - heading[0] + (
        heading[1] - heading[0]))
    return _walking(plan, t, yaw, walking, body, style)


def _walking(plan: BodyPlan, t: np.ndarray, yaw: np.ndarray, walking: np.ndarray, body: Body,
             style: Style) -> BodyPlan:
    """``plan`` (its ``root_xy`` already on the path) walking: feet stepping along the path
    with heading ``yaw`` (T,), hips twisting and arms swinging as far as ``walking`` (T,) 0..1."""
    scale = body.subject.height_m / 1.75
    step_hz = 1.9 * style.tempo ** 0.5
    plan.ankle_targets, plan.foot_yaw = stepping(t, plan.root_xy, yaw, walking, body,
                                                 step_hz=step_hz, lift=0.09 * scale)
    stride = np.concatenate([[0.0], np.cumsum(np.diff(t) * step_hz / 2.0)])
    swing = 0.35 * style.amplitude * walking * np.cos(2 * np.pi * stride)
    plan.yaw += yaw + 0.08 * walking * np.cos(2 * np.pi * stride)
    plan.pitch += 0.05 * walking
    for arm, s in enumerate((1.0, -1.0)):
        angle = -s * swing
        direction = np.column_stack([np.sin(angle) + 0.02, np.full_like(t, 0.04 * s),
                                     -np.cos(angle)])
        plan.wrist_targets[:, arm] = arm_target(direction, (0.995 - 0.05 * walking[:, None])
                                                * body.arm)
    return plan


def plan_walk_line(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style, *,
                   speed_m_s: float, start_s: float) -> BodyPlan:
    """Walk straight ahead (+x) from ``start_s`` on at about ``speed_m_s``, speeding up and
    slowing down over a second, and stop ``REST_S`` before the end (a walk towards the robot,
    or across its view, once placed)."""
    plan = standing_plan(t, body, rng, sway=0.004)
    walking = _line_walking(t, start_s)
    dt = np.diff(t, prepend=t[0])
    plan.root_xy[:, 0] = np.cumsum(walking * dt) * speed_m_s
    return _walking(plan, t, np.zeros_like(t), walking, body, style)


def _line_walking(t: np.ndarray, start_s: float) -> np.ndarray:
    return envelope(t, start_s, t[-1] - REST_S, 1.0)


def walk_line_travel_s(duration_s: float, fps: float, start_s: float) -> float:
    """Seconds' worth of full-speed walking in :func:`plan_walk_line`: its path is this times
    the speed long."""
    t = np.arange(int(round(duration_s * fps))) / fps
    return float(np.sum(_line_walking(t, start_s) * np.diff(t, prepend=t[0])))


def plan_stand(t: np.ndarray, body: Body, rng: np.random.Generator, style: Style) -> BodyPlan:
    """Stand still (arms hanging, a little idle sway)."""
    return standing_plan(t, body, rng)


#: How a movement may start: arms hanging, raised above the head, or held out to the sides.
START_POSES: tuple[str, ...] = ("arms_down", "arms_up", "arms_sideways")
#: Elevation of the arms (radians above horizontal) of each raised start pose.
_START_ELEVATION = {"arms_up": 0.45 * np.pi, "arms_sideways": 0.0}
#: Seconds over which a start pose gives way to the movement's own arms.
START_BLEND_S = 0.8


def with_start_pose(plan: BodyPlan, t: np.ndarray, body: Body, pose: str, hold_s: float
                    ) -> BodyPlan:
    """``plan`` with both arms in ``pose`` (:data:`START_POSES`) up to ``hold_s`` seconds, then
    blending into the plan's own arms over :data:`START_BLEND_S`."""
    if pose not in START_POSES:
        raise ValueError(f"unknown start pose {pose!r}: choose one of {', '.join(START_POSES)}")
    if pose == "arms_down":
        return plan
    elevation = _START_ELEVATION[pose]
    off = 0.12  # off the body's plane, as raised arms are
    hold = (1.0 - smoothstep((t - hold_s) / START_BLEND_S))[:, None]
    for arm, s in enumerate((1.0, -1.0)):
        target = arm_target([off, s * (np.cos(elevation) + 2 * off), np.sin(elevation)], 0.995 * body.arm)
        pole = np.array([-1.0, 0.2 * s, 0.0])
        plan.wrist_targets[:, arm] = hold * target + (1 - hold) * plan.wrist_targets[:, arm]
        plan.elbow_poles[:, arm] = hold * pole + (1 - hold) * plan.elbow_poles[:, arm]
    return plan


#: The procedural version of every movement of :mod:`movements`.
PLANS = {
    "point": plan_point,
    "walk": plan_walk,
    "wave": plan_wave,
    "shake_hands": plan_shake_hands,
    "bow": plan_bow,
    "clap": plan_clap,
    "sit_down": plan_sit_down,
    "raise_arms": plan_raise_arms,
    "squat": plan_squat,
    "turn": plan_turn,
}


#: Procedural movements beyond the ten of the default set (the wide set and the test scenes).
EXTRA_PLANS = {"stand": plan_stand}


def procedural_motion(movement: str, subject: Subject, rng: np.random.Generator,
                      duration_s: float, fps: float, *, start_pose: str = "arms_down",
                      start_hold_s: float = 1.0, walk_speed_m_s: float | None = None,
                      walk_start_s: float = REST_S) -> Motion:
    """The procedural ``movement`` of ``subject`` (``rng`` draws its style and timing).

    ``movement``: one of :data:`PLANS` or :data:`EXTRA_PLANS`, or ``"walk_line"`` (straight
    ahead at ``walk_speed_m_s`` from ``walk_start_s`` on); ``start_pose`` and ``start_hold_s``:
    see :func:`with_start_pose`.
    """
    t = np.arange(int(round(duration_s * fps))) / fps
    style = Style.draw(rng)
    body = Body(subject)
    if movement == "walk_line":
        plan = plan_walk_line(t, body, rng, style, speed_m_s=walk_speed_m_s or 1.0, start_s=walk_start_s)
    else:
        plan = {**PLANS, **EXTRA_PLANS}[movement](t, body, rng, style)
    plan = with_start_pose(plan, t, body, start_pose, start_hold_s)
    return realise(plan, subject, movement, fps)

"""Motion capture retargeted to a subject: bone directions from the clip, lengths from the subject.

From a clip on the H-Anim joints (:mod:`hanim`) each limb's orientation is built from the clip's
joint positions (so the bone directions are the clip's); the twist of the neck, head and hands
comes from the clip's joint rotations, calibrated at the clip's most neutral frame (where they
are taken to equal the torso's, as the orientation convention has it); the feet point from the
ankle to the toe joint, flat where the foot stands. The pelvis path is scaled by the ratio of
the subject's leg length to the clip's, the clip resampled to the wanted frame rate, and the
pelvis lowered or raised so the lower ankle stands at the subject's ankle height, the heels and
toes above the floor. The result starts with the pelvis above the origin, facing +x.

The person stands in the neutral stance for the first and last ``REST_S`` seconds (so a tracker
can initialise) and blends into and out of the clip. Clips shorter than the wanted duration
repeat: one that stays in place plays forwards and backwards in turn; one that travels (a walk)
is cut after a few metres, the person turns round on the spot and plays it again the other way,
so that walking stays inside about 2.5 x 2.5 m.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from voodoo_cli.motion.hanim import HanimClip
from voodoo_cli.motion.library import REST_S, limb_frames
from voodoo_cli.motion.motion import (
    Motion,
    forward_kinematics,
    frame_from_z_and_x,
    normalize,
    rot_z,
    swing_to,
)
from voodoo_cli.motion.subjects import HEEL_FRACTION, Subject
from voodoo_cli.skeleton import JOINT_INDEX

#: A clip whose pelvis ends further than this from where it started travels (metres).
TRAVELLING_M = 0.5
#: Walking passes: the first from the start, then back and forth (metres).
FIRST_PASS_M = 1.1
PASS_M = 2.2
#: Seconds of turning round on the spot between passes.
TURN_S = 1.2
#: Seconds of neutral stance at the start and the end, and of blending it into the clip.
BLEND_S = 0.6

_LIMBS = (("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"), ("r_shoulder", "r_elbow"),
          ("r_elbow", "r_wrist"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
          ("r_hip", "r_knee"), ("r_knee", "r_ankle"))


def _j(name: str) -> int:
    return JOINT_INDEX[name]


def clip_orientations(clip: HanimClip) -> np.ndarray:
    """(T, 16, 3, 3) segment orientations (convention of :mod:`motion`) of the clip's frames."""
    q = clip.joints
    count = q.shape[0]
    up = q[:, _j("vc7")] - q[:, _j("humanoid_root")]
    left = (q[:, _j("l_hip")] - q[:, _j("r_hip")]
            + q[:, _j("l_shoulder")] - q[:, _j("r_shoulder")])
    torso = frame_from_z_and_x(up, np.cross(left, normalize(up)))
    forward = torso[..., :, 0]

    # The most neutral frame: limbs hanging straight down and the torso upright.
    down = np.array([0.0, 0.0, -1.0])
    score = np.arccos(np.clip(normalize(up) @ -down, -1, 1))
    for a, b in _LIMBS:
        score += np.arccos(np.clip(normalize(q[:, _j(b)] - q[:, _j(a)]) @ down, -1, 1))
    c = int(np.argmin(score))

    orient = np.empty((count, 16, 3, 3))
    orient[:, _j("humanoid_root")] = torso
    for side in "lr":
        upper, lower = limb_frames(q[:, _j(f"{side}_shoulder")], q[:, _j(f"{side}_elbow")],
                                   q[:, _j(f"{side}_wrist")], forward, bend=1.0)
        orient[:, _j(f"{side}_shoulder")], orient[:, _j(f"{side}_elbow")] = upper, lower
        thigh, shin = limb_frames(q[:, _j(f"{side}_hip")], q[:, _j(f"{side}_knee")],
                                  q[:, _j(f"{side}_ankle")], forward, bend=-1.0)
        orient[:, _j(f"{side}_hip")], orient[:, _j(f"{side}_knee")] = thigh, shin

    def calibrated(joint: str, neutral: np.ndarray) -> np.ndarray:
        g = clip.rotations[:, _j(joint)]
        return g @ (g[c].T @ neutral)

    head_twist = calibrated("skullbase", torso[c])
    orient[:, _j("vc7")] = swing_to(head_twist, q[:, _j("skullbase")] - q[:, _j("vc7")])
    head = swing_to(head_twist, q[:, _j("skull_vertex")] - q[:, _j("skullbase")])
    orient[:, _j("skullbase")] = head
    orient[:, _j("skull_vertex")] = head
    for k, side in enumerate("lr"):
        orient[:, _j(f"{side}_wrist")] = calibrated(f"{side}_wrist", orient[c, _j(f"{side}_elbow")])
        orient[:, _j(f"{side}_ankle")] = foot_orientations(q[:, _j(f"{side}_ankle")],
                                                           clip.toes[:, k], forward, clip.fps)
    return orient


def foot_orientations(ankle: np.ndarray, toe: np.ndarray, forward: np.ndarray, fps: float
                      ) -> np.ndarray:
    """(T, 3, 3) foot orientations from the ankle and toe joints (T, 3) of a clip.

    The toe joint lies below the ankle; the foot's own pitch is the ankle-to-toe pitch less its
    pitch while the foot stands on the floor (the frames with the ankle low and still), so a foot
    in stance is flat. The foot's heading is the toe's, turned to the side of the torso's
    ``forward`` (T, 3) where the toes point down past the vertical. Roll is not kept.
    """
    direction = normalize(toe - ankle)
    horizontal = direction * [1.0, 1.0, 0.0]
    ahead = np.sign(np.sum(horizontal * forward, axis=1, keepdims=True) + 1e-12)
    heading = normalize(ahead * horizontal + 0.05 * normalize(forward * [1.0, 1.0, 0.0]))
    pitch_down = np.arctan2(-direction[:, 2], np.sum(direction * heading, axis=1))
    speed = np.linalg.norm(np.gradient(ankle, axis=0), axis=1) * fps
    low = ankle[:, 2] < ankle[:, 2].min() + 0.02
    stance = low & (speed < np.percentile(speed[low], 50) + 1e-9)
    return foot_frames(heading, pitch_down - np.median(pitch_down[stance]))


def foot_frames(heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(T, 3, 3) feet rolled flat: +x along horizontal ``heading`` (T, 3) pitched toes-down by
    ``pitch`` (T,) radians, +y horizontal to the left."""
    up = np.array([0.0, 0.0, 1.0])
    x = np.cos(pitch)[:, None] * heading - np.sin(pitch)[:, None] * up
    y = normalize(np.cross(up, heading))
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def interpolate_rotations(rotations: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Rotations (T, J, 3, 3) at fractional frame indices ``frames`` (N,) by slerp."""
    last = rotations.shape[0] - 1
    frames = np.clip(frames, 0, last)
    lo = np.minimum(np.floor(frames).astype(int), max(last - 1, 0))
    hi = np.minimum(lo + 1, last)
    return blend_rotations(rotations[lo], rotations[hi], frames - lo)


def blend_rotations(a: np.ndarray, b: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Slerp from ``a`` to ``b`` (N, J, 3, 3) by ``weight`` (N,) in 0..1."""
    shape = a.shape
    rel = Rotation.from_matrix((np.swapaxes(a, -1, -2) @ b).reshape(-1, 3, 3)).as_rotvec()
    rel = rel.reshape(shape[:-2] + (3,)) * weight[:, None, None]
    step = Rotation.from_rotvec(rel.reshape(-1, 3)).as_matrix().reshape(shape)
    return a @ step


def _interpolate_points(points: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Points (T, 3) at fractional frame indices (N,) by linear interpolation."""
    index = np.arange(points.shape[0])
    return np.column_stack([np.interp(frames, index, points[:, k]) for k in range(3)])


def retarget(clip: HanimClip, subject: Subject, name: str, *, fps: float, duration_s: float,
             tempo: float = 1.0) -> Motion:
    """The clip performed by ``subject`` for ``duration_s`` at ``fps`` (see the module docstring).

    ``tempo`` > 1 plays the clip faster.
    """
    orient = clip_orientations(clip)
    lengths = subject.bone_lengths()
    clip_leg = np.mean(
        [np.linalg.norm(clip.joints[:, _j(a)] - clip.joints[:, _j(b)], axis=1).mean()
         for a, b in _LIMBS[4:]]) * 2.0
    scale = (lengths["l_knee"] + lengths["l_ankle"]) / clip_leg
    root = clip.joints[:, _j("humanoid_root")] * scale

    # Start above the origin, facing +x.
    forward = orient[0, _j("humanoid_root")][:, 0]
    turn = rot_z(-np.arctan2(forward[1], forward[0]))
    orient = turn @ orient
    root = (root - root[0] * [1.0, 1.0, 0.0]) @ turn.T

    count = int(round(duration_s * fps))
    rest, blend = int(round(REST_S * fps)), int(round(BLEND_S * fps))
    if count < 4 * (rest + blend):
        rest = blend = 0
    playing = count - 2 * (rest + blend)
    step = tempo * clip.fps / fps  # clip frames per output frame
    travelled = np.linalg.norm(root[-1, :2] - root[0, :2])
    if travelled < TRAVELLING_M:
        span = root.shape[0] - 1
        cursor = np.arange(playing) * step
        frames = span - np.abs(np.mod(cursor, 2 * span) - span) if span > 0 else cursor * 0
        out_orient = interpolate_rotations(orient, frames)
        out_root = _interpolate_points(root, frames)
    else:
        out_orient, out_root = _walk_passes(orient, root, playing, step, int(TURN_S * fps))
    if rest + blend:
        out_orient, out_root = _standing_at_both_ends(out_orient, out_root, rest, blend)

    joints = forward_kinematics(out_root, out_orient, lengths)
    ankles = joints[:, [_j("l_ankle"), _j("r_ankle")], 2].min(axis=1)
    joints[..., 2] += (subject.ankle_height_m - ankles)[:, None]
    for side in "lr":
        k = _j(f"{side}_ankle")
        out_orient[:, k] = soles_above_floor(out_orient[:, k], joints[:, k, 2], subject)
    return Motion(name=name, fps=fps, joints=joints, orientations=out_orient)


def soles_above_floor(feet: np.ndarray, ankle_z: np.ndarray, subject: Subject) -> np.ndarray:
    """Foot orientations (T, 3, 3) pitched no further than keeps toe tip and heel above z = 0.

    A rigid foot has no toes to bend at push-off; ``ankle_z`` (T,) metres. Feet are taken as
    rolled flat (their y axis horizontal).
    """
    length, sole = subject.foot_length_m, subject.ankle_height_m
    # Feet are rolled flat, so the left axis is horizontal and gives the heading.
    heading = normalize(np.cross(feet[:, :, 1], [0.0, 0.0, 1.0]))
    pitch = np.arctan2(-feet[:, 2, 0], np.sum(feet[:, :, 0] * heading, axis=1))

    def limit(reach: float) -> np.ndarray:
        # reach * sin(p) + sole * cos(p) <= ankle_z bounds the pitch p towards that end.
        # An ankle higher than that end can reach leaves the pitch free.
        radius = np.hypot(reach, sole)
        bound = np.arcsin(np.clip(ankle_z / radius, -1.0, 1.0)) - np.arctan2(sole, reach)
        return np.where(ankle_z >= radius, np.pi, bound)

    toe_down = limit((1.0 - HEEL_FRACTION) * length)
    heel_down = limit(HEEL_FRACTION * length)
    return foot_frames(heading, np.clip(pitch, -heel_down, toe_down))


def _neutral(orientations: np.ndarray) -> np.ndarray:
    """(16, 3, 3) the neutral stance facing where the torso of ``orientations`` (16, 3, 3) faces."""
    forward = orientations[_j("humanoid_root"), :, 0]
    return np.broadcast_to(rot_z(np.arctan2(forward[1], forward[0])), (16, 3, 3))


def _standing_at_both_ends(orient: np.ndarray, root: np.ndarray, rest: int, blend: int
                           ) -> tuple[np.ndarray, np.ndarray]:
    """The playback (N, 16, 3, 3) and (N, 3) with ``rest`` frames of neutral stance and ``blend``
    frames of blending before and after it (N + 2 (rest + blend) frames)."""
    w = np.arange(1, blend + 1) / (blend + 1)
    w = w * w * (3 - 2 * w)
    first, last = _neutral(orient[0]), _neutral(orient[-1])
    ones = np.ones(blend)
    lead = np.concatenate([np.broadcast_to(first, (rest, 16, 3, 3)),
                           blend_rotations(first[None] * ones[:, None, None, None],
                                           orient[0][None] * ones[:, None, None, None], w)])
    tail = np.concatenate([blend_rotations(orient[-1][None] * ones[:, None, None, None],
                                           last[None] * ones[:, None, None, None], w),
                           np.broadcast_to(last, (rest, 16, 3, 3))])
    n = rest + blend
    return (np.concatenate([lead, orient, tail]),
            np.concatenate([np.repeat(root[:1], n, axis=0), root, np.repeat(root[-1:], n, axis=0)]))


def _walk_passes(orient: np.ndarray, root: np.ndarray, count: int, step: float,
                 turn_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Back-and-forth passes of a travelling clip with turns on the spot between them."""
    distance = np.linalg.norm(root[:, :2] - root[0, :2], axis=1)
    out_orient = np.empty((count, 16, 3, 3))
    out_root = np.empty((count, 3))
    done, heading, anchor = 0, 0.0, np.zeros(2)
    limit = FIRST_PASS_M
    while done < count:
        beyond = np.nonzero(distance >= limit)[0]
        last = float(beyond[0]) if beyond.size else float(root.shape[0] - 1)
        frames = np.arange(0.0, last, step)[: count - done]
        yaw = rot_z(np.array(heading))
        pass_orient = yaw @ interpolate_rotations(orient, frames)
        local = _interpolate_points(root, frames)
        pass_root = np.column_stack([(local[:, :2] - root[0, :2]) @ yaw[:2, :2].T + anchor,
                                     local[:, 2]])
        n = frames.shape[0]
        out_orient[done:done + n], out_root[done:done + n] = pass_orient, pass_root
        done += n
        if done >= count:
            break
        # Turn round on the spot: blend the last pose into the first, the yaw sweeping by pi.
        n_turn = min(turn_frames, count - done)
        w = (np.arange(1, n_turn + 1) / (turn_frames + 1))
        w = w * w * (3 - 2 * w)
        end_local = np.swapaxes(yaw, 0, 1) @ pass_orient[-1]
        start_local = orient[0]
        blended = blend_rotations(np.broadcast_to(end_local, (n_turn, 16, 3, 3)),
                                  np.broadcast_to(start_local, (n_turn, 16, 3, 3)), w)
        sweep = rot_z(heading + np.pi * w)
        out_orient[done:done + n_turn] = sweep[:, None] @ blended
        anchor = pass_root[-1, :2]
        out_root[done:done + n_turn, :2] = anchor
        out_root[done:done + n_turn, 2] = (1 - w) * pass_root[-1, 2] + w * root[0, 2]
        done += n_turn
        heading += np.pi
        limit = PASS_M
    return out_orient, out_root

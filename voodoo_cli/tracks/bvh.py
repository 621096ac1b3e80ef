"""The tracked posture as a BVH skeleton and motion (opens in Blender, Y up).

The hierarchy is the contract's joint tree (``voodoo_cli.skeleton.JOINT_PARENT``) rooted at
``humanoid_root``, with the H-Anim names. Every joint has six channels,
``Xposition Yposition Zposition Zrotation Xrotation Yrotation`` (as the Bandai-Namco motion
capture files do), so the forward kinematics of the file puts every tracked joint exactly where
the tracker put it, even where the tracker's bone lengths vary from frame to frame.

Coordinates: metres, Y up, the axes of the project's own BVH reader
(``voodoo_cli.motion.bvh``, the mocap convention): BVH (x, y, z) = world (y, z, x), so the
world's forward x is the BVH's facing +Z and ``voodoo_cli.motion.bvh.to_world`` gives the
world joints back. Blender's default import (forward -Z, up Y) stands the person upright, a
person facing world +x facing the front view. Rotations are degrees, ``R = Rz(z) Rx(x) Ry(y)``
in the channel order, each in (-180, 180] (scipy's Euler ranges; not unwrapped from frame to
frame). Frame time: the median step between stamps.

Rest pose and rotations: the rest pose is the posture of a reference frame (the first in which
the most joints were tracked); every joint's rotation in a frame is the rotation of the limb
that carries its bones since that reference frame, taken from the tracked limb poses (world <-
limb). The bone from a joint to its child therefore turns with its limb, the position channels
stay close to the rest offsets, and Blender draws the bones along the limbs. A joint whose limb
has no pose in the file (a tracks.csv, a limb never tracked) turns with its bones: the best
rigid fit of its rest bones onto the current ones where it has two or more (Horn), else the
shortest arc. Gaps (a joint or limb lost for a while) are filled with the nearest
tracked frame before (else after) them; a joint never tracked sits on its parent.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from voodoo_cli.atomic import TemporaryBeside
from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.bvh import BVH_TO_WORLD
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES, JOINT_PARENT
from voodoo_cli.tracker.config import BodyModelConfig
from voodoo_cli.tracker.geometry import horn_batch
from voodoo_cli.tracks.reader import TrackPoses, read_track, read_track_poses, track_file

#: BVH <- world (a proper rotation): the inverse of the BVH reader's axes.
BVH_FROM_WORLD = BVH_TO_WORLD.T
CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
#: Frame time of a track with a single frame (nothing to take the period from).
SINGLE_FRAME_TIME_S = 1.0 / 30.0
#: Decimals of the motion values in the file.
ROTATION_DECIMALS = 6
#: A leaf joint's End Site continues its incoming bone by this fraction (Blender draws the bone).
END_SITE_FRACTION = 0.25


def limb_joints_of(model: BodyModelConfig | None = None) -> dict[str, list[str]]:
    """Which contract joints each limb of a body model carries (its ``points``); the default
    model where none is given."""
    model = BodyModelConfig() if model is None else model
    return {limb.name: [p for p in limb.points if p in JOINT_INDEX] for limb in model.limbs}


def children_of(joint: str) -> list[str]:
    """Child joints in JOINT_NAMES order."""
    return [c for c in JOINT_NAMES if JOINT_PARENT[c] == joint]


def hierarchy_order() -> list[str]:
    """Joints depth first from the root: the order of the BVH hierarchy and motion columns."""
    order: list[str] = []
    stack = ["humanoid_root"]
    while stack:
        joint = stack.pop()
        order.append(joint)
        stack.extend(reversed(children_of(joint)))
    return order


def bone_limbs(limb_joints: Mapping[str, Sequence[str]], limbs: Sequence[str]) -> dict[str, str]:
    """The limb that turns each joint's bones: among ``limbs`` carrying the joint, the one that
    also carries most of its children (a leaf: its parent). Joints without such a limb are left
    out."""
    out = {}
    for joint in JOINT_NAMES:
        partners = children_of(joint) or [JOINT_PARENT[joint]]
        candidates = [l for l in limbs if joint in limb_joints.get(l, ())]
        if candidates:
            out[joint] = max(candidates, key=lambda l: sum(p in limb_joints[l] for p in partners))
    return out


def _fill_gaps(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(F, ...) values with invalid frames taken from the last valid frame before (else the first
    after); all-invalid stays as is."""
    f = np.arange(len(valid))
    if not valid.any():
        return values
    last = np.maximum.accumulate(np.where(valid, f, -1))
    first = np.flatnonzero(valid)[0]
    return values[np.where(last >= 0, last, first)]


def _shortest_arc(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations turning unit vectors u (3,) onto v (F, 3) by the smallest angle."""
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    axis = np.cross(u, v)
    sin = np.linalg.norm(axis, axis=-1)
    cos = v @ u
    angle = np.arctan2(sin, cos)
    # antiparallel: any axis normal to u
    normal = np.cross(u, np.eye(3)[int(np.argmin(np.abs(u)))])
    normal = normal / np.linalg.norm(normal)
    axis = np.where(sin[:, None] > 1e-12, axis / np.maximum(sin, 1e-12)[:, None], normal)
    return Rotation.from_rotvec(axis * angle[:, None]).as_matrix()


def _turn_bones(rest: np.ndarray, bones: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations of a joint that turn its rest bones (K, 3) onto its bones (F, K, 3):
    with two or more bones the best rigid fit (weighted Horn, the joint itself as a third point,
    so the twist is found too), else or where the bones are collinear the shortest arc of the
    first bone."""
    n, k = bones.shape[:2]
    arc = _shortest_arc(rest[0] / np.linalg.norm(rest[0]), bones[:, 0])
    if k < 2:
        return arc
    model = np.broadcast_to(np.vstack([np.zeros(3), rest]), (n, k + 1, 3)).reshape(-1, 3)
    data = np.concatenate([np.zeros((n, 1, 3)), bones], axis=1).reshape(-1, 3)
    group = np.repeat(np.arange(n), k + 1)
    rotation, _, valid = horn_batch(model, data, np.ones(len(group)), group, n)
    return np.where(valid[:, None, None], rotation, arc)


def bvh_motion(poses: TrackPoses, limb_joints: Mapping[str, Sequence[str]]):
    """The rest offsets and channel values of a track.

    Returns (offsets {joint: (3,) metres in the parent joint's rest frame, BVH axes}, motion
    (F, 16, 6) in :func:`hierarchy_order`: local position (m) then Z, X, Y rotation (degrees)).
    Inside, ``P`` (F, 16, 3) are the joints and ``W[joint]`` (F, 3, 3) the joints' rotations
    since the reference frame, both in BVH axes.
    """
    n = len(poses.stamps)
    if n == 0:
        raise VoodooError("the track has no frames: nothing to export")
    tracked = np.all(np.isfinite(poses.joints), axis=2)  # (F, 16)
    world = poses.joints.copy()
    for j, name in enumerate(JOINT_NAMES):  # JOINT_NAMES lists parents first
        if tracked[:, j].any():
            world[:, j] = _fill_gaps(world[:, j], tracked[:, j])
        else:
            parent = JOINT_PARENT[name]
            world[:, j] = world[:, JOINT_INDEX[parent]] if parent else 0.0
    P = world @ BVH_FROM_WORLD.T
    ref = int(np.argmax(tracked.sum(axis=1)))

    drive = bone_limbs(limb_joints, sorted(poses.limb_rotations))
    W: dict[str, np.ndarray] = {}
    for name in JOINT_NAMES:
        limb = drive.get(name)
        rot = poses.limb_rotations.get(limb) if limb else None
        have = np.all(np.isfinite(rot), axis=(1, 2)) if rot is not None else np.zeros(n, bool)
        if have.any():
            r = _fill_gaps(rot, have)
            # world <- limb now times limb <- world at the reference frame, in BVH axes
            W[name] = BVH_FROM_WORLD @ r @ r[ref].T @ BVH_FROM_WORLD.T
            continue
        kids = children_of(name)
        if kids:
            bones = P[:, [JOINT_INDEX[k] for k in kids]] - P[:, JOINT_INDEX[name]][:, None]  # (F, K, 3)
            if np.linalg.norm(bones[ref, 0]) > 1e-9:
                W[name] = _turn_bones(bones[ref], bones)
                continue
        parent = JOINT_PARENT[name]
        W[name] = W[parent] if parent else np.broadcast_to(np.eye(3), (n, 3, 3))

    order = hierarchy_order()
    motion = np.empty((n, len(order), 6))
    for k, name in enumerate(order):
        parent = JOINT_PARENT[name]
        if parent is None:
            local_t = P[:, JOINT_INDEX[name]]
            local_r = W[name]
        else:
            wp = W[parent]
            local_t = np.einsum("fji,fj->fi", wp, P[:, JOINT_INDEX[name]] - P[:, JOINT_INDEX[parent]])
            local_r = np.einsum("fji,fjk->fik", wp, W[name])
        with warnings.catch_warnings():
            # At gimbal lock scipy sets one angle to zero and the others still give the rotation.
            warnings.filterwarnings("ignore", message="Gimbal lock detected")
            zxy = Rotation.from_matrix(local_r).as_euler("ZXY", degrees=True)
        motion[:, k, :3] = local_t
        motion[:, k, 3:] = wrap_degrees(zxy)
    offsets = {name: motion[ref, k, :3].copy() for k, name in enumerate(order)}
    offsets["humanoid_root"] = np.zeros(3)
    return offsets, motion


def wrap_degrees(angles: np.ndarray) -> np.ndarray:
    """Angles (degrees) in (-180, 180], as written to six decimals (so none prints as -180)."""
    angles = np.round(np.asarray(angles, dtype=np.float64), ROTATION_DECIMALS)
    return np.where(angles <= -180.0, angles + 360.0, angles)


def frame_time(stamps: np.ndarray) -> float:
    """Median step between stamps in seconds (SINGLE_FRAME_TIME_S for fewer than two)."""
    steps = np.diff(np.asarray(stamps, dtype=np.float64))
    steps = steps[steps > 0]
    return float(np.median(steps)) if len(steps) else SINGLE_FRAME_TIME_S


def _hierarchy_text(offsets: Mapping[str, np.ndarray]) -> list[str]:
    lines = ["HIERARCHY"]

    def emit(name: str, depth: int) -> None:
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.6f}" for v in offsets[name]))
        lines.append(f"{pad}\tCHANNELS 6 " + " ".join(CHANNELS))
        kids = children_of(name)
        for kid in kids:
            emit(kid, depth + 1)
        if not kids:
            end = END_SITE_FRACTION * offsets[name]
            end_offset = " ".join(f"{v:.6f}" for v in end)
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {end_offset}", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    emit("humanoid_root", 0)
    return lines


def export_bvh(
    tracks_path: Path,
    bvh_path: Path,
    limb_joints: Mapping[str, Sequence[str]] | None = None,
) -> None:
    """Write the track in ``tracks_path`` (tracks.mcap, or tracks.csv without limb poses, or an
    output folder holding them) as a BVH file at ``bvh_path`` (written under a temporary name, then renamed).

    ``limb_joints``: the contract joints each limb carries (``points`` of the body model that
    tracked the session, see :func:`limb_joints_of`); it says which limb turns which bone.
    """
    tracks_path, bvh_path = track_file(tracks_path), Path(bvh_path)
    if tracks_path.suffix.lower() == ".csv":
        track = read_track(tracks_path)
        poses = TrackPoses(track.stamps, track.joints, {}, {})
    else:
        poses = read_track_poses(tracks_path)
    offsets, motion = bvh_motion(poses, limb_joints_of() if limb_joints is None else limb_joints)
    lines = _hierarchy_text(offsets)
    lines += ["MOTION", f"Frames: {motion.shape[0]}", f"Frame Time: {frame_time(poses.stamps):.6f}"]
    body = "\n".join(lines) + "\n"
    rows = motion.reshape(motion.shape[0], -1)
    with TemporaryBeside(bvh_path) as temporary, open(temporary, "w") as f:
        f.write(body)
        np.savetxt(f, rows, fmt=f"%.{ROTATION_DECIMALS}f", delimiter=" ")

"""What a picture shows, in world coordinates: the placed limb frustums, their faces, the
2D relations, the correspondences, the floor grid and the 3D view's viewpoint.

Limb shapes follow the tracker's body model (``voodoo_cli.tracker.model``): an elliptic frustum
in the limb frame with axis z, bottom ellipse of semi-axes ``(a0, b0)`` at z = 0 and top ellipse
``(a1, b1)`` at z = ``length``; :data:`LimbShape` is ``(a0, b0, a1, b1, length)`` metres, the
tuple that :func:`voodoo_cli.tracker.model.limb_shapes` gives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from voodoo_cli.recording.frames import Frame
from voodoo_cli.skeleton import BONES
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import LimbShape


@dataclass(frozen=True)
class PlacedLimbs:
    """The limbs that have both a shape and a finite pose: ``names`` (L,), ``shapes`` (L, 5)
    ``(a0, b0, a1, b1, length)`` metres, ``rotation`` (L, 3, 3) and ``translation`` (L, 3)
    world <- limb, ``lost`` (L,) bool."""

    names: tuple[str, ...]
    shapes: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    lost: np.ndarray

    def __len__(self) -> int:
        return len(self.names)


def placed_limbs(posture, shapes: Mapping[str, LimbShape]) -> PlacedLimbs:
    """The limbs of a posture (``limb_poses``, optional ``fits`` with ``lost``) that ``shapes``
    describes, in the posture's order; a posture of None places none."""
    poses = {} if posture is None else posture.limb_poses
    fits = getattr(posture, "fits", None) or {}
    names = tuple(
        n for n, pose in poses.items()
        if n in shapes and np.all(np.isfinite(pose.rotation)) and np.all(np.isfinite(pose.translation))
    )
    if not names:
        return PlacedLimbs((), np.zeros((0, 5)), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool))
    return PlacedLimbs(
        names,
        np.array([shapes[n] for n in names], dtype=np.float64),
        np.stack([poses[n].rotation for n in names]).astype(np.float64),
        np.stack([poses[n].translation for n in names]).astype(np.float64),
        np.array([bool(getattr(fits.get(n), "lost", False)) for n in names]),
    )


def frustum_rings(limbs: PlacedLimbs, samples: int) -> np.ndarray:
    """(L, 2, samples, 3) world points on each limb's bottom and top ellipse."""
    theta = 2 * np.pi * np.arange(samples) / samples
    a = limbs.shapes[:, [0, 2]]  # (L, 2): bottom, top
    b = limbs.shapes[:, [1, 3]]
    z = np.stack([np.zeros(len(limbs)), limbs.shapes[:, 4]], axis=1)
    local = np.stack([
        a[:, :, None] * np.cos(theta),
        b[:, :, None] * np.sin(theta),
        np.broadcast_to(z[:, :, None], (len(limbs), 2, samples)),
    ], axis=-1)
    return np.einsum("lij,lrsj->lrsi", limbs.rotation, local) + limbs.translation[:, None, None, :]


@dataclass(frozen=True)
class Faces:
    """The faces of every limb's closed frustum mesh in world.

    ``sides`` (L * S, 4, 3) quads between the two ellipses, ``caps`` (L * 2, S, 3) the bottom and
    top polygons; ``side_limb`` (L * S,) and ``cap_limb`` (L * 2,) limb indices; ``side_normal``
    (L * S, 3) and ``cap_normal`` (L * 2, 3) outward unit normals."""

    sides: np.ndarray
    side_limb: np.ndarray
    side_normal: np.ndarray
    caps: np.ndarray
    cap_limb: np.ndarray
    cap_normal: np.ndarray


def frustum_faces(limbs: PlacedLimbs, samples: int) -> Faces:
    """The side quads and caps of each limb's frustum, sampled at ``samples`` points around."""
    rings = frustum_rings(limbs, samples)  # (L, 2, S, 3)
    nxt = np.roll(rings, -1, axis=2)
    sides = np.stack([rings[:, 0], nxt[:, 0], nxt[:, 1], rings[:, 1]], axis=2)  # (L, S, 4, 3)
    n_limbs = len(limbs)
    sides = sides.reshape(-1, 4, 3)
    side_limb = np.repeat(np.arange(n_limbs), samples)
    normal = np.cross(sides[:, 2] - sides[:, 0], sides[:, 3] - sides[:, 1])
    # Outward: away from the limb's axis point at the face's height.
    axis_dir = limbs.rotation[:, :, 2][side_limb]
    centre = sides.mean(axis=1)
    along = np.einsum("ij,ij->i", centre - limbs.translation[side_limb], axis_dir)
    outward = centre - (limbs.translation[side_limb] + along[:, None] * axis_dir)
    normal *= np.sign(np.einsum("ij,ij->i", normal, outward))[:, None]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    caps = rings.reshape(-1, samples, 3)
    cap_limb = np.repeat(np.arange(n_limbs), 2)
    cap_normal = limbs.rotation[:, :, 2][cap_limb] * np.tile([-1.0, 1.0], n_limbs)[:, None]
    return Faces(sides, side_limb, normal, caps, cap_limb, cap_normal)


def joint_array(joints: Mapping[str, np.ndarray] | None) -> tuple[tuple[str, ...], np.ndarray]:
    """The finite joints of a mapping: names and (J, 3) positions."""
    joints = joints or {}
    names = tuple(n for n, p in joints.items() if np.all(np.isfinite(np.asarray(p, dtype=np.float64))))
    points = np.array([joints[n] for n in names], dtype=np.float64).reshape(-1, 3)
    return names, points


def bone_segments(joints: Mapping[str, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
    """(B, 3) start and end points of the skeleton's bones whose two joints are both given."""
    names, points = joint_array(joints)
    where = {n: i for i, n in enumerate(names)}
    pairs = np.array([(where[a], where[b]) for a, b in BONES if a in where and b in where], dtype=int).reshape(-1, 2)
    return points[pairs[:, 0]], points[pairs[:, 1]]


@dataclass(frozen=True)
class Correspondences:
    """Data and model points (M, 3) world metres, ``kind`` (M,) names (free, body, limb, point,
    line, band)."""

    data: np.ndarray
    model: np.ndarray
    kind: np.ndarray

    @classmethod
    def empty(cls) -> "Correspondences":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype="<U5"))


def correspondences_of(posture) -> Correspondences:
    """The posture's correspondences of its last iteration (none where it has none)."""
    c = getattr(posture, "correspondences", None)
    if c is None or len(c.data) == 0:
        return Correspondences.empty()
    return Correspondences(np.asarray(c.data, dtype=np.float64).reshape(-1, 3),
                           np.asarray(c.model, dtype=np.float64).reshape(-1, 3),
                           np.asarray(c.kind).astype(str))


def line_relations(posture, measurements: Measurements | None) -> tuple[np.ndarray, np.ndarray]:
    """The 2D relations (section IV-B.5) as (R, 3) points on the rays and (R, 3) model points.

    From the measured rays where they are given and the posture has their model points: the
    ray's point closest to the model point; else the posture's ``line`` correspondences.
    """
    points = getattr(posture, "points", None) or {}
    if measurements is not None and measurements.line_relations and points:
        on_ray, model = [], []
        for rel in measurements.line_relations:
            known = np.array([n in points for n in rel.model_points], dtype=bool)
            if not np.any(known):
                continue
            m = np.array([points[n] for n, k in zip(rel.model_points, known) if k], dtype=np.float64)
            o, d = rel.origins[known], rel.directions[known]
            t = np.maximum(np.einsum("ij,ij->i", m - o, d), 0.0)
            on_ray.append(o + t[:, None] * d)
            model.append(m)
        if on_ray:
            return np.concatenate(on_ray), np.concatenate(model)
    c = correspondences_of(posture)
    line = c.kind == "line"
    return c.data[line], c.model[line]


def rays(posture, measurements: Measurements | None, overshoot: float, default_length: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """(R, 3) starts and ends of the measured rays for the 3D view: from the camera centre to
    ``overshoot`` metres past the point nearest to the ray's model point (``default_length``
    metres where the posture lacks that point)."""
    if measurements is None or not measurements.line_relations:
        return np.zeros((0, 3)), np.zeros((0, 3))
    points = getattr(posture, "points", None) or {}
    starts, ends = [], []
    for rel in measurements.line_relations:
        m = np.array([points.get(n, np.full(3, np.nan)) for n in rel.model_points], dtype=np.float64).reshape(-1, 3)
        t = np.einsum("ij,ij->i", m - rel.origins, rel.directions) + overshoot
        t = np.where(np.isfinite(t) & (t > 0), t, default_length)
        starts.append(rel.origins)
        ends.append(rel.origins + t[:, None] * rel.directions)
    return np.concatenate(starts), np.concatenate(ends)


def floor_grid(centre_xy: np.ndarray, extent: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(G, 3) starts and ends of floor lines (z = 0) on multiples of ``spacing`` within
    ``extent`` metres of ``centre_xy`` in x and y."""
    lo = np.ceil((np.asarray(centre_xy) - extent) / spacing) * spacing
    hi = np.floor((np.asarray(centre_xy) + extent) / spacing) * spacing
    xs = np.arange(lo[0], hi[0] + spacing / 2, spacing)
    ys = np.arange(lo[1], hi[1] + spacing / 2, spacing)
    along_y = (np.stack([xs, np.full_like(xs, lo[1]), np.zeros_like(xs)], 1),
               np.stack([xs, np.full_like(xs, hi[1]), np.zeros_like(xs)], 1))
    along_x = (np.stack([np.full_like(ys, lo[0]), ys, np.zeros_like(ys)], 1),
               np.stack([np.full_like(ys, hi[0]), ys, np.zeros_like(ys)], 1))
    return np.concatenate([along_y[0], along_x[0]]), np.concatenate([along_y[1], along_x[1]])


def view_target(frame: Frame, posture) -> np.ndarray:
    """(3,) world point the 3D view looks at: the tracked root, else the ground-truth root, else
    a point 2.5 m along the first camera's optical axis at 1 m height."""
    for joints in (getattr(posture, "joints", None), frame.ground_truth):
        root = (joints or {}).get("humanoid_root")
        if root is not None and np.all(np.isfinite(root)):
            return np.asarray(root, dtype=np.float64)
    poses = getattr(posture, "limb_poses", None) or {}
    for pose in poses.values():
        if np.all(np.isfinite(pose.translation)):
            return np.asarray(pose.translation, dtype=np.float64)
    cameras = list(frame.world_from_camera.values())
    if cameras:
        ahead = cameras[0].apply(np.array([0.0, 0.0, 2.5]))
        return np.array([ahead[0], ahead[1], 1.0])
    return np.array([2.5, 0.0, 1.0])


def view_pose(target: np.ndarray, robot: np.ndarray, azimuth_deg: float, elevation_deg: float, distance: float) -> np.ndarray:
    """(3,) eye of the 3D view: ``distance`` from ``target``, turned ``azimuth_deg`` about the
    vertical from the direction towards ``robot`` and raised ``elevation_deg``."""
    towards = np.asarray(robot, dtype=np.float64)[:2] - np.asarray(target, dtype=np.float64)[:2]
    heading = np.arctan2(towards[1], towards[0]) if np.linalg.norm(towards) > 1e-6 else np.pi
    az, el = heading + np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.asarray(target, dtype=np.float64) + distance * np.array(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def robot_position(frame: Frame) -> np.ndarray:
    """(3,) mean position of the session's cameras in world (the origin without any)."""
    cameras = list(frame.world_from_camera.values())
    if not cameras:
        return np.zeros(3)
    return np.mean([c.translation for c in cameras], axis=0)


def camera_positions(frame: Frame) -> tuple[tuple[str, ...], np.ndarray]:
    """The cameras' frame ids and (C, 3) positions in world."""
    names = tuple(frame.world_from_camera)
    return names, np.array([frame.world_from_camera[n].translation for n in names], dtype=np.float64).reshape(-1, 3)

"""The tracked scene as ``visualization_msgs/msg/MarkerArray`` markers (Foxglove and RViz show it).

A limb is drawn as its degenerate cylinder (paper section III-C), an elliptic frustum in the limb
frame: axis z, bottom ellipse (a0 along x, b0 along y) at z = 0, top ellipse (a1, b1) at
z = length (the convention of ``voodoo_cli.tracker.geometry``). A TRIANGLE_LIST marker carries
the two ellipses exactly, placed by the limb's pose; a CYLINDER marker could not. The bones are
one LINE_LIST, and, where the configuration asks for them, the correspondences of the last ICP
iteration one LINE_LIST per kind in its colour.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Mapping

import numpy as np
from numba import njit
from scipy.spatial.transform import Rotation

from voodoo_cli.recording.frames import Transform
from voodoo_cli.tracker.model import frustum_mesh
from voodoo_cli.tracks.cdr import LINE_LIST, TRIANGLE_LIST, Marker, pack_points

#: Limb mesh colour (r, g, b, a); a lost limb is drawn in LOST_COLOR.
LIMB_COLOR = (0.25, 0.55, 0.95, 0.55)
LOST_COLOR = (0.95, 0.2, 0.15, 0.55)
SKELETON_COLOR = (1.0, 1.0, 1.0, 1.0)
#: Correspondence line colour by kind (paper IV-A input kinds plus the elastic bands).
KIND_COLORS = {
    "free": (0.6, 0.6, 0.6, 0.8),
    "body": (0.2, 0.8, 0.3, 0.9),
    "limb": (0.1, 0.9, 0.9, 0.9),
    "point": (1.0, 0.85, 0.1, 1.0),
    "line": (1.0, 0.4, 0.9, 1.0),
    "band": (1.0, 0.55, 0.0, 1.0),
}
OTHER_KIND_COLOR = (1.0, 1.0, 1.0, 0.8)
#: Line widths (metres; a LINE_LIST marker's scale.x).
BONE_WIDTH_M = 0.01
CORRESPONDENCE_WIDTH_M = 0.002
#: Marker namespaces.
LIMBS_NS, SKELETON_NS, CORRESPONDENCES_NS = "limbs", "skeleton", "correspondences"


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices -> (N, 4) unit quaternions (x, y, z, w) with w >= 0.

    Compiled (:func:`_quaternions`): scipy's ``Rotation.from_matrix`` (:func:`quaternions_reference`)
    took 0.1-0.2 ms a frame for ten limbs, as long as the rest of the frame's scene."""
    rotations = np.ascontiguousarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    if not len(rotations):
        return np.zeros((0, 4))
    q, orthonormal = _quaternions(rotations)
    if not orthonormal.all():  # scipy orthogonalises these first (or refuses a reflection)
        q[~orthonormal] = quaternions_reference(rotations[~orthonormal])
    return q


def quaternions_reference(rotations: np.ndarray) -> np.ndarray:
    """:func:`quaternions` by scipy (the reference the kernel is tested against)."""
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    if not len(rotations):
        return np.zeros((0, 4))
    q = Rotation.from_matrix(rotations).as_quat()
    return np.where(q[:, 3:] < 0, -q, q)


@njit(cache=True, nogil=True)
def _quaternions(m):
    """Shepperd's method as scipy's ``Rotation.from_matrix`` does it for an orthonormal matrix,
    operation for operation (so the same bits): the largest of the diagonal and the trace picks
    the formula; w >= 0. Also (N,) bool: the matrix is one scipy takes as it is (its test:
    ``R R^T`` within ``isclose(atol=1e-12)`` of the identity, determinant positive)."""
    n = m.shape[0]
    q = np.empty((n, 4))
    orthonormal = np.ones(n, dtype=np.bool_)
    for r in range(n):
        for i in range(3):
            for j in range(3):
                gram = m[r, i, 0] * m[r, j, 0] + m[r, i, 1] * m[r, j, 1] + m[r, i, 2] * m[r, j, 2]
                target = 1.0 if i == j else 0.0
                if not abs(gram - target) <= 1e-12 + 1e-5 * target:
                    orthonormal[r] = False
        det = (m[r, 0, 0] * (m[r, 1, 1] * m[r, 2, 2] - m[r, 1, 2] * m[r, 2, 1])
               - m[r, 0, 1] * (m[r, 1, 0] * m[r, 2, 2] - m[r, 1, 2] * m[r, 2, 0])
               + m[r, 0, 2] * (m[r, 1, 0] * m[r, 2, 1] - m[r, 1, 1] * m[r, 2, 0]))
        if not det > 0:
            orthonormal[r] = False
        trace = m[r, 0, 0] + m[r, 1, 1] + m[r, 2, 2]
        choice, largest = 0, m[r, 0, 0]
        for i in range(1, 3):
            if m[r, i, i] > largest:
                choice, largest = i, m[r, i, i]
        if trace > largest:
            choice = 3
        if choice == 3:
            q[r, 0] = m[r, 2, 1] - m[r, 1, 2]
            q[r, 1] = m[r, 0, 2] - m[r, 2, 0]
            q[r, 2] = m[r, 1, 0] - m[r, 0, 1]
            q[r, 3] = 1.0 + trace
        else:
            i = choice
            j = (i + 1) % 3
            k = (j + 1) % 3
            q[r, i] = 1.0 - trace + 2.0 * m[r, i, i]
            q[r, j] = m[r, j, i] + m[r, i, j]
            q[r, k] = m[r, k, i] + m[r, i, k]
            q[r, 3] = m[r, k, j] - m[r, j, k]
        norm = math.sqrt(q[r, 0] * q[r, 0] + q[r, 1] * q[r, 1] + q[r, 2] * q[r, 2]
                         + q[r, 3] * q[r, 3])
        sign = -1.0 if q[r, 3] / norm < 0 else 1.0
        for c in range(4):
            q[r, c] = sign * (q[r, c] / norm)
    return q, orthonormal


def fair_subsample(kinds: np.ndarray, budget: int) -> np.ndarray:
    """Indices of at most ``budget`` entries, shared fairly between kinds (max-min fairness).

    A rare kind (a few elastic bands, a face relation) keeps all its entries while the
    thousands of free-point correspondences are thinned evenly. Returns sorted indices.
    """
    kinds = np.asarray(kinds)
    n = len(kinds)
    if n <= budget:
        return np.arange(n)
    labels, inverse, counts = np.unique(kinds, return_inverse=True, return_counts=True)
    quota = np.zeros(len(labels), dtype=np.int64)
    left = budget
    for rank, k in enumerate(np.argsort(counts)):
        share = left // (len(labels) - rank)
        quota[k] = min(counts[k], share)
        left -= quota[k]
    keep = []
    for k in range(len(labels)):
        members = np.flatnonzero(inverse == k)
        if quota[k]:
            keep.append(members[np.linspace(0, len(members) - 1, quota[k]).round().astype(np.int64)])
    return np.sort(np.concatenate(keep)) if keep else np.zeros(0, dtype=np.int64)


@lru_cache(maxsize=256)
def limb_mesh(shape: tuple[float, float, float, float, float], segments: int) -> tuple[bytes, int]:
    """A frustum's triangles as a TRIANGLE_LIST's packed points (three per triangle, limb
    frame) and their count; cached, since a limb's shape rarely changes (though the body-size
    estimate changes some limb every few frames): the mesh of ``frustum_mesh`` to the bit
    (its two rings are the end ellipses, (a0 cos t, b0 sin t, 0) and (a1 cos t, b1 sin t,
    length)), its triangles' corners taken from a template per ``segments``."""
    a0, b0, a1, b1, length = shape
    cos, sin, corners = _mesh_template(segments)
    vertices = np.empty((2 * segments + 2, 3))
    vertices[:segments, 0], vertices[:segments, 1], vertices[:segments, 2] = a0 * cos, b0 * sin, 0.0
    vertices[segments:-2, 0], vertices[segments:-2, 1] = a1 * cos, b1 * sin
    vertices[segments:-2, 2] = float(length)
    vertices[-2:] = [[0.0, 0.0, 0.0], [0.0, 0.0, float(length)]]
    return pack_points(vertices[corners]), len(corners)


@lru_cache(maxsize=8)
def _mesh_template(segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """cos t, sin t (segments,) of ``frustum_mesh``'s angles and the vertex index of every
    triangle corner (its triangles, flattened) of a two-ring mesh of ``segments``."""
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    _, triangles = frustum_mesh(1.0, 1.0, 1.0, 1.0, 1.0, segments=segments)
    return np.cos(t), np.sin(t), triangles.reshape(-1)


def _lines(pairs: np.ndarray) -> tuple[bytes, int]:
    return pack_points(pairs), len(pairs)


def scene_markers(
    limb_poses: Mapping[str, Transform],
    limb_quaternions: np.ndarray,
    limb_shapes: Mapping[str, tuple[float, float, float, float, float]],
    lost: Mapping[str, bool],
    joints: Mapping[str, np.ndarray],
    bones: tuple[tuple[str, str], ...],
    correspondences: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    max_lines: int,
    segments: int,
) -> list[Marker]:
    """The markers of one tracked frame, all in ``world``.

    ``limb_quaternions`` (L, 4) x y z w: the rotations of ``limb_poses`` in their order.
    ``limbs`` (id = the limb's index in ``limb_shapes``): the frustum mesh of each limb with a
    pose and a shape, in LOST_COLOR where the tracker lost it; ``skeleton``: a line per bone
    whose two joints are present; ``correspondences`` (``data``/``model`` (M, 3) world metres
    and ``kinds`` (M,)): at most ``max_lines`` segments from data point to model point shared
    fairly between kinds (none where ``max_lines`` is 0).
    """
    markers = []
    ids = {name: i for i, name in enumerate(limb_shapes)}
    for name, rotation in zip(limb_poses, np.asarray(limb_quaternions).tolist()):
        if name not in limb_shapes:
            continue
        points, count = limb_mesh(tuple(float(v) for v in limb_shapes[name]), segments)
        pose = (*np.asarray(limb_poses[name].translation, dtype=np.float64).tolist(), *rotation)
        color = LOST_COLOR if lost.get(name, False) else LIMB_COLOR
        markers.append(Marker(LIMBS_NS, ids[name], TRIANGLE_LIST, points, count, color, pose=pose))
    ends = [(joints[p], joints[c]) for p, c in bones if p in joints and c in joints]
    if ends:
        points, count = _lines(np.array(ends).reshape(-1, 3))
        markers.append(Marker(SKELETON_NS, 0, LINE_LIST, points, count, SKELETON_COLOR,
                              scale=(BONE_WIDTH_M, 0.0, 0.0)))
    if correspondences is not None and len(correspondences[0]) and max_lines > 0:
        data, model, kinds = correspondences
        keep = fair_subsample(kinds, max_lines)
        kept_kinds = np.asarray(kinds)[keep].astype(str)
        for k, kind in enumerate(sorted(KIND_COLORS) + sorted(set(kept_kinds) - set(KIND_COLORS))):
            chosen = keep[kept_kinds == kind]
            if not len(chosen):
                continue
            pairs = np.empty((2 * len(chosen), 3))
            pairs[0::2] = np.asarray(data, dtype=np.float64)[chosen]
            pairs[1::2] = np.asarray(model, dtype=np.float64)[chosen]
            points, count = _lines(pairs)
            markers.append(Marker(f"{CORRESPONDENCES_NS}/{kind}", k, LINE_LIST, points, count,
                                  KIND_COLORS.get(kind, OTHER_KIND_COLOR),
                                  scale=(CORRESPONDENCE_WIDTH_M, 0.0, 0.0)))
    return markers

"""Planes of the room found in the data (the floor among them): RANSAC
(``tracker.geometry.segment_plane``: seeded and single-threaded, so the same session always
gives the same floor).

A plane is ``{p : normal . p = offset}`` with a unit ``normal``; ``height(p) = normal . p -
offset`` is a point's signed distance from it. Planes are found largest first, each on the
points the earlier ones left. The floor is the lowest near-horizontal plane below the camera:
the recording format puts it at z = 0, but a robot's calibration (or another tool's world)
need not, and a tilted head calibration tilts it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.frontends.config import BackgroundConfig
from voodoo_cli.tracker.geometry import segment_plane



@dataclass(frozen=True)
class Plane:
    """A plane in world: unit ``normal`` (3,), ``offset`` metres, ``points`` inliers found."""

    normal: np.ndarray
    offset: float
    points: int

    def height(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed distance, metres, of (N, 3) points from the plane (positive on the normal's side)."""
        return np.asarray(points, dtype=np.float64) @ self.normal - self.offset

    @property
    def as_tuple(self) -> tuple[np.ndarray, float]:
        """(normal (3,), offset): the form ``Measurements.floor`` carries."""
        return self.normal, self.offset


def find_planes(points: np.ndarray, config: BackgroundConfig) -> list[Plane]:
    """Up to ``max_planes`` planes of (N, 3) world points, largest first, each with at least
    ``min_plane_points`` inliers within ``plane_distance_m``; the cloud is thinned evenly to
    ``max_plane_points`` first (RANSAC needs no more)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) > config.max_plane_points:
        points = points[:: int(np.ceil(len(points) / config.max_plane_points))]
    planes = []
    remaining = points
    while len(planes) < config.max_planes and len(remaining) >= max(config.min_plane_points, 3):
        _, inliers = segment_plane(remaining, config.plane_distance_m, config.plane_iterations)
        if len(inliers) < config.min_plane_points:
            break
        inside = np.zeros(len(remaining), dtype=bool)
        inside[np.asarray(inliers, dtype=int)] = True
        planes.append(_least_squares(remaining[inside], len(inliers)))
        remaining = remaining[~inside]
    return planes


def _least_squares(points: np.ndarray, count: int) -> Plane:
    """The plane through (N, 3) inliers that minimises their squared distances (RANSAC's plane
    comes from three of them only)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[2]
    return Plane(normal, float(normal @ centre), count)


def floor_plane(planes: list[Plane], camera_position: np.ndarray, config: BackgroundConfig) -> Plane | None:
    """The lowest plane whose normal lies within ``max_floor_tilt_deg`` of world z and that the
    camera at ``camera_position`` (3,) is above; its normal points up. None if there is none."""
    cos_tilt = np.cos(np.radians(config.max_floor_tilt_deg))
    candidates = []
    for plane in planes:
        up = plane if plane.normal[2] >= 0 else Plane(-plane.normal, -plane.offset, plane.points)
        if up.normal[2] >= cos_tilt and float(up.height(np.asarray(camera_position)[None])[0]) > 0:
            candidates.append(up)
    # lowest: the camera stands highest above it
    return max(candidates, key=lambda p: float(p.height(np.asarray(camera_position)[None])[0]),
               default=None)

"""Where the tracking starts, which the paper leaves open (section VII).

Automatic: in the free 3D points of a frame, remove the floor (z near 0), points above any
person and the far background, join the rest into connected components on a voxel grid, and
take the largest component whose extent fits a standing person. Its height sets the model's
global scale, its place the model's place. The person is assumed to face the robot, that is the
world origin (the free points carry no sensor position); because a depth sensor sees only the
front of the body, the model is set back from the visible surface by the torso's depth.
From the config: a standing model at ``start_position``, facing ``start_yaw``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from voodoo_cli.tracker.config import TrackerConfig


@dataclass(frozen=True)
class PersonEstimate:
    """A standing person: ``position`` (2,) metres on the floor, facing (cos yaw, sin yaw, 0),
    ``height`` metres (top of the head above the floor), ``n_points`` in the cluster."""

    position: np.ndarray
    yaw: float
    height: float
    n_points: int


def largest_person_cluster(points: np.ndarray, config: TrackerConfig) -> np.ndarray | None:
    """(K, 3) points of the largest person-sized connected cluster, or None.

    ``points`` (N, 3) metres in world. Components are 26-connected voxels of ``init_voxel``;
    a component is person-sized when its height (top above the floor) lies within
    [init_min_height, init_max_height] and its horizontal extent within init_max_width.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    keep = (np.all(np.isfinite(p), axis=1) & (p[:, 2] > config.init_floor_height)
            & (p[:, 2] < config.init_max_height)
            & (np.hypot(p[:, 0], p[:, 1]) < config.init_max_range))
    p = p[keep]
    if len(p) < config.init_min_points:
        return None
    cell = np.floor((p - p.min(axis=0)) / config.init_voxel).astype(np.int64)
    grid = np.zeros(cell.max(axis=0) + 1, dtype=bool)
    grid[cell[:, 0], cell[:, 1], cell[:, 2]] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    point_label = labels[cell[:, 0], cell[:, 1], cell[:, 2]]
    counts = np.bincount(point_label, minlength=n + 1)
    index = np.arange(n + 1)
    top = ndimage.maximum(p[:, 2], point_label, index)
    extents = [np.asarray(ndimage.maximum(p[:, k], point_label, index))
               - np.asarray(ndimage.minimum(p[:, k], point_label, index)) for k in (0, 1)]
    width = np.hypot(extents[0], extents[1])
    fits = ((np.asarray(top) >= config.init_min_height) & (width <= config.init_max_width)
            & (counts >= config.init_min_points))
    fits[0] = False  # label 0 is the empty background of the grid
    if not fits.any():
        return None
    best = int(np.argmax(np.where(fits, counts, -1)))
    return p[point_label == best]


def find_person(points: np.ndarray, config: TrackerConfig, body_depth: float) -> PersonEstimate | None:
    """The standing person among the (N, 3) points, or None where there is none.

    ``body_depth`` (metres) is how far behind the visible front surface the body axis lies.
    """
    cluster = largest_person_cluster(points, config)
    if cluster is None:
        return None
    centre = np.median(cluster[:, :2], axis=0)
    toward_robot = -centre / max(float(np.linalg.norm(centre)), 1e-9)
    yaw = float(np.arctan2(toward_robot[1], toward_robot[0]))
    height = float(np.percentile(cluster[:, 2], 99.5))
    return PersonEstimate(centre - body_depth * toward_robot, yaw, height, len(cluster))


def start_from_config(config: TrackerConfig) -> PersonEstimate:
    """The start posture of the config (no scale change)."""
    return PersonEstimate(np.asarray(config.start_position, dtype=np.float64),
                          float(config.start_yaw), float("nan"), 0)

"""Where the tracking starts, which the paper leaves open (section VII).

Automatic: in the free 3D points of a frame, remove the floor (z near 0), points above any
person and the far background, and join the rest into connected components on a voxel grid.
Components whose extent fits a standing person are candidates; for each, a standing model is
placed and scaled from the component (its height sets the global scale) and the candidate of
which the model explains the largest fraction of points wins, if that is at least
``init_min_explained``: a cabinet or a door has the size of a person but not the shape (its
points fill the gaps between the limbs), and being nearer gives it more points, not a better
fit. The person is assumed to face the robot, that is the world origin (free points carry no
sensor position); because a depth sensor sees only the front of the body, the model is set
back from the visible surface by the torso's depth.

Without 3D points (2D input only), from the face ray: a standing model of the model's own
scale facing along the ray back to its camera, with its face point on the ray where the ray
passes the face's standing height. Depth along a ray is not observable in 2D; where that
crossing is ill-conditioned (a ray nearly level with the face) or outside
[``init_ray_min``, ``init_ray_max``] from the camera, the face is put ``init_ray_distance``
along the ray.

From the config: a standing model at ``start_position``, facing ``start_yaw``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.loop import near_model_surface
from voodoo_cli.tracker.measurements import FACE_POINT, LineRelations
from voodoo_cli.tracker.model import BodyModel

#: At most this many of the largest person-sized components are tried.
MAX_CANDIDATES = 5


@dataclass(frozen=True)
class PersonEstimate:
    """A standing person: ``position`` (2,) metres on the floor, facing (cos yaw, sin yaw, 0),
    ``height`` metres (top of the head above the floor, NaN: keep the model's scale),
    ``n_points`` in the cluster, ``explained`` the fraction of them near the placed model."""

    position: np.ndarray
    yaw: float
    height: float
    n_points: int
    explained: float = float("nan")


def person_sized_clusters(points: np.ndarray, config: TrackerConfig) -> list[np.ndarray]:
    """Point sets (K, 3) of the person-sized connected clusters, the largest first.

    ``points`` (N, 3) metres in world. Components are 26-connected voxels of ``init_voxel``;
    a component is person-sized when its top lies within [init_min_height, init_max_height],
    its horizontal extent within init_max_width and it has at least init_min_points points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    keep = (np.all(np.isfinite(p), axis=1) & (p[:, 2] > config.init_floor_height)
            & (p[:, 2] < config.init_max_height)
            & (np.hypot(p[:, 0], p[:, 1]) < config.init_max_range))
    p = p[keep]
    if len(p) < config.init_min_points:
        return []
    cell = np.floor((p - p.min(axis=0)) / config.init_voxel).astype(np.int64)
    grid = np.zeros(cell.max(axis=0) + 1, dtype=bool)
    grid[cell[:, 0], cell[:, 1], cell[:, 2]] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    point_label = labels[cell[:, 0], cell[:, 1], cell[:, 2]]
    counts = np.bincount(point_label, minlength=n + 1)
    index = np.arange(n + 1)
    top = np.asarray(ndimage.maximum(p[:, 2], point_label, index))
    extent = [np.asarray(ndimage.maximum(p[:, k], point_label, index))
              - np.asarray(ndimage.minimum(p[:, k], point_label, index)) for k in (0, 1)]
    fits = ((top >= config.init_min_height) & (np.hypot(*extent) <= config.init_max_width)
            & (counts >= config.init_min_points))
    fits[0] = False  # label 0 is the empty background of the grid
    order = np.argsort(-np.where(fits, counts, -1))[: int(fits.sum())]
    return [p[point_label == label] for label in order]


def place_person(cluster: np.ndarray, model: BodyModel) -> PersonEstimate:
    """A standing person facing the world origin, behind the visible surface ``cluster`` by
    the torso's depth (at the scale the cluster's height gives the model)."""
    height = float(np.percentile(cluster[:, 2], 99.5))
    depth = float(model.a0[0]) * height / model.height()
    centre = np.median(cluster[:, :2], axis=0)
    toward_robot = -centre / max(float(np.linalg.norm(centre)), 1e-9)
    yaw = float(np.arctan2(toward_robot[1], toward_robot[0]))
    return PersonEstimate(centre - depth * toward_robot, yaw, height, len(cluster))


def explained_fraction(cluster: np.ndarray, model: BodyModel, person: PersonEstimate,
                       distance: float) -> float:
    """Fraction of the cluster's points within ``distance`` of the model placed at ``person``."""
    scaled = model.scaled(model.scale * person.height / model.height())
    rot, trans = scaled.standing_poses(person.position, person.yaw)
    local, limb = scaled.surface_samples(0.05)
    surface = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    return float(np.mean(near_model_surface(cluster, surface, distance)))


def find_person(points: np.ndarray, config: TrackerConfig,
                model: BodyModel) -> PersonEstimate | None:
    """The standing person among the (N, 3) points, or None where there is none."""
    best = None
    for cluster in person_sized_clusters(points, config)[:MAX_CANDIDATES]:
        person = place_person(cluster, model)
        explained = explained_fraction(cluster, model, person, config.init_fit_distance)
        if explained >= config.init_min_explained and (best is None or explained > best.explained):
            best = PersonEstimate(person.position, person.yaw, person.height, person.n_points,
                                  explained)
    return best


def start_from_config(config: TrackerConfig) -> PersonEstimate:
    """The start posture of the config (no scale change)."""
    return PersonEstimate(np.asarray(config.start_position, dtype=np.float64),
                          float(config.start_yaw), float("nan"), 0)


def person_from_face_ray(lines: list[LineRelations], config: TrackerConfig,
                         model: BodyModel) -> PersonEstimate | None:
    """A standing person whose face point lies on the heaviest face ray, None without one."""
    best = None
    for relations in lines:
        for i, name in enumerate(relations.model_points):
            if name == FACE_POINT and (best is None or relations.weights[i] > best[2]):
                best = (relations.origins[i], relations.directions[i], relations.weights[i])
    if best is None or FACE_POINT not in model.point_locations:
        return None
    origin, direction, _ = best
    toward_camera = -direction[:2] / max(float(np.linalg.norm(direction[:2])), 1e-9)
    yaw = float(np.arctan2(toward_camera[1], toward_camera[0]))
    rot, trans = model.standing_poses((0.0, 0.0), yaw)
    limb, local = model.point_locations[FACE_POINT][0]
    face = rot[limb] @ local + trans[limb]  # (3,) with the person standing at the origin
    distance = config.init_ray_distance
    if abs(direction[2]) > 1e-6:
        crossing = (face[2] - origin[2]) / direction[2]
        if config.init_ray_min <= crossing <= config.init_ray_max:
            distance = crossing
    on_ray = origin + distance * direction
    return PersonEstimate(on_ray[:2] - face[:2], yaw, float("nan"), 0)

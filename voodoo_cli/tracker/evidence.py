"""How well a placed model explains a frame: the person's points it explains and the model
surface that has data, the two signals that both the start (``initialise``) and the loss check
(``tracker``) rest on.

A depth sensor sees along rays from its origin (the ``viewpoints`` of ``Measurements``). Binned
by direction around that origin, its points form a range image: the nearest range per angular
bin. A surface sample of the model that faces the sensor is then

- *supported* where the range image has data within ``fit_distance`` of the sample's range,
- *contradicted* where the data lies more than ``free_space_margin`` beyond it: the sensor
  saw through the place where the model claims a body, which is free space,
- *occluded* where the data lies in front of it (something, or another limb, hides it),
- *unknown* where the bin has no data (outside the field of view, no return).

Only supported and contradicted samples carry evidence; so a model partly outside the view,
or behind a table, is judged on what the sensor could see of it. A model standing in free space
has no support; a model on a flat wall is supported but explains none of the person's points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from voodoo_cli.tracker.loop import near_model_surface
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import BodyModel


#: A surface sample counts as facing the sensor where its normal is within 60 degrees of the ray.
FACING_COS = 0.5


@dataclass(frozen=True)
class RangeImage:
    """Nearest range per direction bin of a point cloud seen from ``origin`` (3,) world metres.

    Bins of ``bin_rad`` radians in azimuth (about world z) and elevation; ``grid`` (A, E) the
    nearest range in metres per bin (inf: no data), ``offset`` (2,) the bin index of its first
    cell.
    """

    origin: np.ndarray
    bin_rad: float
    offset: np.ndarray
    grid: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray, origin: np.ndarray, bin_rad: float) -> "RangeImage":
        """The range image of (N, 3) world points seen from ``origin``."""
        origin = np.asarray(origin, dtype=np.float64)
        cell, rng = _bins(points, origin, bin_rad)
        if len(rng) == 0:
            return cls(origin, float(bin_rad), np.zeros(2, dtype=np.int64), np.full((1, 1), np.inf))
        offset = cell.min(axis=0)
        cell -= offset
        grid = np.full(cell.max(axis=0) + 1, np.inf)
        np.minimum.at(grid, (cell[:, 0], cell[:, 1]), rng)
        return cls(origin, float(bin_rad), offset, grid)

    def lookup(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(data range (N,), NaN where the bin is empty; the points' own range (N,))."""
        cell, rng = _bins(points, self.origin, self.bin_rad)
        cell -= self.offset
        inside = np.all((cell >= 0) & (cell < self.grid.shape), axis=1)
        data = np.full(len(rng), np.nan)
        data[inside] = self.grid[cell[inside, 0], cell[inside, 1]]
        data[np.isinf(data)] = np.nan
        return data, rng


def _bins(points: np.ndarray, origin: np.ndarray, bin_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) int bin (azimuth, elevation) and (N,) range of the points seen from ``origin``."""
    d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - origin
    rng = np.sqrt(np.einsum("ij,ij->i", d, d))
    azimuth = np.arctan2(d[:, 1], d[:, 0])
    elevation = np.arcsin(np.clip(d[:, 2] / np.maximum(rng, 1e-12), -1.0, 1.0))
    cell = np.floor(np.stack([azimuth, elevation], axis=1) / bin_rad).astype(np.int64)
    return cell, rng


def range_images(measurements: Measurements, bin_rad: float,
                 at_most: int | None = None) -> list[RangeImage]:
    """One range image per depth source whose sensor origin the measurements carry (of at
    most ``at_most`` of each source's points, evenly thinned, where given)."""
    by_source: dict[str, list[np.ndarray]] = {}
    for m in [*measurements.free, *measurements.body]:
        if m.source in measurements.viewpoints and len(m.points):
            points = m.points if at_most is None else thinned(m.points, at_most)
            by_source.setdefault(m.source, []).append(points)
    return [RangeImage.of(np.concatenate(p), measurements.viewpoints[s], bin_rad)
            for s, p in by_source.items()]


def thinned(points: np.ndarray, at_most: int) -> np.ndarray:
    """Every k-th of the (N, 3) points, at most ``at_most`` of them."""
    step = max(1, int(np.ceil(len(points) / at_most)))
    return points[::step]


@dataclass(frozen=True)
class Evidence:
    """``explained``: fraction of the person's points near the model (NaN without points);
    ``supported``, ``contradicted``: counts of sensor-facing model surface samples (see the
    module docstring); ``views``: range images they were looked up in."""

    explained: float
    supported: int
    contradicted: int
    views: int = 0
    #: (L,) the counts per limb (None: not gathered)
    limb_supported: np.ndarray | None = None
    limb_contradicted: np.ndarray | None = None

    def in_free_space(self, max_share: float, min_samples: int) -> np.ndarray:
        """(L,) bool: limbs more than ``max_share`` of whose surface with evidence (at least
        ``min_samples`` samples) is contradicted: the sensor sees through where they are."""
        if self.limb_supported is None:
            return np.zeros(0, dtype=bool)
        total = self.limb_supported + self.limb_contradicted
        return (total >= min_samples) & (self.limb_contradicted > max_share * total)

    @property
    def support(self) -> float:
        """Fraction of the model surface with evidence that has data (0 without evidence)."""
        total = self.supported + self.contradicted
        return self.supported / total if total else 0.0

    def score(self, min_supported: int) -> float:
        """explained x support; 0 where fewer than ``min_supported`` samples have data. Without
        a view (no sensor origin known) the explained fraction alone, without points the
        support alone."""
        explained = 1.0 if np.isnan(self.explained) else self.explained
        if self.views == 0:
            return explained
        if self.supported < min_supported:
            return 0.0
        return explained * self.support


@lru_cache(maxsize=8)
def surface_with_normals(model: BodyModel, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface samples (local (S, 3), limb (S,)) and their outward unit normals (S, 3), local.

    Side samples take the normal of the elliptic cylinder through them (the taper is small),
    samples inside an end ellipse the cap's normal. Cached per model (models are not mutated).
    """
    local, limb = model.surface_samples(spacing)
    s = local[:, 2] / model.length[limb]
    a = model.a0[limb] + s * (model.a1[limb] - model.a0[limb])
    b = model.b0[limb] + s * (model.b1[limb] - model.b0[limb])
    ellipse = (local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2
    normal = np.stack([local[:, 0] / a**2, local[:, 1] / b**2, np.zeros(len(local))], axis=1)
    cap = ellipse < 1.0 - 1e-9
    normal[cap] = [0.0, 0.0, 0.0]
    normal[cap, 2] = np.where(s[cap] > 0.5, 1.0, -1.0)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return local, limb, normal


def gather_evidence(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                    person: np.ndarray | None, views: list[RangeImage], spacing: float,
                    fit_distance: float, free_space_margin: float,
                    nearby: np.ndarray | None = None) -> Evidence:
    """The evidence for the model at poses ``rot`` (L, 3, 3), ``trans`` (L, 3).

    ``person`` (K, 3) the points the model should explain. ``nearby`` (N, 3) free points add
    those within ``fit_distance`` of the model's bounding box and not behind the model (seen
    past its surface by more than ``free_space_margin``), which is where the person's points
    are if the model sits on the person: a person who stood still is part of the background,
    so the body points alone may hold only the limbs that moved. Neither: not measured.
    ``views`` the range images of the frame's depth sensors.
    """
    local, limb, normal = surface_with_normals(model, spacing)
    world = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    world_normal = np.einsum("mij,mj->mi", rot[limb], normal)
    if nearby is not None:
        around = _around(world, world_normal, nearby, views, fit_distance, free_space_margin)
        person = around if person is None else np.concatenate([person, around])
    if person is not None and len(person):
        explained = float(np.mean(near_model_surface(person, world, fit_distance)))
    else:
        explained = float("nan")
    n_limbs = len(model.names)
    limb_supported = np.zeros(n_limbs, dtype=np.int64)
    limb_contradicted = np.zeros(n_limbs, dtype=np.int64)
    for view in views:
        to_view = view.origin - world
        # only samples facing the sensor squarely: at grazing angles (a limb's silhouette) a
        # centimetre of pose error decides whether the ray hits the limb or the wall behind
        facing = (np.einsum("mi,mi->m", world_normal, to_view)
                  > FACING_COS * np.linalg.norm(to_view, axis=1))
        data, own = view.lookup(world[facing])
        with np.errstate(invalid="ignore"):
            limb_supported += np.bincount(limb[facing][np.abs(data - own) <= fit_distance], minlength=n_limbs)
            limb_contradicted += np.bincount(limb[facing][data > own + free_space_margin], minlength=n_limbs)
    return Evidence(explained, int(limb_supported.sum()), int(limb_contradicted.sum()), len(views),
                    limb_supported, limb_contradicted)


def _around(world: np.ndarray, world_normal: np.ndarray, points: np.ndarray,
            views: list[RangeImage], fit_distance: float, free_space_margin: float) -> np.ndarray:
    """The (N, 3) points in the model's box, less those the sensor saw behind the model."""
    lo, hi = world.min(axis=0) - fit_distance, world.max(axis=0) + fit_distance
    p = points[np.all((points >= lo) & (points <= hi), axis=1)]
    for view in views:
        front = np.einsum("mi,mi->m", world_normal, view.origin - world) > 0
        # the model's own range image, coarser than its sample spacing so it has no holes
        silhouette = RangeImage.of(world[front], view.origin, 3 * view.bin_rad)
        model_range, own = silhouette.lookup(p)
        with np.errstate(invalid="ignore"):
            p = p[~(own > model_range + free_space_margin)]
    return p

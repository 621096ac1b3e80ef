"""How well a placed model explains a frame: the person's points it explains and the model
surface that has data, the two signals that both the start (``initialise``) and the loss check
(``tracker``) rest on.

A depth sensor sees along rays from its origin (the ``viewpoints`` of ``Measurements``). Binned
by direction around that origin, its points form a range image: the nearest range per angular
bin. A surface sample of the model that faces the sensor is then

- *supported* where the range image has data within ``fit_distance`` of the sample's range,
- *contradicted* where the data lies more than ``free_space_margin`` beyond it: the sensor
  saw through the place where the model claims a body, which is free space,

both widened by each sensor's error model (``ErrorModel``): a point of weight ``w`` (the
front-ends weigh points by the inverse variance of their depth, a ToF point at its reference
range weighing 1) has a depth error ``point_sigma_m / sqrt(w)``, and ``evidence_sigmas`` of it
add to both (in quadrature: the model's shape and the sensor's noise are independent). Stereo
depth at 4.5 m is decimetres off; held to the ToF's few centimetres it would contradict a
model on the person and explain none of it. The explained fraction weighs each point by its
weight, so a cloud of noisy points does not outvote the accurate ones.
- *occluded* where the data lies in front of it (something, or another limb, hides it),
- *unknown* where the bin has no data (outside the field of view, no return).

Only supported and contradicted samples carry evidence; so a model partly outside the view,
or behind a table, is judged on what the sensor could see of it. A model standing in free space
has no support; a model on a flat wall is supported but explains none of the person's points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy import ndimage

from voodoo_cli.tracker import kernels
from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import BodyModel


#: A surface sample counts as facing the sensor where its normal is within 60 degrees of the ray.
FACING_COS = 0.5


@dataclass(frozen=True)
class ErrorModel:
    """How near data must be to a model sample (module docstring): ``fit_distance`` and
    ``free_space_margin`` metres for exact data, widened by ``sigmas`` times the depth error of
    a point of weight ``w``, ``unit_sigma / sqrt(w)`` metres."""

    fit_distance: float
    free_space_margin: float
    unit_sigma: float = 0.0
    sigmas: float = 0.0

    @classmethod
    def of(cls, config: TrackerConfig) -> "ErrorModel":
        return cls(config.init_fit_distance, config.free_space_margin, config.point_sigma_m,
                   config.evidence_sigmas)

    def sigma(self, weights: np.ndarray) -> np.ndarray:
        """Depth errors (1 sigma, metres) of points of ``weights`` (any shape)."""
        w = np.asarray(weights, dtype=np.float64)
        return self.unit_sigma / np.sqrt(np.maximum(w, 1e-12))

    def fit(self, sigma) -> np.ndarray:
        """The fit distance for data of depth error ``sigma`` (any shape), metres."""
        return np.sqrt(self.fit_distance ** 2 + (self.sigmas * np.asarray(sigma)) ** 2)

    def margin(self, sigma) -> np.ndarray:
        """The free-space margin for data of depth error ``sigma`` (any shape), metres."""
        return np.sqrt(self.free_space_margin ** 2 + (self.sigmas * np.asarray(sigma)) ** 2)


@dataclass(frozen=True)
class RangeImage:
    """Nearest range per direction bin of a point cloud seen from ``origin`` (3,) world metres.

    Bins of ``bin_rad`` radians in azimuth (about world z) and elevation; ``grid`` (A, E) the
    nearest range in metres per bin (inf: no data), ``offset`` (2,) the bin index of its first
    cell; ``sigma`` (A, E) the mean depth error of the bin's points, metres (None: exact).
    """

    origin: np.ndarray
    bin_rad: float
    offset: np.ndarray
    grid: np.ndarray
    sigma: np.ndarray | None = None

    @classmethod
    def of(cls, points: np.ndarray, origin: np.ndarray, bin_rad: float,
           sigma: np.ndarray | None = None) -> "RangeImage":
        """The range image of (N, 3) world points seen from ``origin``, their depth errors
        ``sigma`` (N,) metres where given."""
        origin = np.asarray(origin, dtype=np.float64)
        cell, rng = _bins(points, origin, bin_rad)
        if len(rng) == 0:
            return cls(origin, float(bin_rad), np.zeros(2, dtype=np.int64), np.full((1, 1), np.inf))
        with_sigma = sigma is not None
        offset, grid, mean_sigma = kernels.range_grid(
            cell, rng, np.ascontiguousarray(sigma if with_sigma else np.zeros(0), dtype=np.float64),
            with_sigma)
        return cls(origin, float(bin_rad), offset, grid, mean_sigma if with_sigma else None)

    @cached_property
    def column_span(self) -> tuple[np.ndarray, np.ndarray]:
        """(top (A,), bottom (A,)) the highest and lowest elevation bin with data in each
        azimuth column of ``grid``, or of its neighbours where that is wider (-1 and E: a
        column without data, nor its neighbours). Once per image (``limb_in_view``)."""
        has = np.isfinite(self.grid)
        rows = np.arange(has.shape[1])
        top = np.where(has, rows[None, :], -1).max(axis=1)
        bottom = np.where(has, rows[None, :], has.shape[1]).min(axis=1)
        # a column without data takes its neighbours' span
        return ndimage.maximum_filter1d(top, 3), ndimage.minimum_filter1d(bottom, 3)

    def lookup(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(data range (N,), NaN where the bin is empty; the points' own range (N,))."""
        data, rng, _ = self.lookup_with_sigma(points)
        return data, rng

    def bins(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) int bin (azimuth, elevation) of the (N, 3) world points in this image's
        binning (``grid``'s index plus ``offset``) and their (N,) range from ``origin``."""
        return _bins(points, self.origin, self.bin_rad)

    def lookup_with_sigma(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As ``lookup``, and the data's depth error (N,) metres (0 where exact or empty)."""
        cell, rng = self.bins(points)
        with_sigma = self.sigma is not None
        data, sigma = kernels.range_lookup(cell, self.offset, self.grid,
                                           self.sigma if with_sigma else _NO_SIGMA, with_sigma)
        return data, rng, sigma


_NO_SIGMA = np.zeros((1, 1))


def range_grid_reference(cell: np.ndarray, rng: np.ndarray, sigma: np.ndarray | None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``kernels.range_grid`` in numpy (the reference the tests hold it to): of (N, 2) bins
    (N > 0) and (N,) ranges, the first bin (2,), the nearest range per bin (A, E) (inf: empty)
    and the mean of the (N,) ``sigma`` per bin (None without)."""
    offset = cell.min(axis=0)
    cell = cell - offset
    shape = cell.max(axis=0) + 1
    grid = np.full(shape, np.inf)
    np.minimum.at(grid, (cell[:, 0], cell[:, 1]), rng)
    mean_sigma = None
    if sigma is not None:
        flat = cell[:, 0] * shape[1] + cell[:, 1]
        size = int(shape[0] * shape[1])
        total = np.bincount(flat, weights=np.asarray(sigma, dtype=np.float64), minlength=size)
        count = np.bincount(flat, minlength=size)
        mean_sigma = (total / np.maximum(count, 1)).reshape(shape)
    return offset, grid, mean_sigma


def range_lookup_reference(image: RangeImage, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``kernels.range_lookup`` in numpy: the image's range (N,) of each of the (N, 2) bins
    (NaN outside it or where empty) and its mean depth error (N,) (0 there or exact)."""
    cell = cell - image.offset
    inside = np.all((cell >= 0) & (cell < image.grid.shape), axis=1)
    data = np.full(len(cell), np.nan)
    data[inside] = image.grid[cell[inside, 0], cell[inside, 1]]
    data[np.isinf(data)] = np.nan
    sigma = np.zeros(len(cell))
    if image.sigma is not None:
        sigma[inside] = image.sigma[cell[inside, 0], cell[inside, 1]]
    return data, sigma


def _bins(points: np.ndarray, origin: np.ndarray, bin_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) int bin (azimuth, elevation) and (N,) range of the points seen from ``origin``:
    :func:`bins_reference`'s numbers, its arithmetic compiled (``kernels.bin_offsets``,
    ``kernels.bin_cells``) and its trigonometry numpy's on arrays of the same layout, so
    that every point falls in the same bin."""
    d, rng, sine = kernels.bin_offsets(np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3),
                                       np.ascontiguousarray(origin, dtype=np.float64))
    return kernels.bin_cells(np.arctan2(d[:, 1], d[:, 0]), np.arcsin(sine), float(bin_rad)), rng


def bins_reference(points: np.ndarray, origin: np.ndarray, bin_rad: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_bins` in numpy (the reference the tests hold it to)."""
    d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - origin
    rng = np.sqrt(np.einsum("ij,ij->i", d, d))
    azimuth = np.arctan2(d[:, 1], d[:, 0])
    elevation = np.arcsin(np.clip(d[:, 2] / np.maximum(rng, 1e-12), -1.0, 1.0))
    cell = np.floor(np.stack([azimuth, elevation], axis=1) / bin_rad).astype(np.int64)
    return cell, rng


def range_images(measurements: Measurements, bin_rad: float, at_most: int | None = None,
                 errors: ErrorModel | None = None) -> list[RangeImage]:
    """One range image per depth source whose sensor origin the measurements carry (of at
    most ``at_most`` of each source's points, evenly thinned, where given), with the points'
    depth errors by ``errors`` where given."""
    by_source: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for m in [*measurements.free, *measurements.body]:
        if m.source in measurements.viewpoints and len(m.points):
            points, weights = ((m.points, m.weights) if at_most is None
                               else (thinned(m.points, at_most), thinned(m.weights, at_most)))
            by_source.setdefault(m.source, []).append((points, weights))
    return [RangeImage.of(np.concatenate([p for p, _ in parts]), measurements.viewpoints[s],
                          bin_rad, None if errors is None
                          else errors.sigma(np.concatenate([w for _, w in parts])))
            for s, parts in by_source.items()]


def within_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) bool: the (N, 3) points with ``lo <= p <= hi`` in every coordinate (NaN: outside);
    ``np.all((points >= lo) & (points <= hi), axis=1)``'s answer a coordinate at a time,
    since numpy reduces a length-3 trailing axis slowly (5x, 20 000 points)."""
    return ((points[:, 0] >= lo[0]) & (points[:, 0] <= hi[0]) & (points[:, 1] >= lo[1])
            & (points[:, 1] <= hi[1]) & (points[:, 2] >= lo[2]) & (points[:, 2] <= hi[2]))


def thinned(points: np.ndarray, at_most: int) -> np.ndarray:
    """Every k-th of the (N, ...) points (or their (N,) weights), at most ``at_most`` of them."""
    step = max(1, int(np.ceil(len(points) / at_most)))
    return points[::step]


@dataclass(frozen=True)
class Evidence:
    """``explained``: fraction of the person's points near the model (NaN without points);
    ``supported``, ``contradicted``: counts of sensor-facing model surface samples (see the
    module docstring), each sample counting (fit_distance / its tolerance)^2, 1 for exact
    data; ``views``: range images they were looked up in."""

    explained: float
    supported: float
    contradicted: float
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
                    errors: ErrorModel, nearby: np.ndarray | None = None,
                    person_weights: np.ndarray | None = None,
                    nearby_weights: np.ndarray | None = None) -> Evidence:
    """The evidence for the model at poses ``rot`` (L, 3, 3), ``trans`` (L, 3).

    ``person`` (K, 3) the points the model should explain, of ``person_weights`` (K,) (None:
    all 1). ``nearby`` (N, 3) free points (of ``nearby_weights``) add those within
    ``fit_distance`` of the model's bounding box and not behind the model (seen past its
    surface by more than the free-space margin), which is where the person's points are if the
    model sits on the person: a person who stood still is part of the background, so the body
    points alone may hold only the limbs that moved. Neither: not measured. ``views`` the range
    images of the frame's depth sensors.
    """
    world, world_normal, limb = _posed_surface(model, rot, trans, spacing)
    if person is not None and person_weights is None:
        person_weights = np.ones(len(person))
    if nearby is not None:
        if nearby_weights is None:
            nearby_weights = np.ones(len(nearby))
        around, around_weights = _around(world, world_normal, nearby, nearby_weights, views,
                                         errors)
        if person is None:
            person, person_weights = around, around_weights
        else:
            person = np.concatenate([person, around])
            person_weights = np.concatenate([person_weights, around_weights])
    explained = float("nan")
    if person is not None and len(person) and float(np.sum(person_weights)) > 0.0:
        # loop.near_model_surface (Open3D's KD-tree) with a radius per point, compiled
        near = kernels.near_surface_within(
            np.ascontiguousarray(person, dtype=np.float64), world,
            np.ascontiguousarray(errors.fit(errors.sigma(person_weights)), dtype=np.float64))
        explained = float(np.sum(person_weights * near) / np.sum(person_weights))
    supported, contradicted, limb_supported, limb_contradicted = _surface_support(
        world, world_normal, limb, len(model.names), views, errors)
    return Evidence(explained, supported, contradicted, len(views), limb_supported, limb_contradicted)


def limb_free_space(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                    views: list[RangeImage], spacing: float,
                    errors: ErrorModel) -> tuple[np.ndarray, np.ndarray]:
    """(supported (L,), contradicted (L,)) sensor-facing surface samples per limb at poses
    ``rot`` (L, 3, 3), ``trans`` (L, 3) (module docstring)."""
    world, world_normal, limb = _posed_surface(model, rot, trans, spacing)
    _, _, supported, contradicted = _surface_support(world, world_normal, limb, len(model.names),
                                                     views, errors)
    return supported, contradicted


def _posed_surface(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                   spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model's surface samples at poses ``rot``, ``trans``: world points (S, 3), world
    unit normals (S, 3) and the limb of each (S,); :func:`posed_surface_reference`'s numbers,
    compiled (``kernels.posed_samples``)."""
    local, limb, normal = surface_with_normals(model, spacing)
    world, world_normal = kernels.posed_samples(np.ascontiguousarray(rot, dtype=np.float64),
                                                np.ascontiguousarray(trans, dtype=np.float64),
                                                limb, local, normal)
    return world, world_normal, limb


def posed_surface_reference(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                            spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_posed_surface` in numpy (the reference the tests hold it to)."""
    local, limb, normal = surface_with_normals(model, spacing)
    world = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    world_normal = np.einsum("mij,mj->mi", rot[limb], normal)
    return world, world_normal, limb


def posed_surface(model: BodyModel, rot: np.ndarray, trans: np.ndarray, spacing: float) -> np.ndarray:
    """(S, 3) world points of the model's surface samples (``BodyModel.surface_samples``) at
    poses ``rot`` (L, 3, 3), ``trans`` (L, 3)."""
    return _posed_surface(model, rot, trans, spacing)[0]


def _facing(world: np.ndarray, world_normal: np.ndarray, origin: np.ndarray,
            cos: float) -> np.ndarray:
    """(S,) bool: the posed samples (S, 3) whose normals (S, 3) are within ``arccos(cos)`` of
    the ray to the sensor at ``origin`` (3,) (``kernels.facing_samples``: the numbers of
    :func:`facing_reference`)."""
    return kernels.facing_samples(world, world_normal, np.ascontiguousarray(origin, dtype=np.float64),
                                  float(cos))


def facing_reference(world: np.ndarray, world_normal: np.ndarray, origin: np.ndarray,
                     cos: float) -> np.ndarray:
    """:func:`_facing` in numpy (the reference the tests hold it to)."""
    to_view = origin - world
    return np.einsum("mi,mi->m", world_normal, to_view) > cos * np.linalg.norm(to_view, axis=1)


def _surface_support(world: np.ndarray, world_normal: np.ndarray, limb: np.ndarray, n_limbs: int,
                     views: list[RangeImage], errors: ErrorModel
                     ) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Supported and contradicted sensor-facing samples (module docstring) of the posed surface
    in ``views``: the totals, each sample counting (fit_distance / its tolerance)^2, and the
    plain counts per limb (L,)."""
    supported = contradicted = 0.0
    limb_supported = np.zeros(n_limbs, dtype=np.int64)
    limb_contradicted = np.zeros(n_limbs, dtype=np.int64)
    for view in views:
        # only samples facing the sensor squarely: at grazing angles (a limb's silhouette) a
        # centimetre of pose error decides whether the ray hits the limb or the wall behind
        facing = _facing(world, world_normal, view.origin, FACING_COS)
        data, own, sigma = view.lookup_with_sigma(world[facing])
        tolerance = errors.fit(sigma)
        # a sample judged by noisy data tells less: it counts as the share of its tolerance
        # that is the model's own (1 for exact data), so noise alone never adds up to support
        worth = (errors.fit_distance / tolerance) ** 2
        with np.errstate(invalid="ignore"):
            fits = np.abs(data - own) <= tolerance
            seen_through = data > own + errors.margin(sigma)
        supported += float(np.sum(worth * fits))
        contradicted += float(np.sum(worth * seen_through))
        limb_supported += np.bincount(limb[facing][fits], minlength=n_limbs)
        limb_contradicted += np.bincount(limb[facing][seen_through], minlength=n_limbs)
    return supported, contradicted, limb_supported, limb_contradicted


def _around(world: np.ndarray, world_normal: np.ndarray, points: np.ndarray, weights: np.ndarray,
            views: list[RangeImage], errors: ErrorModel) -> tuple[np.ndarray, np.ndarray]:
    """The (N, 3) points (and their (N,) weights) in the model's box, less those the sensor
    saw behind the model."""
    lo, hi = world.min(axis=0) - errors.fit_distance, world.max(axis=0) + errors.fit_distance
    inside = within_box(points, lo, hi)
    p, w = points[inside], weights[inside]
    for view in views:
        front = _facing(world, world_normal, view.origin, 0.0)
        # the model's own range image, coarser than its sample spacing so it has no holes
        silhouette = RangeImage.of(world[front], view.origin, 3 * view.bin_rad)
        model_range, own = silhouette.lookup(p)
        with np.errstate(invalid="ignore"):
            behind = own > model_range + errors.margin(errors.sigma(w))
        p, w = p[~behind], w[~behind]
    return p, w


def limb_in_view(model: BodyModel, rot: np.ndarray, trans: np.ndarray, views: list[RangeImage],
                 spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(inside (L,), above or below (L,), facing (L,)) per limb: its surface samples at poses
    ``rot``, ``trans`` facing some sensor, those of them inside that sensor's field of view,
    and those within its width but above or below it (in no view); taken as the span of elevations with data in each azimuth
    column of its range image (and its neighbours), one bin beyond. A thinned cloud leaves
    empty bins between its points; the top and bottom of each column are where the view ends
    (a wall or the floor fills the view behind a person). A limb with none is outside every
    sensor's field of view: no evidence either way. The bins' marks and the counts per limb
    are compiled (``kernels.view_marks``, ``kernels.limb_marks``): the numbers of
    :func:`limb_in_view_reference`."""
    world, world_normal, limb = _posed_surface(model, rot, trans, spacing)
    seen = np.zeros(len(world), dtype=bool)
    beyond = np.zeros(len(world), dtype=bool)
    faces = np.zeros(len(world), dtype=bool)
    for view in views:
        facing = _facing(world, world_normal, view.origin, FACING_COS)
        faces |= facing
        top, bottom = view.column_span
        cell, _ = _bins(world[facing], view.origin, view.bin_rad)
        kernels.view_marks(cell, view.offset, top, bottom, np.flatnonzero(facing), seen, beyond)
    return kernels.limb_marks(limb, seen, beyond, faces, len(model.names))


def limb_in_view_reference(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                           views: list[RangeImage], spacing: float
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`limb_in_view` in numpy (the reference the tests hold it to)."""
    world, world_normal, limb = posed_surface_reference(model, rot, trans, spacing)
    seen = np.zeros(len(world), dtype=bool)
    beyond = np.zeros(len(world), dtype=bool)
    faces = np.zeros(len(world), dtype=bool)
    for view in views:
        facing = facing_reference(world, world_normal, view.origin, FACING_COS)
        faces |= facing
        top, bottom = view.column_span
        cell, _ = bins_reference(world[facing], view.origin, view.bin_rad)
        cell -= view.offset
        columns = view.grid.shape[0]
        column = np.clip(cell[:, 0], 0, columns - 1)
        across = (cell[:, 0] >= -1) & (cell[:, 0] <= columns)
        inside = across & (cell[:, 1] >= bottom[column] - 1) & (cell[:, 1] <= top[column] + 1)
        index = np.nonzero(facing)[0]
        seen[index[inside]] = True
        beyond[index[across & ~inside]] = True
    beyond &= ~seen
    n = len(model.names)
    return tuple(np.bincount(limb[m], minlength=n) for m in (seen, beyond, faces))

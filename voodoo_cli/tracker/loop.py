"""The fusion ICP loop of section IV-B, steps 1 to 7, on all limbs at once.

One frame: the (predicted) limb poses of the last frame are the start; the free points are
prefiltered by the whole-body bounding box and the floor height (step 1) and, optionally, by a
KD-tree search against points sampled on the model surface; then, until one iteration's fit
improves the quality measure of section III-B (the weighted mean squared distance of its
correspondences) by less than ``epsilon``, or ``max_iterations`` are done:

1. whole-body bounding box (enlarged) on the free points that survived the frame's prefilter;
   body points join here;
2. assignment to limbs by their bounding boxes (enlarged) with an overlap policy; limb points
   join here;
3. downsampling per limb (factor, minimum and maximum points);
4. closest points on the assigned limb's surface, kept within ``max_distance`` and short of
   the limb's data end (``data_ends``: the lower leg's below the ankle is the foot's); 3D
   point-to-point relations join here;
5. 2D point-to-line relations: the closest point on each ray to its model point;
6. elastic bands (``joints.Bands``) as artificial correspondences;
7. Horn's weighted closed form per limb (``geometry.horn_batch``), applied to all limbs.

Model points are kept in their limb's own frame, so the least-squares solution of step 7 is the
limb's new world <- limb pose directly. A weak prior (``prior_weight`` on six points spread over
each limb, held at the limb's current place) keeps a limb still in the directions its
correspondences leave open (a lower arm held only by its collinear hinge bands, a limb without
data); it is not a measurement and is not reported among the correspondences.

The first whole-body filter runs on the full cloud once per frame; later iterations re-run it on
its survivors only, since within one frame the model moves much less than the enlargement.

``tracker.kernels`` chooses how: ``numba`` (default) does steps 1-4 of an iteration in one call
of a compiled kernel and steps 5-7 in another (``kernels``); ``numpy`` runs the functions of
this module and ``geometry`` step by step, the reference the kernels are tested against.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import open3d.core as o3c

from voodoo_cli.errors import VoodooError
from voodoo_cli.tracker import geometry, kernels
from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import BodyModel

#: Correspondence kinds, in the order of their codes in ``Correspondences.kind``.
KINDS = ("free", "body", "limb", "point", "line", "band")
FREE, BODY, LIMB, POINT, LINE, BAND = range(len(KINDS))
OVERLAP_POLICIES = ("shared", "exclusive", "adjacent")  # codes of kernels.SHARED ...
KERNELS = ("numba", "numpy")


@dataclass(frozen=True)
class FrameInput:
    """One frame's measurements as flat arrays, model point names resolved to limbs.

    free/body: points (N, 3) world metres and weights (N,). limb: points, weights and limb
    index (N,). Relations (point-to-point) and rays (point-to-line) hold one row per (entry,
    limb carrying the named point): ``*_local`` (N, 3) is the model point in that limb's frame.
    """

    free_points: np.ndarray
    free_weights: np.ndarray
    body_points: np.ndarray
    body_weights: np.ndarray
    limb_points: np.ndarray
    limb_weights: np.ndarray
    limb_limb: np.ndarray
    relation_points: np.ndarray
    relation_weights: np.ndarray
    relation_limb: np.ndarray
    relation_local: np.ndarray
    ray_origins: np.ndarray
    ray_directions: np.ndarray
    ray_weights: np.ndarray
    ray_limb: np.ndarray
    ray_local: np.ndarray
    floor: tuple[np.ndarray, float] | None = None  #: ``Measurements.floor``

    @classmethod
    def gather(cls, measurements: Measurements, model: BodyModel) -> "FrameInput":
        """Concatenate all sources of each kind; entries naming a limb or model point that the
        model does not have (a limb removed between frames) are left out."""
        def stack(items, attr, width=3):
            arrays = [getattr(m, attr) for m in items]
            return np.concatenate(arrays) if arrays else np.zeros((0, width) if width else 0)

        limb_names = [name for m in measurements.limb for name in [m.limb] * len(m.points)]
        limb_idx = np.array([model.index.get(n, -1) for n in limb_names], dtype=int)
        known = limb_idx >= 0

        def expand(items):
            names = [n for m in items for n in m.model_points]
            rows, limbs, local = [], [], []
            for i, n in enumerate(names):
                for limb, p in model.point_locations.get(n, ()):
                    rows.append(i)
                    limbs.append(limb)
                    local.append(p)
            return (np.array(rows, dtype=int), np.array(limbs, dtype=int),
                    np.array(local, dtype=np.float64).reshape(-1, 3))

        rel_rows, rel_limb, rel_local = expand(measurements.point_relations)
        ray_rows, ray_limb, ray_local = expand(measurements.line_relations)
        return cls(
            free_points=stack(measurements.free, "points"),
            free_weights=stack(measurements.free, "weights", 0),
            body_points=stack(measurements.body, "points"),
            body_weights=stack(measurements.body, "weights", 0),
            limb_points=stack(measurements.limb, "points")[known],
            limb_weights=stack(measurements.limb, "weights", 0)[known],
            limb_limb=limb_idx[known],
            relation_points=stack(measurements.point_relations, "points")[rel_rows],
            relation_weights=stack(measurements.point_relations, "weights", 0)[rel_rows],
            relation_limb=rel_limb,
            relation_local=rel_local,
            ray_origins=stack(measurements.line_relations, "origins")[ray_rows],
            ray_directions=stack(measurements.line_relations, "directions")[ray_rows],
            ray_weights=stack(measurements.line_relations, "weights", 0)[ray_rows],
            ray_limb=ray_limb,
            ray_local=ray_local,
            floor=measurements.floor,
        )


@dataclass
class Correspondences:
    """Point pairs of one iteration: ``data`` (M, 3) and ``model`` (M, 3) in world, ``limb``
    (M,) index, ``kind`` (M,) code into ``KINDS``, ``weight`` (M,)."""

    data: np.ndarray
    model: np.ndarray
    limb: np.ndarray
    kind: np.ndarray
    weight: np.ndarray


@dataclass
class LoopResult:
    """Limb poses after the frame's fit and how it went.

    ``rotation`` (L, 3, 3), ``translation`` (L, 3) world <- limb; ``n_points`` (L,) data
    correspondences per limb in the last iteration (bands excluded), ``data_weight`` (L,) their
    summed weights; ``residual`` (L,) their weighted RMS distance in metres after the last
    update (NaN without data);
    ``seconds`` time per stage summed over iterations.
    """

    rotation: np.ndarray
    translation: np.ndarray
    iterations: int
    converged: bool
    n_points: np.ndarray
    data_weight: np.ndarray
    residual: np.ndarray
    correspondences: Correspondences
    seconds: dict[str, float] = field(default_factory=dict)


def check_config(config: TrackerConfig) -> None:
    """Raise VoodooError for settings the loop cannot use."""
    if config.overlap not in OVERLAP_POLICIES:
        raise VoodooError(f"tracker.overlap must be one of {', '.join(OVERLAP_POLICIES)}, "
                          f"not {config.overlap!r}")
    if config.kernels not in KERNELS:
        raise VoodooError(f"tracker.kernels must be one of {', '.join(KERNELS)}, "
                          f"not {config.kernels!r}")
    if not 0 < config.sampling_factor <= 1:
        raise VoodooError("tracker.sampling_factor must be in (0, 1]")
    if config.min_points_per_limb > config.max_points_per_limb:
        raise VoodooError("tracker.min_points_per_limb must not exceed max_points_per_limb")
    if config.max_iterations < 1:
        raise VoodooError("tracker.max_iterations must be at least 1")


# --- step 1 ---------------------------------------------------------------------------------
def body_box(model: BodyModel, rot: np.ndarray, trans: np.ndarray, margin: float):
    """World-axis bounding box (lo (3,), hi (3,)) of all limbs' boxes, enlarged by ``margin``."""
    corners = model.box_corners_world(rot, trans, 0.0).reshape(-1, 3)
    return corners.min(axis=0) - margin, corners.max(axis=0) + margin


def in_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) bool: which of the (N, 3) points lie within the axis-aligned box."""
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    # one coordinate at a time: numpy reduces a length-3 trailing axis slowly
    return ((np.abs(points[:, 0] - centre[0]) <= half[0])
            & (np.abs(points[:, 1] - centre[1]) <= half[1])
            & (np.abs(points[:, 2] - centre[2]) <= half[2]))


def near_model_surface(points: np.ndarray, surface: np.ndarray, radius: float) -> np.ndarray:
    """(N,) bool: points within ``radius`` metres of any of the (S, 3) surface samples.

    Open3D's KD-tree nearest-neighbour search answers this for all points at once; the index
    is built on the few model samples and the cloud is the query (its nearest-neighbour search
    is several times faster here than the hybrid radius search).
    """
    if len(points) == 0 or len(surface) == 0:
        return np.zeros(len(points), dtype=bool)
    nns = o3c.nns.NearestNeighborSearch(o3c.Tensor.from_numpy(np.ascontiguousarray(surface)))
    nns.knn_index()
    _, squared = nns.knn_search(o3c.Tensor.from_numpy(np.ascontiguousarray(points)), 1)
    return squared.numpy()[:, 0] <= radius * radius


# --- step 2 ---------------------------------------------------------------------------------
def to_limb_frames(points: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """(3, L, N): the (N, 3) world points in every limb's frame, one coordinate per block.

    One matrix product for all limbs, R^T (p - t) = R^T p - R^T t with the L transposed
    rotations stacked into one (3L, 3) matrix; the (coordinate, limb, point) layout keeps each
    coordinate contiguous for the box tests of step 2.
    """
    n_limbs = len(rot)
    stacked = rot.transpose(2, 0, 1).reshape(3 * n_limbs, 3)  # row (k, l) = column k of R_l
    offset = np.einsum("lik,li->kl", rot, trans).reshape(-1, 1)
    return (stacked @ points.T - offset).reshape(3, n_limbs, len(points))


def approximate_surface_distance(local: np.ndarray, model: BodyModel) -> np.ndarray:
    """(L, N) distance of each point to each limb's axis segment minus the limb's mean radius
    at that height: negative inside, roughly the distance to the surface outside."""
    x, y, z = local
    length = model.length[:, None]
    zc = np.clip(z, 0.0, length)
    r0 = (0.5 * (model.a0 + model.b0))[:, None]
    r1 = (0.5 * (model.a1 + model.b1))[:, None]
    radius = zc * ((r1 - r0) / length)
    radius += r0
    dz = z - zc
    d = x * x
    d += y * y
    d += dz * dz
    np.sqrt(d, out=d)
    d -= radius
    return d


def assign_to_limbs(local: np.ndarray, model: BodyModel, margin: float, policy: str):
    """Step 2: which points go to which limbs, by the limbs' enlarged bounding boxes.

    ``local`` (3, L, N) the points in every limb frame (:func:`to_limb_frames`). A point
    inside several boxes is
    - ``shared``: given to every one of them;
    - ``exclusive``: given only to the limb whose surface is nearest, measured as the distance
      to the limb's axis segment minus its mean radius there
      (:func:`approximate_surface_distance`);
    - ``adjacent``: given to that nearest limb and to those of the other containing limbs that
      are adjacent to it (its parent or children), so that limbs that are not connected never
      share a point and cannot be pulled into each other.
    Returns (point (M,), limb (M,)) index pairs.
    """
    x, y, z = local
    half_z = 0.5 * model.length[:, None]
    inside = ((np.abs(x) <= (np.maximum(model.a0, model.a1) + margin)[:, None])
              & (np.abs(y) <= (np.maximum(model.b0, model.b1) + margin)[:, None])
              & (np.abs(z - half_z) <= half_z + margin))
    if policy == "shared":
        limb, point = np.nonzero(inside)
        return point, limb
    dist = approximate_surface_distance(local, model)
    dist[~inside] = np.inf
    nearest = np.argmin(dist, axis=0)
    if policy == "exclusive":
        point = np.nonzero(inside.any(axis=0))[0]
        return point, nearest[point]
    limb, point = np.nonzero(inside & model.adjacent[:, nearest])
    return point, limb


# --- step 3 ---------------------------------------------------------------------------------
def downsample(limb: np.ndarray, n_limbs: int, factor: float, min_points: int,
               max_points: int) -> np.ndarray:
    """Step 3: (M,) bool, which of the assigned points to keep.

    A limb with n points keeps clip(round(factor * n), min_points, max_points) of them, never
    more than n (so a limb with fewer than ``min_points`` keeps all): evenly spaced in the input
    order, which for a depth image is evenly spaced over the limb.
    """
    counts = np.bincount(limb, minlength=n_limbs)
    target = np.minimum(np.clip(np.rint(counts * factor), min_points, max_points), counts)
    order = np.argsort(limb, kind="stable")
    grouped = limb[order]
    start = np.cumsum(counts) - counts
    rank = np.arange(len(limb)) - start[grouped]
    n, k = counts[grouped], target[grouped]
    keep = np.empty(len(limb), dtype=bool)
    keep[order] = (rank + 1) * k // np.maximum(n, 1) > rank * k // np.maximum(n, 1)
    return keep


def prior_anchors(model: BodyModel) -> tuple[np.ndarray, np.ndarray]:
    """Six points per limb (ends of the axis, four around its middle): local (6L, 3), limb."""
    n = len(model.names)
    r = 0.25 * (model.a0 + model.b0 + model.a1 + model.b1)
    half = 0.5 * model.length
    zero = np.zeros(n)
    pts = np.stack([
        np.stack([zero, zero, zero], 1), np.stack([zero, zero, model.length], 1),
        np.stack([r, zero, half], 1), np.stack([-r, zero, half], 1),
        np.stack([zero, r, half], 1), np.stack([zero, -r, half], 1)], axis=1)
    return pts.reshape(-1, 3), np.repeat(np.arange(n), 6)


def data_ends(model: BodyModel, points) -> np.ndarray:
    """(L,) per limb, the height along its axis (metres, its own frame) past which its surface
    takes no data: the height of the first of ``points`` (names) the limb carries, +inf for
    the others. The lower leg's frustum goes on below the ankle to the sole, where a person
    has a foot reaching forward; the foot's points would hold the shin's end forward of the
    ankle, so the model lets them go (the knee's bands, the shin above and the floor place it)."""
    ends = np.full(len(model.names), np.inf)
    for name in points:
        for i, p in model.point_locations.get(name, ()):
            if not np.isfinite(ends[i]):
                ends[i] = float(p[2])
    return ends


def _world(rot, trans, limb, local):
    return np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]


def _mean_squared(rot, trans, limb, model_pts, data, weight) -> float:
    """The quality measure of section III-B: weighted mean squared distance, metres squared."""
    sq = np.sum((_world(rot, trans, limb, model_pts) - data) ** 2, axis=1)
    return float(np.dot(weight, sq) / max(float(np.sum(weight)), 1e-12))


def _frame_constants(model: BodyModel, spacing: float):
    """The prior's anchors and the surface samples of the KD-tree pruning: they depend only on
    the limbs' sizes, so they are kept for the last few sizes (keyed by their values)."""
    key = (np.concatenate([model.a0, model.b0, model.a1, model.b1, model.length]).tobytes(),
           spacing)
    if key not in _CONSTANTS:
        if len(_CONSTANTS) >= 8:
            _CONSTANTS.pop(next(iter(_CONSTANTS)))
        _CONSTANTS[key] = (prior_anchors(model), model.surface_samples(spacing))
    return _CONSTANTS[key]


_CONSTANTS: dict = {}


def fit_frame(model: BodyModel, bands: Bands, rot: np.ndarray, trans: np.ndarray,
              frame: FrameInput, config: TrackerConfig) -> LoopResult:
    """Steps 1-7 of section IV-B, iterated, from the limb poses ``rot`` (L, 3, 3), ``trans``
    (L, 3) (world <- limb) of the last frame.

    ``config.kernels`` chooses the compiled kernels (``numba``, module ``kernels``) or the
    numpy reference (``numpy``); both give the same fit to rounding."""
    n_limbs = len(model.names)
    compiled = config.kernels == "numba"
    seconds = dict.fromkeys(["prefilter", "correspond", "bands", "fit"] if compiled else
                            ["prefilter", "assign", "downsample", "closest", "relations",
                             "bands", "fit"], 0.0)
    # this thread's CPU time: other jobs on the machine disturb it less, and unlike the
    # process's clock it leaves out the front-end thread working beside the loop
    clock = time.thread_time
    t0 = clock()
    (anchors_local, anchors_limb), (surface_local, surface_limb) = _frame_constants(
        model, config.kdtree_spacing)
    free, free_w = frame.free_points, frame.free_weights
    if frame.floor is not None:  # the floor found in the data, not assumed at z = 0
        keep = free @ frame.floor[0] - frame.floor[1] > config.floor_height
        free, free_w = free[keep], free_w[keep]
        floor_cut = -np.inf
    else:
        floor_cut = config.floor_height
    if compiled:  # box, floor and the pruning in one call
        rot, trans = (np.ascontiguousarray(a, dtype=np.float64) for a in (rot, trans))
        free, free_w = kernels.frame_filter(
            np.ascontiguousarray(free, dtype=np.float64),
            np.ascontiguousarray(free_w, dtype=np.float64), rot, trans, model.a0, model.b0,
            model.a1, model.b1, model.length, config.body_box_margin, floor_cut,
            config.kdtree_prune, surface_local, surface_limb, config.kdtree_radius)
    else:
        lo, hi = body_box(model, rot, trans, config.body_box_margin)
        inside = in_box(free, lo, hi) & (free[:, 2] > floor_cut)
        free, free_w = free[inside], free_w[inside]
        if config.kdtree_prune and len(free):
            near = near_model_surface(free, _world(rot, trans, surface_limb, surface_local),
                                      config.kdtree_radius)
            free, free_w = free[near], free_w[near]
    # body points join after step 1; the box test of later iterations passes them always
    cloud = np.concatenate([free, frame.body_points])
    cloud_w = np.concatenate([free_w, frame.body_weights]).astype(np.float64, copy=False)
    cloud_kind = np.repeat(np.array([FREE, BODY]), [len(free), len(frame.body_points)])

    # Correspondences whose model side is fixed for the frame, in the order of their data:
    # point relations, rays, bands, and last the prior's anchors (not part of the quality).
    # (their weights, which change as a limit is passed, are set in each iteration)
    band_model, band_limb = bands.model_side()
    band_w = np.zeros(len(band_limb))
    fixed = (np.concatenate([frame.relation_local, frame.ray_local, band_model, anchors_local]),
             np.concatenate([frame.relation_limb, frame.ray_limb, band_limb, anchors_limb]),
             np.concatenate([frame.relation_weights, frame.ray_weights, band_w,
                             np.full(len(anchors_limb), config.prior_weight)]))
    fixed_kind = np.repeat(np.array([POINT, LINE, BAND]),
                           [len(frame.relation_limb), len(frame.ray_limb), len(band_limb)])
    # bands and joint limits: their targets and weights (a limit passed or not) per iteration
    band_rows = slice(len(frame.relation_limb) + len(frame.ray_limb),
                      len(frame.relation_limb) + len(frame.ray_limb) + len(band_limb))
    seconds["prefilter"] += clock() - t0

    iterate = _iterate_compiled if compiled else _iterate_reference
    rot, trans, iteration, converged, data, model_pts, limb, weight, kind = iterate(
        model, bands, rot, trans, frame, config, cloud, cloud_w, cloud_kind, fixed,
        len(anchors_limb), band_rows, seconds)
    kind = np.concatenate([kind, fixed_kind])
    held = (weight > 0) | (kind != BAND)  # a joint limit within its range pulls nothing
    data, model_pts, limb, weight, kind = (a[held] for a in (data, model_pts, limb, weight, kind))
    model_world = _world(rot, trans, limb, model_pts)
    is_data = kind != BAND
    sq = np.sum((model_world - data) ** 2, axis=1)
    n_points = np.bincount(limb[is_data], minlength=n_limbs)
    data_weight = np.bincount(limb[is_data], weights=weight[is_data], minlength=n_limbs)
    w_sq = np.bincount(limb[is_data], weights=(weight * sq)[is_data], minlength=n_limbs)
    with np.errstate(invalid="ignore", divide="ignore"):
        residual = np.where(data_weight > 0, np.sqrt(w_sq / data_weight), np.nan)
    return LoopResult(rot, trans, iteration, converged, n_points, data_weight, residual,
                      Correspondences(data, model_world, limb, kind, weight), seconds)


def _iterate_compiled(model, bands, rot, trans, frame, config, cloud, cloud_w, cloud_kind,
                      fixed, n_anchors, band_rows, seconds):
    """The iterations with the compiled kernels: steps 1-4 in one call, the targets of the
    bands and joint limits (``bands``, numpy), steps 5 and 7 in another. Returns the poses, the iteration count,
    whether it converged and the last iteration's correspondences without the anchors
    (data, model points in limb frames, limb, weight, data kind)."""
    clock = time.thread_time
    f64 = np.float64
    cloud = np.ascontiguousarray(cloud, dtype=f64)
    alive = np.ones(len(cloud), dtype=bool)
    limb_points = np.ascontiguousarray(frame.limb_points, dtype=f64)
    limb_weights = np.ascontiguousarray(frame.limb_weights, dtype=f64)
    limb_limb = np.ascontiguousarray(frame.limb_limb, dtype=np.int64)
    fixed_model, fixed_limb, fixed_w = (np.ascontiguousarray(a, dtype=t) for a, t in
                                        zip(fixed, (f64, np.int64, f64)))
    relation_points = np.ascontiguousarray(frame.relation_points, dtype=f64)
    ray_origins = np.ascontiguousarray(frame.ray_origins, dtype=f64)
    ray_directions = np.ascontiguousarray(frame.ray_directions, dtype=f64)
    policy = OVERLAP_POLICIES.index(config.overlap)
    data_end = data_ends(model, config.data_end_points)
    data_end = data_end if np.isfinite(data_end).any() else None
    converged = False
    for iteration in range(1, config.max_iterations + 1):
        t0 = clock()
        data, model_pts, weight, kind, limb = kernels.correspond(
            cloud, cloud_w, cloud_kind, alive, iteration > 1, rot, trans, model.a0, model.b0,
            model.a1, model.b1, model.length, model.adjacent, config.body_box_margin,
            config.limb_box_margin, policy, limb_points, limb_weights, limb_limb,
            config.sampling_factor, config.min_points_per_limb, config.max_points_per_limb,
            config.max_distance)
        if data_end is not None:
            on = model_pts[:, 2] <= data_end[limb]
            data, model_pts, weight, kind, limb = (a[on] for a in (data, model_pts, weight,
                                                                    kind, limb))
        t1 = clock()
        band_data, fixed_w[band_rows] = bands.targets_compiled(rot, trans)
        t2 = clock()
        rot, trans, before, after, fixed_data = kernels.fit(
            data, model_pts, weight, limb, fixed_model, fixed_limb, fixed_w, relation_points,
            ray_origins, ray_directions, band_data, n_anchors, rot, trans)
        t3 = clock()
        seconds["correspond"] += t1 - t0
        seconds["bands"] += t2 - t1
        seconds["fit"] += t3 - t2
        if before - after < config.epsilon:
            converged = True
            break
    q = len(fixed_limb) - n_anchors
    return (rot, trans, iteration, converged, np.concatenate([data, fixed_data[:q]]),
            np.concatenate([model_pts, fixed_model[:q]]), np.concatenate([limb, fixed_limb[:q]]),
            np.concatenate([weight, fixed_w[:q]]), kind)


def _iterate_reference(model, bands, rot, trans, frame, config, cloud, cloud_w, cloud_kind,
                       fixed, n_anchors, band_rows, seconds):
    """The iterations in numpy, step by step (the reference of the kernels); returns as
    :func:`_iterate_compiled`."""
    n_limbs = len(model.names)
    clock = time.thread_time
    fixed_model, fixed_limb, fixed_w = fixed
    anchors_local, anchors_limb = fixed_model[-n_anchors:], fixed_limb[-n_anchors:]
    limb_points_given = len(frame.limb_points) > 0
    data_end = data_ends(model, config.data_end_points)
    converged = False
    for iteration in range(1, config.max_iterations + 1):
        t0 = clock()
        if iteration > 1:  # step 1 again, on the survivors of the frame's first filter
            lo, hi = body_box(model, rot, trans, config.body_box_margin)
            inside = in_box(cloud, lo, hi) | (cloud_kind == BODY)
            if not inside.all():
                cloud, cloud_w, cloud_kind = cloud[inside], cloud_w[inside], cloud_kind[inside]
        t1 = clock()
        seconds["prefilter"] += t1 - t0

        local_all = to_limb_frames(cloud, rot, trans)
        point, limb = assign_to_limbs(local_all, model, config.limb_box_margin, config.overlap)
        local = local_all[:, limb, point].T
        data, weight, kind = cloud[point], cloud_w[point], cloud_kind[point]
        if limb_points_given:  # limb points join after step 2
            given = frame.limb_limb
            local = np.concatenate([local, np.einsum("mji,mj->mi", rot[given],
                                                     frame.limb_points - trans[given])])
            data = np.concatenate([data, frame.limb_points])
            weight = np.concatenate([weight, frame.limb_weights])
            kind = np.concatenate([kind, np.full(len(given), LIMB)])
            limb = np.concatenate([limb, given])
        t2 = clock()
        seconds["assign"] += t2 - t1

        keep = downsample(limb, n_limbs, config.sampling_factor, config.min_points_per_limb,
                          config.max_points_per_limb)
        data, weight, kind = data[keep], weight[keep], kind[keep]
        local, limb = local[keep], limb[keep]
        t3 = clock()
        seconds["downsample"] += t3 - t2

        closest, distance = geometry.closest_points_on_frustum(
            local, model.a0[limb], model.b0[limb], model.a1[limb], model.b1[limb],
            model.length[limb])
        near = (distance <= config.max_distance) & (closest[:, 2] <= data_end[limb])
        data, weight, kind, model_pts, limb = (data[near], weight[near], kind[near],
                                                closest[near], limb[near])
        t4 = clock()
        seconds["closest"] += t4 - t3

        ray_targets = geometry.closest_points_on_lines(
            _world(rot, trans, frame.ray_limb, frame.ray_local), frame.ray_origins,
            frame.ray_directions)
        t5 = clock()
        seconds["relations"] += t5 - t4

        band_data, fixed_w[band_rows] = bands.targets(rot, trans)
        data = np.concatenate([data, frame.relation_points, ray_targets, band_data,
                               _world(rot, trans, anchors_limb, anchors_local)])
        model_pts = np.concatenate([model_pts, fixed_model])
        limb = np.concatenate([limb, fixed_limb])
        weight = np.concatenate([weight, fixed_w])
        t6 = clock()
        seconds["bands"] += t6 - t5

        q = slice(0, len(limb) - n_anchors)
        before = _mean_squared(rot, trans, limb[q], model_pts[q], data[q], weight[q])
        new_rot, new_trans, valid = geometry.horn_batch(model_pts, data, weight, limb, n_limbs)
        rot = np.where(valid[:, None, None], new_rot, rot)
        trans = np.where(valid[:, None], new_trans, trans)
        after = _mean_squared(rot, trans, limb[q], model_pts[q], data[q], weight[q])
        seconds["fit"] += clock() - t6
        if before - after < config.epsilon:
            converged = True
            break

    return rot, trans, iteration, converged, data[q], model_pts[q], limb[q], weight[q], kind

"""Where the tracking starts, which the paper leaves open (section VII): no pose is assumed.

Automatic, from the 3D points of one frame:

1. *Candidates* from the data. Where a front-end gives points on the body (``BodyPoints``, in
   front of a background learned over the session), their connected clusters; otherwise the
   free points, from which the large planes of the room (floor, walls: wider than any person,
   ``init_plane_min_extent``) are removed first. Points are joined into 26-connected voxels of
   ``init_voxel``; a cluster is a candidate when it has ``init_min_points`` and is no wider
   than ``init_max_width``. There is no height rule: a person cut by the image border (head
   above the view, legs below, upper body at close range, half out at the side) is a person.
2. *Hypotheses* per candidate: arms down, out and up (``init_arm_raises``) times facing the
   robot and sideways (``init_facings_deg``; facing away is the mirror image of facing the
   robot, which depth alone does not tell apart: the walking direction does, in the tracker), set back from the visible surface by the
   torso's depth, standing on the floor (or hanging from the visible top of the head where the
   feet are out of view), and, where there is colour, with the face point on the face ray. The
   model's scale comes from the height of the top of the head above the floor where that top
   (data above it) and both sides of the candidate, or of that top (data beyond them), are in
   view (a hand held out to the image border does not hide the crown), the feet in view or not
   (a standing person), within ``body_size.length_range``; otherwise the model keeps its scale.
3. *Scoring* (``evidence``): the fraction of the candidate's points the model explains (each
   by its weight, within its sensor's error) times the fraction of its sensor-facing surface
   that has data rather than free space. The best
   ``init_refine_best`` hypotheses are refined by ``init_refine_iterations`` loop iterations on
   their candidate (fit_frame), with each candidate's best, and scored again. Of the body-point
   candidates (what moved: people) with a posture reaching ``init_min_score``, the one nearest
   the sensor is the person meeting the robot (another passes behind) and its best explained
   posture wins; of static candidates (a cabinet may pass), the best explained of all. A model in free space has no support; a model on a wall or a cabinet
   explains few of its points (they fill the gaps between the limbs); a model on the static
   background explains no body points.

Without 3D points (2D input only), from the face ray: a standing model of the model's own
scale facing along the ray back to its camera, with its face point on the ray where the ray
passes the face's standing height. Depth along a ray is not observable in 2D; where that
crossing is ill-conditioned (a ray nearly level with the face) or outside
[``init_ray_min``, ``init_ray_max``] from the camera, the face is put ``init_ray_distance``
along the ray.

From the config: a standing model at ``start_position``, facing ``start_yaw``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.geometry import segment_plane
from voodoo_cli.tracker.evidence import (ErrorModel, Evidence, RangeImage, gather_evidence,
                                         range_images, thinned)
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.loop import FrameInput, fit_frame
from voodoo_cli.tracker.measurements import FACE_POINT, BodyPoints, LineRelations, Measurements
from voodoo_cli.tracker.model import BodyModel, rotation_from_vector, rotation_z

#: Points per candidate used for scoring and refinement (evenly thinned beyond this).
MAX_CANDIDATE_POINTS = 1500


@dataclass(frozen=True)
class Start:
    """A placed model: ``model`` (at the scale the start chose), limb poses ``rotation``
    (L, 3, 3) and ``translation`` (L, 3) world <- limb, its ``evidence`` and ``score``."""

    model: BodyModel
    rotation: np.ndarray
    translation: np.ndarray
    evidence: Evidence | None = None
    score: float = float("nan")


# --- candidates -----------------------------------------------------------------------------
def off_room_planes(points: np.ndarray, config: TrackerConfig) -> np.ndarray:
    """(N,) bool: the (N, 3) points on none of the planes larger than a person."""
    keep = np.ones(len(points), dtype=bool)
    for _ in range(config.init_max_planes):
        p = points[keep]
        if len(p) < 3 * config.init_min_points:
            break
        plane, _ = segment_plane(thinned(p, 20000), config.init_plane_distance, 200)
        normal, d = np.asarray(plane[:3]), float(plane[3])
        inlier = np.abs(p @ normal + d) <= config.init_plane_distance
        if inlier.sum() < config.init_min_points:
            break
        on_plane = p[inlier]
        centred = on_plane - on_plane.mean(axis=0)
        u = np.linalg.svd(thinned(centred, 5000), full_matrices=False)[2][:2]  # in-plane axes
        extent = np.ptp(centred @ u.T, axis=0)
        if extent.max() < config.init_plane_min_extent:
            break  # the largest plane left is no room structure (a cabinet's face, a torso)
        keep[np.flatnonzero(keep)[inlier]] = False
    return keep


def candidate_clusters(points: np.ndarray, weights: np.ndarray, config: TrackerConfig,
                       remove_planes: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """The candidate clusters (see the module docstring), largest first: each one's points
    (K, 3) with their weights (K,).

    ``points`` (N, 3) metres in world, ``weights`` (N,); at most ``init_max_candidates`` are
    returned.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    w = np.asarray(weights, dtype=np.float64)
    keep = (np.all(np.isfinite(p), axis=1) & (p[:, 2] > config.init_floor_height)
            & (p[:, 2] < config.init_max_height)
            & (np.hypot(p[:, 0], p[:, 1]) < config.init_max_range))
    p, w = p[keep], w[keep]
    if remove_planes:
        off = off_room_planes(p, config)
        p, w = p[off], w[off]
    if len(p) < config.init_min_points:
        return []
    cell = np.floor((p - p.min(axis=0)) / config.init_voxel).astype(np.int64)
    grid = np.zeros(cell.max(axis=0) + 1, dtype=bool)
    grid[cell[:, 0], cell[:, 1], cell[:, 2]] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    point_label = labels[cell[:, 0], cell[:, 1], cell[:, 2]]
    counts = np.bincount(point_label, minlength=n + 1)
    index = np.arange(n + 1)
    extent = [np.asarray(ndimage.maximum(p[:, k], point_label, index))
              - np.asarray(ndimage.minimum(p[:, k], point_label, index)) for k in (0, 1)]
    fits = (np.hypot(*extent) <= config.init_max_width) & (counts >= config.init_min_points)
    fits[0] = False  # label 0 is the empty background of the grid
    order = np.argsort(-np.where(fits, counts, -1))[: min(int(fits.sum()),
                                                          config.init_max_candidates)]
    return [(p[point_label == label], w[point_label == label]) for label in order]


# --- hypotheses -----------------------------------------------------------------------------
def posed(model: BodyModel, position_xy, yaw: float, arm_raise: float,
          z: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Limb poses of the rest posture with both arms raised sideways by ``arm_raise`` rad
    (0 down, pi/2 out, about pi up), facing (cos yaw, sin yaw, 0), root at ``position_xy``;
    standing on the floor (z = 0), or with its top at ``z`` where given."""
    n = len(model.names)
    rot, trans = np.empty((n, 3, 3)), np.empty((n, 3))
    rot[0], trans[0] = rotation_z(yaw), np.zeros(3)
    raise_by = {"l_upper_arm": arm_raise, "r_upper_arm": -arm_raise}
    for i in range(1, n):
        p = model.parent_index[i]
        bend = rotation_from_vector((raise_by.get(model.names[i], 0.0), 0.0, 0.0))
        rot[i] = rot[p] @ model.placement_rotation[i] @ bend
        trans[i] = rot[p] @ model.placement_translation[i] + trans[p]
    corners_z = model.box_corners_world(rot, trans, 0.0)[..., 2]
    lift = -corners_z.min() if z is None else z - corners_z.max()
    trans += np.array([position_xy[0], position_xy[1], lift])
    return rot, trans


def candidate_top(cluster: np.ndarray, n_points: int) -> float:
    """Height (m) of the top of a candidate (K, 3): the median of its ``n_points`` highest
    points. A fixed count, not a percentile: the rows of pixels on a crown hold few points, so
    a share of a large cluster lies centimetres below its top (at 320 x 240 and 3.7 m the
    99.5th percentile of a person's points was 4 % of their height low); the median of a few
    is still robust to a stray point above the head."""
    z = np.sort(cluster[:, 2])[-max(1, int(n_points)):]
    return float(np.median(z))


def posture_top(model: BodyModel, arm_raise: float) -> float:
    """Height of the top of the model standing in that arm posture, metres."""
    rot, trans = posed(model, (0.0, 0.0), 0.0, arm_raise)
    return float(model.box_corners_world(rot, trans, 0.0)[..., 2].max())


def seen_past(point: np.ndarray, step: np.ndarray, views: list[RangeImage],
              config: TrackerConfig) -> bool:
    """Whether a sensor sees past ``point`` (3,) in the direction ``step`` (3,): data (not
    nearer than the point) 1, 2 and 4 steps beyond it. Beyond the image border there is none."""
    probes = point + np.outer([1.0, 2.0, 4.0], step)
    for view in views:
        data, _ = view.lookup(probes)
        with np.errstate(invalid="ignore"):
            if np.any(data > np.linalg.norm(point - view.origin) - config.init_fit_distance):
                return True
    return False


def hypotheses(cluster: np.ndarray, model: BodyModel, config: TrackerConfig,
               views: list[RangeImage], face_ray: tuple[np.ndarray, np.ndarray] | None):
    """(model, rot, trans, penalty) start postures for one candidate cluster (K, 3); the
    ``penalty`` is what the posture must score better by to win against the usual start of a
    person meeting a robot (arms down, facing it): ``init_unusual_penalty`` per step of arm
    raise, turn or shift (a tie-break where the data cannot tell, as for the arms of a person
    half out of view). Facing away is penalised where the refined start is judged
    (:func:`away_penalty`): refining turns a sideways hypothesis either way."""
    origin = views[0].origin if views else np.zeros(3)
    centre = np.median(cluster[:, :2], axis=0)
    toward = origin[:2] - centre
    toward /= max(float(np.linalg.norm(toward)), 1e-9)
    to_robot = float(np.arctan2(toward[1], toward[0]))
    top = candidate_top(cluster, config.init_top_points)
    feet_in_view = float(cluster[:, 2].min()) <= config.init_floor_contact
    head_in_view = seen_past(cluster[np.argmax(cluster[:, 2])], np.array([0.0, 0.0, 0.05]),
                             views, config)
    # a candidate cut by the left or right image border: the person may reach beyond it, so
    # the model is tried centred on the visible part and shifted out by the torso's half width
    side = np.array([-toward[1], toward[0], 0.0])
    across = cluster @ side
    centres = [centre]
    for sign, edge in ((1.0, np.argmax(across)), (-1.0, np.argmin(across))):
        if not seen_past(cluster[edge], sign * 0.05 * side, views, config):
            centres.append(centre + sign * model.b0[0] * side[:2])
    # A standing person's height is the top of their head above the floor, feet in view or
    # not (a person at close range has their legs below the view). Only where the top is
    # seen: cut at the side, the top seen may be a shoulder with the wall above it, so a
    # candidate cut by the border gives it only where the sensor also sees past its highest
    # point to either side (a crown in the view; a hand held out sideways to the border, as
    # people start or greet, does not hide it). Within the adult range of lengths
    # (body_size.length_range) about the model's own.
    highest = cluster[np.argmax(cluster[:, 2])]
    height_seen = head_in_view and (len(centres) == 1 or all(
        seen_past(highest, sign * 0.05 * side, views, config) for sign in (1.0, -1.0)))
    low, high = config.body_size.length_range
    out = []
    for arm_rank, arm_raise in enumerate(config.init_arm_raises):
        placed = model
        if height_seen:
            factor = float(np.clip(top / posture_top(model, arm_raise), low, high))
            placed = model.scaled(model.scale * factor)
        z = top if (head_in_view and not feet_in_view and not height_seen) else None
        for facing_rank, facing in enumerate(np.radians(config.init_facings_deg)):
            yaw = to_robot + facing
            # the torso's radius along the line of sight: its visible front is that far ahead
            a, b = placed.a0[0], placed.b0[0]
            depth = float(np.hypot(a * np.cos(facing), b * np.sin(facing)))
            for shifted, at in enumerate(centres):
                steps = arm_rank + facing_rank + (shifted > 0)
                out.append((placed, *posed(placed, at - depth * toward, yaw, arm_raise, z),
                            steps * config.init_unusual_penalty))
        if face_ray is not None:
            out.append((placed, *face_on_ray(placed, face_ray, centre, to_robot, arm_raise, z),
                        arm_rank * config.init_unusual_penalty))
    return out


def face_on_ray(model: BodyModel, face_ray, centre: np.ndarray, yaw: float, arm_raise: float,
                z: float | None):
    """Poses facing ``yaw`` with the face point on the ray (origin, direction) where the ray
    comes as far from its camera (horizontally) as the candidate's ``centre``."""
    origin, direction = face_ray
    rot, trans = posed(model, (0.0, 0.0), yaw, arm_raise, z)
    limb, local = model.point_locations[FACE_POINT][0]
    face = rot[limb] @ local + trans[limb]
    horizontal = max(float(np.linalg.norm(direction[:2])), 1e-9)
    on_ray = origin + (float(np.linalg.norm(centre - origin[:2])) / horizontal) * direction
    return rot, trans + np.array([on_ray[0] - face[0], on_ray[1] - face[1], 0.0])


def heaviest_face_ray(lines: list[LineRelations]) -> tuple[np.ndarray, np.ndarray] | None:
    """(origin, direction) of the face ray of largest weight, None without one."""
    best = None
    for relations in lines:
        for i, name in enumerate(relations.model_points):
            if name == FACE_POINT and (best is None or relations.weights[i] > best[2]):
                best = (relations.origins[i], relations.directions[i], relations.weights[i])
    return None if best is None else (best[0], best[1])


# --- the search -----------------------------------------------------------------------------
def find_start(measurements: Measurements, config: TrackerConfig,
               model: BodyModel) -> Start | None:
    """The best-explained start among all candidates and hypotheses, None where none reaches
    ``init_min_score`` (nobody in view)."""
    measurements = searched_measurements(measurements, config)
    body = [(m.points, m.weights) for m in measurements.body]
    free = [(m.points, m.weights) for m in measurements.free]

    def joined(parts):
        if not parts:
            return np.zeros((0, 3)), np.zeros(0)
        return np.concatenate([p for p, _ in parts]), np.concatenate([w for _, w in parts])

    def clouds():
        """(points, weights, remove room planes) in the order they are searched."""
        # A front-end with a background model gives body points: what moved in front of the
        # room is searched first. A person who stood still is part of the background too (a
        # short recording, a person who only talks), so where the body points hold no start,
        # all points (room planes removed) are searched as without a background model.
        if body:
            yield *joined(body), False
        yield *joined(body + free), True

    errors = ErrorModel.of(config)
    views = None  # the frame's range images, built once for both searches
    for cloud, weights, remove_planes in clouds():
        clusters = candidate_clusters(cloud, weights, config, remove_planes=remove_planes)
        if not clusters:
            continue
        if views is None:
            views = range_images(measurements, config.view_bin, errors=errors)
        start = _best_start(clusters, views, measurements, config, model, errors,
                            moved=not remove_planes)
        if start is not None:
            return start
    return None


def searched_measurements(measurements: Measurements, config: TrackerConfig) -> Measurements:
    """The depth measurements a start is searched in and judged on: where the ToF is among the
    inputs (and ``init_tof_only``), its points alone. Beyond its view stereo fills in alone,
    with no background to tell the person from the room and with errors of decimetres: a
    cluster there passed for a person walking in from the side, and the room's clutter beside
    a person close to the robot, in the stereo view only, gave surface support to a start with
    the arms held out towards it (the raised arms, above the ToF's view, had none either way)."""
    sources = [*measurements.body, *measurements.free]
    if not (config.init_tof_only and any(m.source == "tof" for m in sources)):
        return measurements
    return dataclasses.replace(measurements,
                               free=[m for m in measurements.free if m.source == "tof"],
                               body=[m for m in measurements.body if m.source == "tof"])


def start_among(measurements: Measurements, points: np.ndarray, weights: np.ndarray,
                config: TrackerConfig, model: BodyModel) -> Start | None:
    """The best start on the candidate clusters of ``points`` (K, 3) metres in world with
    their ``weights`` (K,), body points (things that moved: the nearest passing candidate
    wins), judged on the whole frame's evidence; None where none reaches ``init_min_score``."""
    clusters = candidate_clusters(points, weights, config, remove_planes=False)
    if not clusters:
        return None
    errors = ErrorModel.of(config)
    measurements = searched_measurements(measurements, config)
    views = range_images(measurements, config.view_bin, errors=errors)
    return _best_start(clusters, views, measurements, config, model, errors, moved=True)


def _best_start(clusters: list[tuple[np.ndarray, np.ndarray]], views: list[RangeImage],
                measurements: Measurements, config: TrackerConfig, model: BodyModel,
                errors: ErrorModel, moved: bool) -> Start | None:
    """The best start on the candidate ``clusters`` ((K, 3) points, (K,) weights each), None
    below the score; on the nearest passing candidate where they are things that ``moved``
    (body points: people), on the best explained of all otherwise (a cabinet may pass)."""
    face_ray = heaviest_face_ray(measurements.line_relations)
    if face_ray is not None and FACE_POINT not in model.point_locations:
        face_ray = None
    scored = []
    for c, (cluster, weights) in enumerate(clusters):
        # the hypotheses see every point (a thinned crown is lower: the scale would sink with
        # the thinning); the evidence is counted on a thinned cloud
        postures = hypotheses(cluster, model, config, views, face_ray)
        clusters[c] = (thinned(cluster, MAX_CANDIDATE_POINTS), thinned(weights, MAX_CANDIDATE_POINTS))
        for placed, rot, trans, penalty in postures:
            evidence = _evidence(placed, rot, trans, clusters[c], views, config, errors)
            scored.append((evidence.score(config.init_min_supported), c, placed, rot, trans,
                           penalty))
    scored.sort(key=lambda item: -item[0])
    refine = dataclasses.replace(config, max_iterations=config.init_refine_iterations,
                                 kdtree_prune=False)
    # the best few overall, and each cluster's best (another person must not crowd them out)
    chosen = scored[: config.init_refine_best]
    for c in range(len(clusters)):
        if not any(item[1] == c for item in chosen):
            chosen += [item for item in scored if item[1] == c][:1]
    refined = []
    for _, c, placed, rot, trans, penalty in chosen:
        frame = FrameInput.gather(dataclasses.replace(
            measurements, free=[], body=[BodyPoints.make(*clusters[c])]), placed)
        result = fit_frame(placed, Bands.of(placed), rot, trans, frame, refine)
        evidence = _evidence(placed, result.rotation, result.translation, clusters[c], views,
                             config, errors)
        away = away_penalty(result.rotation[0], clusters[c][0], views, config)
        refined.append((Start(placed, result.rotation, result.translation, evidence,
                              evidence.score(config.init_min_supported)), c, penalty + away))
    passing = [item for item in refined if item[0].score >= config.init_min_score]
    if not passing:
        return None
    if moved:
        # several people: the one nearest the sensor is the one meeting the robot (a second
        # person passes behind); of that person, the best explained posture
        origin = views[0].origin if views else np.zeros(3)
        nearest = min(passing, key=lambda item: float(np.linalg.norm(
            np.median(clusters[item[1]][0][:, :2], axis=0) - origin[:2])))[1]
        passing = [item for item in passing if item[1] == nearest]
    return max(passing, key=lambda item: item[0].score - item[2])[0]


def away_penalty(torso_rotation: np.ndarray, cluster: np.ndarray, views: list[RangeImage],
                 config: TrackerConfig) -> float:
    """``init_away_penalty`` where the torso (world <- limb rotation (3, 3), x forward) faces
    away from the sensor that sees the candidate (K, 3), else 0: depth hardly tells front
    from back, so facing away must be explained better to win, judged on the pose the start
    refined to (a hypothesis turned sideways may have turned on to face away)."""
    origin = views[0].origin if views else np.zeros(3)
    toward = origin[:2] - np.median(cluster[:, :2], axis=0)
    return config.init_away_penalty if float(torso_rotation[:2, 0] @ toward) < 0.0 else 0.0


def _evidence(model, rot, trans, person, views, config: TrackerConfig,
              errors: ErrorModel) -> Evidence:
    points, weights = person
    return gather_evidence(model, rot, trans, points, views, config.kdtree_spacing, errors,
                           person_weights=weights)


def start_from_config(config: TrackerConfig, model: BodyModel) -> Start:
    """The standing start posture of the config (no scale change)."""
    rot, trans = model.standing_poses(config.start_position, config.start_yaw)
    return Start(model, rot, trans)


def start_from_face_ray(lines: list[LineRelations], config: TrackerConfig,
                        model: BodyModel) -> Start | None:
    """A standing model whose face point lies on the heaviest face ray, None without one."""
    ray = heaviest_face_ray(lines)
    if ray is None or FACE_POINT not in model.point_locations:
        return None
    origin, direction = ray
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
    return Start(model, *model.standing_poses(on_ray[:2] - face[:2], yaw))

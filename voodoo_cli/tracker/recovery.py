"""Limb-level loss and recovery: a limb chain that explains none of the person's data while
data lie unexplained within its reach is re-seated on them.

The per-limb lost rule (``tracker``) catches a limb whose data fade or that the sensor sees
through. It misses a limb that lies on another limb's data: an arm folded onto the chest takes
the torso's points (every per-limb measure says it is held) while the real arm, raised or
hanging beside the body, is left unexplained. What tells the two apart is the quantity the loop
itself minimises, the truncated least-squares cost of the person's points,

    cost = sum_k w_k min(d_k, tau)^2 / tau^2,

``d_k`` the distance of point ``k`` to the nearest limb surface, ``tau`` the distance within
which a point is explained (``init_fit_distance``): in units of points, how much of the person
the model leaves unexplained. A chain (a limb hanging from the torso and all below it: an arm,
a leg) whose removal would raise the cost by less than the unexplained data within its reach
could explain more elsewhere. It is then tried in a few postures (its rest posture, raised
sideways, forward, up, and pointing at the centroid of the unexplained data within reach),
each refined by ``init_refine_iterations`` loop iterations with the rest of the model, and the
posture that lowers the cost most wins where it lowers it by at least
``limb_recovery_min_gain`` of the person's data below the current posture refined as long, and
puts no limb of the chain in free space (``limb_free_share`` of its sensor-facing surface seen
through). A chain that explains almost nothing (less than that gain) while a limb of it is in
free space is tried too, and takes the best trial out of free space, on data (its surface
supported by at least ``limb_free_min_samples`` samples, more than are seen through), that
explains no less:
the sensor seeing through an arm is evidence against it (an arm left raised beside the head
keeps the head's points, which the head explains anyway). A chain with a lost limb (no data for
``lost_frames`` frames) is tried whatever its cost says, and takes the best trial that gives each
lost limb its data back, that the sensor sees through no more than it sees, and that lowers the
cost by at least ``lost_min_weight`` (``limb_recovery_lost``; a leg only without the floor
contact, which is a lost leg's prior): an arm lowered from above the
view leaves its forearm there without data while the arm's data lie near the thigh's or the
torso's surface, explained well enough that no cost asks for a trial. After a trial that changed nothing
the chain waits ``limb_recovery_retry_frames`` frames, twice as long after each further one.

Which points are the person's: the body points (in front of the learnt background) where the
frame has any, otherwise the free points; of those, the ones within the model's whole-body box
widened by the longest chain's reach, above the floor. A part outside every sensor's view has
no points and so no cost: it is never pulled into the visible data by this rule.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.evidence import (ErrorModel, RangeImage, limb_free_space, thinned,
                                         within_box)
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.loop import (FrameInput, approximate_surface_distance, fit_frame,
                                     to_limb_frames)
from voodoo_cli.tracker.measurements import FACE_POINT, LineRelations, Measurements
from voodoo_cli.tracker.model import BodyModel, rotation_from_vector, rotation_z

#: Postures tried for a chain, as the rotation vector (limb frame of the chain's root limb, x
#: forward, z along the limb) applied to its rest placement: rest, raised sideways, forward,
#: up. Sideways is mirrored for limbs on the right (``r_``).
POSTURE_BENDS = ((0.0, 0.0, 0.0), (1.47, 0.0, 0.0), (0.0, 1.57, 0.0), (2.8, 0.0, 0.0))


#: The person's points the chains are judged on are thinned to at most this many: the cost
#: and every threshold are shares of them, and the per-frame check stays cheap.
MAX_POINTS = 2000


@lru_cache(maxsize=8)
def chains(model: BodyModel) -> list[np.ndarray]:
    """(L,) bool masks: each limb hanging from the root and every limb below it, for the limbs
    with a child of their own (arms and legs; the head has none)."""
    out = []
    for root in np.nonzero(model.parent_index == 0)[0]:
        mask = model.subtree(int(root))
        if mask.sum() > 1:
            out.append(mask)
    return out


def chain_root(model: BodyModel, chain: np.ndarray) -> int:
    return int(np.nonzero(chain)[0][0])


def chain_reach(model: BodyModel, chain: np.ndarray) -> float:
    """Length of the chain from its joint to its far end, metres."""
    return float(model.length[chain].sum())


def surface_distances(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                      points: np.ndarray) -> np.ndarray:
    """(L, N) approximate distance of the (N, 3) world points to each limb's surface (inside
    a limb: the depth below its surface), metres."""
    if len(points) == 0:
        return np.zeros((len(model.names), 0))
    return np.abs(approximate_surface_distance(to_limb_frames(points, rot, trans), model))


def truncated(d: np.ndarray, tau: float) -> np.ndarray:
    """min(d, tau)^2 / tau^2: 0 on the surface, 1 for a point left unexplained."""
    return np.minimum(d, tau) ** 2 / (tau * tau)


@dataclasses.dataclass(frozen=True)
class ChainCheck:
    """For one chain: ``explains`` the cost its removal would add (the data only it explains),
    ``unexplained`` the weight of the person's data within its reach that no limb explains,
    ``toward`` their weighted centroid (3,) (None: none), all weights in units of points."""

    explains: float
    unexplained: float
    toward: np.ndarray | None


def check_chain(model: BodyModel, rot: np.ndarray, trans: np.ndarray, distances: np.ndarray,
                points: np.ndarray, weights: np.ndarray, chain: np.ndarray,
                tau: float) -> ChainCheck:
    """How much the ``chain`` explains at poses ``rot``, ``trans`` and what lies unexplained
    within its reach (``distances`` from ``surface_distances`` of the (N, 3) ``points``)."""
    if len(points) == 0:
        return ChainCheck(0.0, 0.0, None)
    nearest = distances.min(axis=0)
    rest = distances[~chain].min(axis=0) if (~chain).any() else np.full(len(points), np.inf)
    explains = float(np.sum(weights * (truncated(rest, tau) - truncated(nearest, tau))))
    joint = trans[chain_root(model, chain)]
    within = np.linalg.norm(points - joint, axis=1) <= chain_reach(model, chain) + tau
    loose = within & (nearest >= tau)
    unexplained = float(np.sum(weights[loose]))
    toward = (np.average(points[loose], axis=0, weights=weights[loose])
              if unexplained > 0 else None)
    return ChainCheck(explains, unexplained, toward)


def chain_postures(model: BodyModel, rot: np.ndarray, trans: np.ndarray, chain: np.ndarray,
                   toward: np.ndarray | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The chain's trial postures (module docstring), the rest of the model as it is; within
    the chain every limb straight on its parent (its rest placement)."""
    root = chain_root(model, chain)
    parent = model.parent_index[root]
    mirror = -1.0 if model.names[root].startswith("r_") else 1.0
    rest_rot = rot[parent] @ model.placement_rotation[root]
    joint = rot[parent] @ model.placement_translation[root] + trans[parent]
    roots = [rest_rot @ rotation_from_vector((mirror * b[0], b[1], b[2])) for b in POSTURE_BENDS]
    if toward is not None:
        direction = toward - joint
        norm = float(np.linalg.norm(direction))
        if norm > 1e-6:
            roots.append(_turned_onto(rest_rot, direction / norm))
    below = chain.copy()
    below[root] = False
    out = []
    for root_rot in roots:
        r, t = rot.copy(), trans.copy()
        r[root], t[root] = root_rot, joint
        out.append(model.rested(r, t, below))
    return out


def _turned_onto(rot: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``rot`` turned by the smallest rotation that takes its z axis onto ``direction``."""
    z = rot[:, 2]
    axis = np.cross(z, direction)
    sin, cos = float(np.linalg.norm(axis)), float(z @ direction)
    if sin < 1e-9:
        return rot if cos > 0 else rot @ rotation_from_vector((np.pi, 0.0, 0.0))
    return rotation_from_vector(axis / sin * np.arctan2(sin, cos)) @ rot


def person_points(measurements: Measurements, model: BodyModel, rot: np.ndarray,
                  trans: np.ndarray, config: TrackerConfig) -> tuple[np.ndarray, np.ndarray]:
    """The person's points for the chains (module docstring): (N, 3) world, (N,) weights."""
    sources = measurements.body if any(len(m.points) for m in measurements.body) else measurements.free
    sources = [m for m in sources if len(m.points)]
    if not sources:
        return np.zeros((0, 3)), np.zeros(0)
    points = np.concatenate([m.points for m in sources])
    weights = np.concatenate([m.weights for m in sources]).astype(np.float64)
    reach = max((chain_reach(model, c) for c in chains(model)), default=0.0)
    corners = model.box_corners_world(rot, trans, 0.0).reshape(-1, 3)
    lo, hi = corners.min(axis=0) - reach, corners.max(axis=0) + reach
    keep = within_box(points, lo, hi)
    normal, offset = (measurements.floor if measurements.floor is not None
                      else (np.array([0.0, 0.0, 1.0]), 0.0))
    keep &= points @ normal - offset > config.floor_height
    return thinned(points[keep], MAX_POINTS), thinned(weights[keep], MAX_POINTS)


@dataclasses.dataclass(frozen=True)
class Recovery:
    """A chain re-seated: the whole model's new poses and the cost it saved (units of points)."""

    chain: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    gain: float


def needed_gain(share: float, total: float, config: TrackerConfig) -> float:
    """The cost a trial must lower (in points) to be taken: ``share`` of the person's points
    weighing ``total``, and never less than what holds a limb (``lost_min_weight``): where the
    background took in a person standing still, a frame has a few dozen body points, and a
    share of them is a point or less, noise that moved a leg 0.8 m off on the default set's
    shake_hands."""
    return max(share * total, config.lost_min_weight)


def trial_baseline(model: BodyModel, bands: Bands, rot: np.ndarray, trans: np.ndarray,
                   frame: FrameInput, points: np.ndarray, weights: np.ndarray,
                   config: TrackerConfig):
    """What a trial posture is measured against: (the config its trials are refined with,
    ``cost_of(rot, trans)`` the truncated cost of the person's points (M, 3) of weights (M,)
    for limb poses, and the current posture's cost). The current cost is the lower of the
    posture as it is and refined as long as each trial: what more iterations alone would
    explain (a torso lagging a walk catching up) is no gain of the trial's."""
    tau = config.init_fit_distance
    refine = dataclasses.replace(config, max_iterations=config.init_refine_iterations)

    def cost_of(r: np.ndarray, t: np.ndarray) -> float:
        return float(np.sum(weights * truncated(surface_distances(model, r, t, points).min(axis=0), tau)))

    stay = fit_frame(model, bands, rot, trans, frame, refine)
    return refine, cost_of, min(cost_of(rot, trans), cost_of(stay.rotation, stay.translation))


def recover_chain(model: BodyModel, bands: Bands, rot: np.ndarray, trans: np.ndarray,
                  chain: np.ndarray, check: ChainCheck, frame: FrameInput, points: np.ndarray,
                  weights: np.ndarray, views: list[RangeImage], config: TrackerConfig,
                  in_free_space: bool = False, lost: np.ndarray | None = None
                  ) -> Recovery | None:
    """The best of the chain's trial postures (module docstring), None where none lowers the
    cost by ``limb_recovery_min_gain`` of the person's data. A chain ``in_free_space`` now
    (the sensor sees through it) takes the best trial that is not and explains no less. A
    chain with ``lost`` limbs ((L,) bool, limbs without data for ``lost_frames``) also takes
    the best trial that gives each of them its data back (``cures_loss``), lands on data and
    explains at least ``lost_min_weight`` more, where the sensor sees through the chain no more
    than it sees it: a lost limb's place is a guess, the trial's is what the sensor shows."""
    total = float(np.sum(weights))
    if total <= 0:
        return None
    refine, cost_of, current = trial_baseline(model, bands, rot, trans, frame, points, weights,
                                               config)
    errors = ErrorModel.of(config)
    lost = lost & chain if lost is not None and lost.any() else None
    best = None
    for r0, t0 in chain_postures(model, rot, trans, chain, check.toward):
        result = fit_frame(model, bands, r0, t0, frame, refine)
        r, t = result.rotation, result.translation
        gain = current - cost_of(r, t)
        needed = 0.0 if in_free_space else needed_gain(config.limb_recovery_min_gain, total, config)
        found = lost is not None and cures_loss(result, lost, config)
        if found:  # what holds a limb (lost_min_weight) is the least a found limb explains
            needed = min(needed, needed_gain(0.0, total, config))
        if gain < needed or (best is not None and gain <= best.gain):
            continue
        if views:
            seen, through = limb_free_space(model, r, t, views, config.kdtree_spacing, errors)
            total_s = seen + through
            free = ((total_s >= config.limb_free_min_samples)
                    & (through > config.limb_free_share * total_s))
            if free[chain].any():
                continue
            # out of free space, a chain must land where the data show it, not merely where
            # nothing contradicts it (a frame whose data dropped out explains nothing anywhere)
            if in_free_space and not (seen[chain].sum() >= config.limb_free_min_samples
                                      and seen[chain].sum() > through[chain].sum()):
                continue
            # a lost limb found again holds data of its own (cures_loss); the sensor must
            # not see through it more than it sees it (few of a hanging forearm's samples
            # face a sensor above it squarely: their count is no test)
            if found and through[chain].sum() > seen[chain].sum():
                continue
        elif in_free_space:
            continue
        best = Recovery(chain, r, t, gain)
    return best


def cures_loss(result, lost: np.ndarray, config: TrackerConfig) -> bool:
    """Whether the fit ``result`` (``loop.LoopResult``) gives every ``lost`` limb ((L,) bool)
    a good frame by the lost rule's own test: data of at least ``lost_min_weight`` and a
    residual within ``lost_residual``."""
    with np.errstate(invalid="ignore"):
        good = ((result.data_weight >= config.lost_min_weight)
                & ~(result.residual > config.lost_residual))
    return bool(np.all(good[lost]))


# --- front and back ---------------------------------------------------------------------------
#: A model facing further than this from the camera of a confidently seen face has the face's
#: skin on the back of its head: no facing the data allow (the face is seen only from the front
#: and the side, so this leaves the sideways facings of a turning person alone). The same bound
#: holds for where the face ray meets the model's head: the face's skin covers its front and
#: sides, so a blob further than this round the head from the model's face is on its back.
FACE_AWAY_DEG = 120.0


def faces_away_from_face(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                         lines: list[LineRelations], min_weight: float) -> bool:
    """Whether the heaviest face ray of at least ``min_weight`` (False without one) puts the
    face's skin on the back of the model at ``rot``, ``trans``: its torso faces more than
    ``FACE_AWAY_DEG`` away from the ray's camera, and the ray meets the head further than
    that round its axis from the face (``face_angle_on_head``). The second test keeps a person
    turning their back: the last of the face, seen at the side of the head as it turns away,
    lies at the side of a model that follows, which a camera-facing model would not explain."""
    ray = _heaviest_face_ray(lines, min_weight)
    if ray is None:
        return False
    return (_torso_cos_to_camera(rot, trans, ray[0]) < np.cos(np.radians(FACE_AWAY_DEG))
            and face_angle_on_head(model, rot, trans, *ray) > FACE_AWAY_DEG)


def face_confirms_facing(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                         lines: list[LineRelations], min_weight: float) -> bool:
    """Whether the heaviest face ray of at least ``min_weight`` confirms the model's facing:
    the mirror image of ``faces_away_from_face``, its torso within 180 - ``FACE_AWAY_DEG``
    degrees of facing the ray's camera and the ray meeting its head as near its face. A face
    seen squarely where the model has its face is the face: what is seen of the head as the
    person turns away from there (the nape and the neck are skin too) is not."""
    ray = _heaviest_face_ray(lines, min_weight)
    if ray is None:
        return False
    near = 180.0 - FACE_AWAY_DEG
    return (_torso_cos_to_camera(rot, trans, ray[0]) > np.cos(np.radians(near))
            and face_angle_on_head(model, rot, trans, *ray) < near)


def _heaviest_face_ray(lines: list[LineRelations], min_weight: float
                       ) -> tuple[np.ndarray, np.ndarray] | None:
    """(origin (3,), direction (3,)) of the heaviest face ray of at least ``min_weight``."""
    best = None
    for relations in lines:
        for i, name in enumerate(relations.model_points):
            if name == FACE_POINT and relations.weights[i] >= min_weight and (
                    best is None or relations.weights[i] > best[2]):
                best = (relations.origins[i], relations.directions[i], relations.weights[i])
    return None if best is None else (best[0], best[1])


def _torso_cos_to_camera(rot: np.ndarray, trans: np.ndarray, camera: np.ndarray) -> float:
    """Cosine of the torso's facing to the direction of ``camera`` (ground plane; 1 without
    a direction)."""
    forward = rot[0][:2, 0]
    to_camera = np.asarray(camera, float)[:2] - trans[0][:2]
    norm = float(np.linalg.norm(forward) * np.linalg.norm(to_camera))
    return float(forward @ to_camera) / norm if norm > 1e-9 else 1.0


def face_angle_on_head(model: BodyModel, rot: np.ndarray, trans: np.ndarray,
                       origin: np.ndarray, direction: np.ndarray) -> float:
    """Degrees round the head's axis (0: the face point's side, 180: straight behind) at which
    the ray ``origin`` + s ``direction`` (world, m) first meets the head's elliptic cylinder at
    ``rot``, ``trans``, in its cross-section at the face point's height; where the ray passes
    the head, the point of the cross-section nearest to it. The head's frame has x forward,
    so the face point lies on its positive x side."""
    h, local = model.point_locations[FACE_POINT][0]  # the face point's limb: the head
    along = float(np.clip(local[2] / model.length[h], 0.0, 1.0)) if model.length[h] > 0 else 0.0
    a = model.a0[h] + along * (model.a1[h] - model.a0[h])
    b = model.b0[h] + along * (model.b1[h] - model.b0[h])
    o = rot[h].T @ (np.asarray(origin, float) - trans[h])
    d = rot[h].T @ np.asarray(direction, float)
    scale = np.array([max(a, 1e-6), max(b, 1e-6)])
    o2, d2 = o[:2] / scale, d[:2] / scale  # the cross-section as the unit circle
    qa, qb, qc = float(d2 @ d2), float(2.0 * o2 @ d2), float(o2 @ o2 - 1.0)
    if qa < 1e-12:  # a ray along the head's axis: no side of the head is told
        return 0.0
    disc = qb * qb - 4.0 * qa * qc
    s = (-qb - np.sqrt(disc)) / (2.0 * qa) if disc >= 0 else -qb / (2.0 * qa)
    hit = o2 + s * d2
    return float(np.degrees(abs(np.arctan2(hit[1], hit[0]))))


def turned_round(model: BodyModel, rot: np.ndarray, trans: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The model's front and back swapped where it stands: each limb takes its left-right
    partner's place turned half round about its own axis. The cylinders are symmetric, so the
    model covers the same space; only which limb is left and which right changes (and where
    the joints let the limbs bend: elbows and knees bend one way)."""
    partner = partners(model)
    return rot[partner] @ rotation_z(np.pi), trans[partner].copy()


def partners(model: BodyModel) -> np.ndarray:
    """(L,) index of each limb's left-right partner (``l_upper_arm`` <-> ``r_upper_arm``);
    its own index where it has none (torso, head)."""
    index = {n: i for i, n in enumerate(model.names)}

    def partner(name: str) -> str:
        for a, b in (("l_", "r_"), ("r_", "l_")):
            if name.startswith(a):
                return b + name[len(a):]
        return name

    return np.array([index.get(partner(n), i) for i, n in enumerate(model.names)])


def try_turned_round(model: BodyModel, bands: Bands, rot: np.ndarray, trans: np.ndarray,
                     frame: FrameInput, points: np.ndarray, weights: np.ndarray,
                     config: TrackerConfig) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The turned-round model refined by ``init_refine_iterations`` iterations, where it
    lowers the truncated cost of the person's points by ``facing_min_gain`` of them
    below the current posture refined as long ((rot, trans, gain); None otherwise). Depth alone
    hardly tells front from back; what it tells is where the joints bend: knees and elbows
    bend one way only, so a person squatting, sitting or reaching forward is fitted by the
    model facing the wrong way only with its joints pulled back into their ranges off the
    data. (Judging the postures by how far they pass the joints' ranges instead flipped
    correct tracks on real depth: a right posture passes them by 0.2-0.4 rad from noise.)"""
    total = float(np.sum(weights))
    if total <= 0:
        return None
    refine, cost_of, current = trial_baseline(model, bands, rot, trans, frame, points, weights,
                                               config)
    turned = fit_frame(model, bands, *turned_round(model, rot, trans), frame, refine)
    gain = current - cost_of(turned.rotation, turned.translation)
    if gain < needed_gain(config.facing_min_gain, total, config):
        return None
    return turned.rotation, turned.translation, gain

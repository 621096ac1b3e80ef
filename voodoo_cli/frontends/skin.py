"""Skin-colour front-end: face and hands on the rectified left image (sections III-A, IV-A).

The skin model is a Gaussian in normalised rg chromaticity (``r = R / (R + G + B)``,
``g = G / (R + G + B)``: free of brightness), started from a generic prior and re-estimated from
the pixels of the blobs it accepted, so that it adapts to the person and the light. Skin pixels
are grouped into connected components (blobs); each blob may become the face, the left hand or
the right hand. Labels follow the person: the previous posture's face and hand points, projected
into the image, are matched to the blobs by the Hungarian method on their distance (relative to
a gate in metres at the point's depth), so that hands that cross or rise above the head keep
their labels. Each labelled blob gives a 2D point-to-line relation (the ray through its centre)
and, where stereo depth exists on it, 3D points of its limb.

Every relation's weight is its base weight times a confidence in [0, 1]: how close the blob lies
to its prediction, lower for a blob shared by two labels and for labels guessed from the image
layout alone (no previous posture), so a stray blob never weighs as much as a tracked face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numba
import numpy as np

from voodoo_cli.frontends.config import SkinConfig
from voodoo_cli.frontends.stereo import StereoView
from voodoo_cli.recording.frames import Transform
from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS, LimbPoints, LineRelations

#: Blob labels, and the model point and limb that each one measures.
LABELS: tuple[str, ...] = ("face", "l_hand", "r_hand")
MODEL_POINT: dict[str, str] = {"face": FACE_POINT, "l_hand": HAND_POINTS["l"], "r_hand": HAND_POINTS["r"]}
LIMB: dict[str, str] = {"face": "head", "l_hand": "l_lower_arm", "r_hand": "r_lower_arm"}
#: The model point at the root of each hand's forearm (see :class:`Prediction`).
ROOT_POINT: dict[str, str] = {"l_hand": "l_elbow", "r_hand": "r_elbow"}

_INFEASIBLE = 1e6  # Hungarian cost of a pair outside the gate


def chromaticity(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised ``(r, g)`` (..., 2) float32 and intensity ``(R+G+B)/3`` (...) of (..., 3) RGB."""
    # one contiguous plane per channel: the sums and divisions run on whole planes, not strided
    channels = np.moveaxis(np.asarray(rgb), -1, 0).astype(np.float32, order="C")
    total = channels[0] + channels[1] + channels[2]
    rg = channels[:2] / np.maximum(total, 1.0)
    return np.moveaxis(rg, 0, -1), total / 3.0


@dataclass
class SkinModel:
    """A Gaussian of skin in rg chromaticity: ``mean`` (2,) and ``cov`` (2, 2)."""

    mean: np.ndarray
    cov: np.ndarray

    @classmethod
    def prior(cls, config: SkinConfig) -> "SkinModel":
        sr, sg = config.prior_std_rg
        c = config.prior_corr_rg * sr * sg
        return cls(np.array(config.prior_mean_rg, dtype=np.float64), np.array([[sr * sr, c], [c, sg * sg]]))

    def mahalanobis_sq(self, rg: np.ndarray) -> np.ndarray:
        """(...) squared Mahalanobis distances of (..., 2) chromaticities."""
        (a, b), (_, c) = np.linalg.inv(self.cov)
        dr = rg[..., 0] - rg.dtype.type(self.mean[0])
        dg = rg[..., 1] - rg.dtype.type(self.mean[1])
        return rg.dtype.type(a) * dr * dr + rg.dtype.type(2 * b) * dr * dg + rg.dtype.type(c) * dg * dg

    def adapted(self, samples: np.ndarray, prior: "SkinModel", config: SkinConfig) -> "SkinModel":
        """The model moved towards the statistics of (N, 2) accepted skin chromaticities.

        Exponential forgetting with ``adaptation_rate``; standard deviations stay within
        ``[min_std_scale, max_std_scale]`` times the prior's; a mean that drifted further than
        ``max_drift_sigma`` from the prior (the model followed something that is not skin) gives
        the prior back.
        """
        if len(samples) < 3:
            return self
        a = config.adaptation_rate
        mean = (1 - a) * self.mean + a * samples.mean(axis=0)
        cov = (1 - a) * self.cov + a * np.cov(samples, rowvar=False)
        prior_std = np.sqrt(np.diag(prior.cov))
        std = np.clip(
            np.sqrt(np.diag(cov)), config.min_std_scale * prior_std, config.max_std_scale * prior_std
        )
        corr = np.clip(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), -0.95, 0.95)
        cov = np.array([[std[0] ** 2, corr * std[0] * std[1]], [corr * std[0] * std[1], std[1] ** 2]])
        if float(prior.mahalanobis_sq(mean)) > config.max_drift_sigma**2:
            return SkinModel(prior.mean.copy(), prior.cov.copy())
        return SkinModel(mean, cov)


@numba.njit(cache=True, nogil=True)
def _skin_pixels(rgb, mean_r, mean_g, a, b2, c, threshold_sq, min_intensity):
    """(H, W) uint8: 1 where an (H, W, 3) uint8 pixel's chromaticity lies within the model's
    threshold and it is bright enough. One pass in float32, every operation in the order of
    :func:`chromaticity` and :meth:`SkinModel.mahalanobis_sq` (the same result to the bit)."""
    height, width = rgb.shape[0], rgb.shape[1]
    flat = rgb.reshape(height * width, 3)
    out = np.empty(height * width, dtype=np.uint8)
    one, three = np.float32(1.0), np.float32(3.0)
    for i in range(height * width):  # no branches: the loop runs on vector registers
        red = np.float32(flat[i, 0])
        green = np.float32(flat[i, 1])
        total = red + green + np.float32(flat[i, 2])
        scale = max(total, one)
        dr = red / scale - mean_r
        dg = green / scale - mean_g
        out[i] = (a * dr * dr + b2 * dr * dg + c * dg * dg <= threshold_sq) & (total / three >= min_intensity)
    return out.reshape(height, width)


def skin_pixels(rgb: np.ndarray, model: SkinModel, config: SkinConfig) -> np.ndarray:
    """(H, W) bool: the pixels of an (H, W, 3) uint8 RGB image within ``threshold_sigma`` of the
    model and not darker than ``min_intensity`` (before any morphology)."""
    (a, b), (_, c) = np.linalg.inv(model.cov)
    f32 = np.float32
    return _skin_pixels(np.ascontiguousarray(rgb, dtype=np.uint8), f32(model.mean[0]), f32(model.mean[1]),
                        f32(a), f32(2 * b), f32(c), f32(config.threshold_sigma**2),
                        f32(config.min_intensity)).view(bool)


def skin_mask(rgb: np.ndarray, model: SkinModel, config: SkinConfig) -> np.ndarray:
    """(H, W) bool skin pixels of an (H, W, 3) uint8 RGB image, opened and closed against noise.

    Opening cuts the thin bridges of noise that would join a face to the background; regions
    that are thin all over (an edge-on hand) are kept as found.

    Pixels darker than ``min_intensity`` are never skin: their chromaticity is noise.
    """
    return cleaned_mask(skin_pixels(rgb, model, config).view(np.uint8), config)


def cleaned_mask(raw: np.ndarray, config: SkinConfig) -> np.ndarray:
    """(H, W) bool: the (H, W) uint8 0/1 skin pixels ``raw`` opened and closed, thin regions
    of a blob's size kept (:func:`skin_mask`)."""
    if config.open_px <= 1:
        return raw.astype(bool)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.open_px, config.open_px))
    opened = cv2.morphologyEx(raw, cv2.MORPH_OPEN, kernel)
    mask = cv2.morphologyEx(opened, cv2.MORPH_CLOSE, kernel).astype(bool)
    removed = raw > opened
    if np.count_nonzero(removed) < config.min_blob_area_px:
        # a region restored below lost all of its pixels, at least min_blob_area_px of them
        return mask
    # The opening also wipes out thin regions whole: a hand seen edge-on is two pixels wide.
    # Skin regions of a blob's size that lost every pixel to it come back as they were, where
    # they are two pixels wide over half a blob (not a one-pixel line along an edge).
    two_wide = cv2.morphologyEx(raw, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)).astype(bool)
    if np.count_nonzero(two_wide & removed) < config.min_blob_area_px // 2:
        # the two-wide pixels of a region restored below are all among the removed ones: too
        # few of them, and no region is restored (the components need not be labelled)
        return mask
    count, regions, stats, _ = cv2.connectedComponentsWithStats(raw, connectivity=8)
    survived = np.bincount(regions[opened.astype(bool)], minlength=count) > 0
    thick_enough = np.bincount(regions[two_wide], minlength=count) >= config.min_blob_area_px // 2
    restore = (stats[:, cv2.CC_STAT_AREA] >= config.min_blob_area_px) & ~survived & thick_enough
    restore[0] = False
    return mask | restore[regions] if restore.any() else mask


@dataclass(frozen=True, eq=False)
class Blob:
    """A connected skin region: ``centre`` (2,) (u, v) pixels, ``area`` pixels, its ``component``.

    ``depth_m`` is the median camera depth of its stereo points and ``area_m2`` its area in
    square metres at that depth (both NaN where no depth is known). ``background_share`` is the
    share of its pixels on the session's static background (NaN: no background known).
    """

    centre: np.ndarray
    area: int
    component: int  #: its value in the component image
    box: tuple[int, int, int, int]  #: bounding box x, y, width, height in pixels
    depth_m: float = float("nan")
    area_m2: float = float("nan")
    background_share: float = float("nan")


@numba.njit(cache=True, nogil=True)
def _depth_edge_pixels(depth, step):
    """:func:`depth_edges_reference` in two passes: ``step`` of ``depth``'s dtype, so that the
    comparisons are numpy's (a float32 image is compared in float32)."""
    height, width = depth.shape
    edges = np.zeros((height, width), dtype=np.bool_)
    for r in range(height - 1):  # no branches: the loops run on vector registers
        for c in range(width):
            step_down = abs(depth[r + 1, c] - depth[r, c]) > step
            edges[r, c] |= step_down
            edges[r + 1, c] |= step_down
    for r in range(height):
        for c in range(width - 1):
            step_right = abs(depth[r, c + 1] - depth[r, c]) > step
            edges[r, c] |= step_right
            edges[r, c + 1] |= step_right
    return edges


def _depth_edges(depth: np.ndarray, step_m: float) -> np.ndarray:
    """(H, W) bool: pixels next to a depth step larger than ``step_m`` (NaN neighbours: no step);
    the numba pass of :func:`depth_edges_reference`, the same pixels."""
    if depth.dtype not in (np.float32, np.float64):
        return depth_edges_reference(depth, step_m)
    return _depth_edge_pixels(np.ascontiguousarray(depth), depth.dtype.type(step_m))


def depth_edges_reference(depth: np.ndarray, step_m: float) -> np.ndarray:
    """(H, W) bool: pixels next to a depth step larger than ``step_m`` (NaN neighbours: no step)."""
    edges = np.zeros(depth.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        rows = np.abs(np.diff(depth, axis=0)) > step_m
        cols = np.abs(np.diff(depth, axis=1)) > step_m
    edges[1:] |= rows
    edges[:-1] |= rows
    edges[:, 1:] |= cols
    edges[:, :-1] |= cols
    return edges


def find_blobs(
    mask: np.ndarray, config: SkinConfig, depth: np.ndarray | None = None, k_rect: np.ndarray | None = None,
    background: np.ndarray | None = None,
) -> tuple[np.ndarray, list[Blob]]:
    """Component image (H, W) int32 and the ``max_blobs`` largest blobs, largest first.

    ``depth`` (H, W) rectified camera z in metres (NaN: none) and ``k_rect`` (3, 3) give each
    blob its depth and metric area. Where depth jumps by more than ``depth_gate_m`` between
    neighbours the mask is cut, so that a hand in front of a skin-coloured box is a blob of its own.
    ``background`` (H, W) bool marks pixels of the session's static background: each blob gets
    the share of its pixels that lie there.
    """
    if depth is not None:
        mask = mask & ~_depth_edges(depth, config.depth_gate_m)
    _, components, stats, centroids = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    largest = np.argsort(-areas, kind="stable")[: config.max_blobs]
    order = [i for i in largest if areas[i] >= config.min_blob_area_px]
    blobs = []
    for i in order:
        x, y, w, h = stats[1 + i, :4]
        window = (slice(y, y + h), slice(x, x + w))
        share = float("nan")
        if background is not None:
            share = np.count_nonzero(background[window][components[window] == 1 + i]) / areas[i]
        z = float("nan")
        if depth is not None:
            inside = depth[window][components[window] == 1 + i]
            inside = inside[np.isfinite(inside)]
            z = float(np.median(inside)) if len(inside) >= max(3, areas[i] // 4) else z
        area_m2 = areas[i] * z * z / (k_rect[0, 0] * k_rect[1, 1]) if k_rect is not None else float("nan")
        box = tuple(int(v) for v in stats[1 + i, :4])
        blobs.append(Blob(centroids[1 + i].copy(), int(areas[i]), 1 + int(i), box, z, float(area_m2), share))
    return components, blobs


@dataclass(frozen=True)
class Prediction:
    """Where a label is expected: ``centre`` (2,) pixels, ``gate_px``, ``expected_area_px``, and
    its camera depth ``depth_m`` (NaN where unknown). ``root`` (2,) pixels, for a hand, is where
    its elbow is (None: unknown): hands that met in a clap part again each on its own
    forearm's side, which their own last positions, one place for both, cannot tell."""

    centre: np.ndarray
    gate_px: float
    expected_area_px: float
    depth_m: float = float("nan")
    root: np.ndarray | None = None


@dataclass(frozen=True)
class LabelledBlob:
    """A blob taken as one label, with the confidence in [0, 1] that scales its weights."""

    label: str
    blob: Blob
    confidence: float


def _area_m2(label: str, config: SkinConfig) -> float:
    return config.face_area_m2 if label == "face" else config.hand_area_m2


def project_predictions(
    previous_points: dict[str, np.ndarray],
    k_rect: np.ndarray,
    rect_from_world: Transform,
    config: SkinConfig,
) -> dict[str, Prediction]:
    """Predictions of the labels whose model point is in ``previous_points`` (world, (3,) each).

    ``k_rect`` (3, 3) are the intrinsics and ``rect_from_world`` the pose of the rectified left
    camera. Points behind (or almost at) the camera give no prediction.
    """
    labels = [label for label in LABELS if MODEL_POINT[label] in previous_points]
    if not labels:
        return {}
    world = np.array([np.asarray(previous_points[MODEL_POINT[label]], dtype=np.float64) for label in labels])
    roots = [ROOT_POINT.get(label) for label in labels]
    known_root = [r is not None and r in previous_points for r in roots]
    root_world = np.array([np.asarray(previous_points[r], dtype=np.float64) if k else w
                           for r, k, w in zip(roots, known_root, world)]).reshape(-1, 3)
    cam = rect_from_world.apply(np.concatenate([world, root_world]))
    z = cam[:, 2]
    fx, fy = k_rect[0, 0], k_rect[1, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        pixels = (cam @ k_rect.T)[:, :2] / z[:, None]
    n = len(labels)
    return {
        label: Prediction(pixels[i], config.gate_m * fx / z[i], _area_m2(label, config) * fx * fy / z[i] ** 2,
                          float(z[i]), pixels[n + i] if known_root[i] and z[n + i] > 0.1 else None)
        for i, label in enumerate(labels)
        if z[i] > 0.1
    }


def _plausible(blob: Blob, label: str, config: SkinConfig, prediction: Prediction | None = None) -> bool:
    """Whether the blob's size fits the label: in square metres where its depth is known, else
    in pixels at the predicted depth (no prediction, no depth: anything fits); and whether its
    depth lies within ``depth_gate_m`` of the predicted one."""
    if np.isfinite(blob.area_m2):
        ratio = blob.area_m2 / _area_m2(label, config)
    elif prediction is not None:
        ratio = blob.area / max(prediction.expected_area_px, 1.0)
    else:
        return True
    size_fits = 1.0 / config.size_tolerance <= ratio <= config.size_tolerance
    depth_off = prediction is not None and abs(blob.depth_m - prediction.depth_m) > config.depth_gate_m
    return size_fits and not depth_off


def assign_labels(
    blobs: list[Blob], predictions: dict[str, Prediction], config: SkinConfig,
    last_own: dict[str, np.ndarray] | None = None,
) -> dict[str, LabelledBlob]:
    """Labels of blobs by Hungarian matching on ``(distance / gate)^2`` to the predictions.

    A pair further than the gate apart, whose blob size is implausible for the label, or whose
    blob depth (where stereo gives one) is off the predicted depth, is infeasible; a label may
    stay unassigned at cost 1 (so a second person's face far from the predicted one is left
    out). A label left without a blob shares the blob of another label where both predictions
    lie within ``share_gates`` gates of each other and of the blob: the two merged into one skin
    region (hands that touch in a clap, a hand in front of the face). Confidence
    ``1 - (distance / gate)^2``, times ``shared_confidence`` for a shared blob.

    ``last_own`` (label -> (2,) pixels): where each label's own blob (not shared) was seen
    lately. Skin regions merge by moving together, so a label whose own blob was lately further
    than ``share_gates`` gates from the blob's box does not share it: its blob is hidden or too
    small to be found, and a posture whose hand drifted onto the other hand would otherwise be
    held there by the other hand's blob.
    """
    labels = [label for label in LABELS if label in predictions]
    if not labels or not blobs:
        return {}
    centres = np.array([b.centre for b in blobs])  # (B, 2)
    predicted = np.array([predictions[label].centre for label in labels])  # (L, 2)
    gates = np.array([predictions[label].gate_px for label in labels])  # (L,)
    normalised = np.linalg.norm(predicted[:, None, :] - centres[None, :, :], axis=-1) / gates[:, None]
    sizes_fit = np.array([[_plausible(b, lb, config, predictions[lb]) for b in blobs] for lb in labels])
    feasible = (normalised <= 1.0) & sizes_fit
    extra = np.zeros_like(normalised)
    if config.root_weight > 0 and all(predictions[lb].root is not None for lb in labels if lb != "face"):
        # On the side of the own forearm: decides between hands whose own predictions coincide
        # (counted from the nearest blob, so that it only ranks the pairs of a row).
        hand = np.array([lb != "face" for lb in labels])
        roots = np.array([predictions[lb].root if lb != "face" else predictions[lb].centre for lb in labels])
        to_root = (np.linalg.norm(roots[:, None, :] - centres[None, :, :], axis=-1) / gates[:, None]) ** 2
        to_root = to_root - np.min(np.where(feasible, to_root, np.inf), axis=1, initial=np.inf, keepdims=True)
        extra = np.where(hand[:, None] & feasible, config.root_weight * to_root, 0.0)
    cost = np.where(feasible, normalised**2 + extra, _INFEASIBLE)
    # leaving a label out costs as much as its worst feasible pair's own-forearm term more
    unassigned = np.ones((len(labels), len(labels))) + np.max(extra, axis=1, keepdims=True)
    from scipy.optimize import linear_sum_assignment  # here: scipy.optimize costs tof-only runs 0.15 s to import

    rows, cols = linear_sum_assignment(np.hstack([cost, unassigned]))
    result: dict[str, LabelledBlob] = {}
    column: dict[str, int] = {}
    for row, col in zip(rows, cols):
        if col < len(blobs) and feasible[row, col]:
            confidence = float(1.0 - normalised[row, col] ** 2)
            result[labels[row]] = LabelledBlob(labels[row], blobs[col], confidence)
            column[labels[row]] = col
    for row, label in enumerate(labels):
        if label in result:
            continue
        reach = config.share_gates * predictions[label].gate_px
        own = (last_own or {}).get(label)
        owners = [
            (normalised[row, col], col)
            for owner, col in column.items()
            if normalised[row, col] <= config.share_gates
            and np.linalg.norm(predictions[label].centre - predictions[owner].centre) <= reach
            and (own is None or _distance_to_box(own, blobs[col].box) <= reach)
        ]
        if owners:
            distance, col = min(owners)
            confidence = config.shared_confidence * (1.0 - distance**2)
            result[label] = LabelledBlob(label, blobs[col], float(confidence))
    return result


def _distance_to_box(point: np.ndarray, box: tuple[int, int, int, int]) -> float:
    """Pixels from ``point`` (2,) (u, v) to the box ``(x, y, w, h)`` (0 inside it)."""
    x, y, w, h = box
    du = max(x - point[0], 0.0, point[0] - (x + w - 1))
    dv = max(y - point[1], 0.0, point[1] - (y + h - 1))
    return float(np.hypot(du, dv))


def _face_depth(face: Blob, k_rect: np.ndarray, config: SkinConfig) -> float:
    """Camera depth of a face blob: from stereo, else from its size."""
    if np.isfinite(face.depth_m):
        return face.depth_m
    return float(np.sqrt(config.face_area_m2 * k_rect[0, 0] * k_rect[1, 1] / face.area))


def _hands_of(face: Blob, blobs: list[Blob], k_rect: np.ndarray, config: SkinConfig) -> list[Blob]:
    """Blobs that could be the hands of a person with this face, largest first.

    A hand lies below the face centre, within ``reach_m`` of it (in pixels at the depth the
    face's size implies), near the face's depth where stereo gives both, and has a hand's size
    relative to the face (the same depth) or in metres.
    """
    fx = k_rect[0, 0]
    reach_px = config.reach_m * fx / _face_depth(face, k_rect, config)
    expected_ratio = config.hand_area_m2 / config.face_area_m2
    hands = []
    for b in blobs:
        ratio = b.area / face.area / expected_ratio
        if (
            b is not face
            and b.centre[1] > face.centre[1]
            and np.linalg.norm(b.centre - face.centre) <= reach_px
            and 1.0 / config.size_tolerance <= ratio <= config.size_tolerance
            and _plausible(b, "l_hand", config)
            and not abs(b.depth_m - face.depth_m) > config.depth_gate_m
        ):
            hands.append(b)
    return hands


def layout_labels(blobs: list[Blob], k_rect: np.ndarray, config: SkinConfig) -> dict[str, LabelledBlob]:
    """Labels guessed from the image alone, when nothing predicts where face and hands are.

    The face is the blob of a face's size (in metres, where stereo gives blob depths), within
    ``person_range_m`` of the camera, with the most hand-like blobs around it
    (:func:`_hands_of`), the larger on a tie: a skin-coloured box has no hands. Where the 3D
    data reach the image, a face they can check (a blob with a depth) is preferred to one they
    cannot, and one off the static background (it moved in the session) to one on it: both
    stay candidates, since a person who stood still all session is background too. Of its two
    largest hands, the leftmost in the image is the person's right hand (a person facing the
    camera). Every guess has ``unpredicted_confidence``: the tracker's first postures correct it.
    """
    best = None
    near, far = config.person_range_m
    faces = (
        b for b in blobs if _plausible(b, "face", config) and near <= _face_depth(b, k_rect, config) <= far
    )
    checked = any(np.isfinite(b.depth_m) for b in blobs)
    for face in faces:
        hands = _hands_of(face, blobs, k_rect, config)[:2]
        rank = (checked and bool(np.isfinite(face.depth_m)),
                not face.background_share > config.max_background_share, len(hands))
        if best is None or rank > best[0]:
            best = (rank, face, hands)
    if best is None:
        return {}
    _, face, hands = best
    conf = config.unpredicted_confidence
    result = {"face": LabelledBlob("face", face, conf)}
    below = sorted(hands, key=lambda b: b.centre[0])
    if len(below) == 2:
        result["r_hand"] = LabelledBlob("r_hand", below[0], conf)
        result["l_hand"] = LabelledBlob("l_hand", below[1], conf)
    elif len(below) == 1:
        side = "r_hand" if below[0].centre[0] < face.centre[0] else "l_hand"
        result[side] = LabelledBlob(side, below[0], conf)
    return result


@dataclass(frozen=True, eq=False)
class SkinFeature:
    """The image region that measures one label: its pixels and their centre.

    ``pixels`` (M, 2) int (row v, column u); ``centre`` (2,) (u, v) their mean. A blob shared by
    several labels is split between them (:func:`_split`), so that a hand in front of the face or
    two clapping hands give each label its own side of the blob.
    """

    label: str
    blob: Blob
    confidence: float
    pixels: np.ndarray
    centre: np.ndarray


def _split(pixels: np.ndarray, centres: np.ndarray, iterations: int = 8) -> np.ndarray:
    """(M,) index of the part of each pixel (M, 2): k-means started at the predicted centres (K, 2).

    The predictions lag the hands by a frame; a few k-means steps move the parts onto the two
    lobes of the merged region while the start keeps each part's label.
    """
    for _ in range(iterations):
        nearest = np.argmin(np.linalg.norm(pixels[:, None, :] - centres[None], axis=-1), axis=1)
        counts = np.bincount(nearest, minlength=len(centres))
        sums = np.stack(
            [np.bincount(nearest, weights=pixels[:, i], minlength=len(centres)) for i in (0, 1)], axis=1
        )
        centres = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
    return np.argmin(np.linalg.norm(pixels[:, None, :] - centres[None], axis=-1), axis=1)


def _separable(predictions: list[Prediction], config: SkinConfig) -> bool:
    centres = np.array([p.centre for p in predictions])
    apart = np.linalg.norm(centres[:, None] - centres[None], axis=-1)[np.triu_indices(len(centres), 1)]
    return bool(apart.min() >= config.split_min_gates * min(p.gate_px for p in predictions))


def skin_features(
    labelled: dict[str, LabelledBlob],
    components: np.ndarray,
    predictions: dict[str, Prediction],
    config: SkinConfig,
) -> dict[str, SkinFeature]:
    """The region of every labelled blob, by label.

    A blob shared by several labels is split between them where their predictions lie at least
    ``split_min_gates`` gates apart; closer predictions cannot tell the lobes apart (clapping
    hands that overlap in the image), so each label then measures the whole blob.
    """
    by_blob: dict[int, list[LabelledBlob]] = {}
    for item in labelled.values():
        by_blob.setdefault(item.blob.component, []).append(item)
    features = {}
    for component, items in by_blob.items():
        x, y, w, h = items[0].blob.box
        pixels = np.argwhere(components[y : y + h, x : x + w] == component) + (y, x)  # (M, 2) rows, columns
        if len(items) == 1 or any(item.label not in predictions for item in items) or not _separable(
            [predictions[item.label] for item in items], config
        ):
            parts = [pixels] * len(items)
        else:
            centres = np.array([predictions[item.label].centre[::-1] for item in items])  # (K, 2) v, u
            nearest = _split(pixels.astype(np.float64), centres)
            parts = [pixels[nearest == i] for i in range(len(items))]
        for item, part in zip(items, parts):
            if len(part):
                features[item.label] = SkinFeature(item.label, item.blob, item.confidence, part,
                                                   part[:, ::-1].mean(axis=0))
    return features


def _self_predictions(features: dict[str, SkinFeature], fx: float, fy: float, config: SkinConfig
                      ) -> dict[str, Prediction]:
    """Predictions for the next frame from this frame's labels, at the blob's stereo depth or
    else the depth its size implies."""
    predictions = {}
    for label, item in features.items():
        area = len(item.pixels)
        z = item.blob.depth_m
        if not np.isfinite(z):
            z = np.sqrt(_area_m2(label, config) * fx * fy / max(area, 1))
        predictions[label] = Prediction(item.centre, config.gate_m * fx / z, float(area), float(z))
    return predictions


@dataclass
class SkinObservation:
    """One frame's result: the labelled regions, the component image (H, W) and skin mask (H, W)."""

    features: dict[str, SkinFeature]
    components: np.ndarray
    mask: np.ndarray


@dataclass
class SkinTracker:
    """The skin-colour tracker's state over frames: the adapted model and its last labels."""

    config: SkinConfig
    prior: SkinModel = field(init=False)
    model: SkinModel = field(init=False)  #: the adapted model, the prior at first
    _last: dict[str, Prediction] = field(default_factory=dict, init=False, repr=False)
    #: Frames since the posture last confirmed each label (labels it never confirmed: absent).
    _unconfirmed: dict[str, int] = field(default_factory=dict, init=False, repr=False)
    #: Each label's last own (unshared) region: its centre (2,) pixels and the frames since.
    _own: dict[str, tuple[np.ndarray, int]] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self.prior = SkinModel.prior(self.config)
        self.model = SkinModel.prior(self.config)

    def observe(
        self,
        rgb_rect: np.ndarray,
        k_rect: np.ndarray,
        rect_from_world: Transform,
        previous_points: dict[str, np.ndarray] | None,
        depth_rect: np.ndarray | None = None,
        background_rect: np.ndarray | None = None,
    ) -> SkinObservation:
        """Segment, label and adapt on one rectified left image (H, W, 3) uint8.

        Labels come from the projected ``previous_points`` where given, else from this tracker's
        own labels of the last frame, else from the image layout. A label the posture no longer
        finds follows this tracker's own last position, at ``own_track_confidence``, for at most
        ``own_track_frames`` frames after the posture last confirmed it.
        ``depth_rect`` (H, W) camera z of the same pixels (NaN: none), where stereo runs, rules
        out blobs at the wrong depth or of the wrong size in metres (skin-coloured boxes or doors
        behind the person); ``background_rect`` (H, W) bool, the pixels of the session's static
        background, ranks a face guessed there below one that moved (:func:`layout_labels`).
        """
        mask = skin_mask(rgb_rect, self.model, self.config)
        components, blobs = find_blobs(mask, self.config, depth_rect, k_rect, background_rect)
        predictions = (
            project_predictions(previous_points, k_rect, rect_from_world, self.config)
            if previous_points
            else self._last
        )
        unconfirmed: dict[str, int] = {}
        if predictions:
            labelled = assign_labels(blobs, predictions, self.config, {k: c for k, (c, _) in self._own.items()})
            if previous_points:
                unconfirmed = {label: 0 for label in labelled}
                # The posture lost a feature it had lately confirmed: follow it on the blobs
                # left over, less surely and for a while, so that its ray can pull it back.
                lost = {
                    k: p for k, p in self._last.items()
                    if k not in labelled and self._unconfirmed.get(k, self.config.own_track_frames)
                    < self.config.own_track_frames
                }
                taken = {id(v.blob) for v in labelled.values()}
                free = [b for b in blobs if id(b) not in taken]
                for label, item in (assign_labels(free, lost, self.config) if lost else {}).items():
                    confidence = item.confidence * self.config.own_track_confidence
                    labelled[label] = LabelledBlob(label, item.blob, confidence)
                    predictions = {**predictions, label: lost[label]}
                    unconfirmed[label] = self._unconfirmed[label] + 1
        else:
            labelled = layout_labels(blobs, k_rect, self.config)
        labelled = {k: v for k, v in labelled.items() if v.confidence >= self.config.min_confidence}
        features = skin_features(labelled, components, predictions, self.config)
        self._last = _self_predictions(features, k_rect[0, 0], k_rect[1, 1], self.config)
        self._unconfirmed = {k: v for k, v in unconfirmed.items() if k in features}
        self._own = self._own_regions(features)
        accepted = [f.pixels for f in features.values() if f.confidence >= self.config.accept_confidence]
        if accepted:
            rows, cols = np.concatenate(accepted).T
            rg, _ = chromaticity(rgb_rect[rows, cols])
            self.model = self.model.adapted(rg.astype(np.float64), self.prior, self.config)
        return SkinObservation(features, components, mask)

    def _own_regions(self, features: dict[str, SkinFeature]) -> dict[str, tuple[np.ndarray, int]]:
        """``_own`` after this frame: a label alone on its blob is seen here; the others' last
        own regions age, and are forgotten after ``own_track_frames`` frames."""
        per_blob: dict[int, int] = {}
        for f in features.values():
            per_blob[f.blob.component] = per_blob.get(f.blob.component, 0) + 1
        own = {k: (c, age + 1) for k, (c, age) in self._own.items() if age + 1 < self.config.own_track_frames}
        own.update({k: (f.centre, 0) for k, f in features.items() if per_blob[f.blob.component] == 1})
        return own


def line_relations(
    features: dict[str, SkinFeature],
    k_rect: np.ndarray,
    world_from_rect: Transform,
    config: SkinConfig,
) -> LineRelations | None:
    """Rays through the regions' centres from the camera centre, for the labels' model points."""
    if not features:
        return None
    items = [features[label] for label in LABELS if label in features]
    pixels = np.array([item.centre for item in items])
    rays_rect = np.column_stack([(pixels - k_rect[:2, 2]) / np.diag(k_rect)[:2], np.ones(len(items))])
    directions = rays_rect @ world_from_rect.rotation.T
    origins = np.broadcast_to(world_from_rect.translation, directions.shape)
    base = np.array([config.face_weight if it.label == "face" else config.hand_weight for it in items])
    weights = base * np.array([it.confidence for it in items])
    names = [MODEL_POINT[it.label] for it in items]
    return LineRelations.make(names, origins, directions, weights, source="skin2d")


def limb_points(
    observation: SkinObservation, stereo: StereoView, config: SkinConfig
) -> list[LimbPoints]:
    """The ``stereo`` view's world points on each labelled region, by limb.

    The region is eroded first (its rim mixes in background disparities) and points further than
    ``max_point_spread_m`` from the blob's median point are dropped.
    """
    result = []
    size = 2 * config.erode_px + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    for label in LABELS:
        item = observation.features.get(label)
        if item is None:
            continue
        # the region's box widened by the erosion's reach: every pixel of the region erodes as in
        # the whole image (the window's edges lie off the region or on the image's edges)
        height, width = observation.components.shape
        rows, cols = item.pixels[:, 0], item.pixels[:, 1]
        row0, col0 = max(int(rows.min()) - config.erode_px, 0), max(int(cols.min()) - config.erode_px, 0)
        row1 = min(int(rows.max()) + config.erode_px + 1, height)
        col1 = min(int(cols.max()) + config.erode_px + 1, width)
        inside = np.zeros((row1 - row0, col1 - col0), dtype=np.uint8)
        inside[rows - row0, cols - col0] = 1
        if config.erode_px > 0:
            inside = cv2.erode(inside, kernel)
        v, u = np.nonzero(inside)
        points = stereo.points_at((v + row0).astype(np.int64) * width + (u + col0))
        if len(points) == 0:
            continue
        median = np.median(points, axis=0)
        points = points[np.linalg.norm(points - median, axis=1) <= config.max_point_spread_m]
        result.append(
            LimbPoints.make(LIMB[label], points, config.limb_point_weight * item.confidence, source="skin3d")
        )
    return result

"""Fusion of the sensors before the tracker sees them: each checked against the most accurate.

- Stereo points are weighed by the stereo error model (``sensor_model``) and checked against
  the ToF image of the same frame: a stereo point seen from the ToF camera lies on the ray of
  one ToF pixel. With ``tof_fill_only`` (the default) stereo fills in only where the ToF has no
  return within ``tof_cover_px`` pixels (outside its view, dark or glancing surfaces; not the gaps
  its edge filter leaves along silhouettes): where both see, the ToF point measures
  the same surface several times better, and the stereo point adds its matching errors (the
  fattened silhouettes of hands in front of the chest) more than it adds information.
  Otherwise, where that pixel has a return and the stereo point lies in front of or behind
  it by more than ``tof_conflict_sigmas`` combined sigmas of both sensors, the two contradict
  each other and the stereo point (the less accurate) is dropped. In front of the ToF surface
  is free space the ToF saw through; behind it is a surface the ToF camera, a few centimetres
  from the stereo head, could not see past. Where the ToF has no return there, no verdict.
  Stereo points in front of the ToF background (projected the same way) are points on the body.
- Skin rays (2D point-to-line relations) are checked against the 3D data along them: the
  point a ray pulls its model point to is the ray's closest approach to that point in the
  last posture; the data along the ray are the ToF surface at that point's pixel (else the
  blob's stereo depth). Where the two lie further apart than ``skin.ray_support_m``, the ray
  would pull the limb off the data (a wrong label, a hand hidden behind something, the model
  far off), and it weighs ``(ray_support_m / distance)^2`` of its weight.
- Skin blobs are checked against the ToF image before they are labelled: the ToF surface is
  drawn into the rectified left image (:func:`tof_in_rectified`), which gives the blobs a depth
  where stereo has none (the image border, textureless skin) and says which pixels are the
  session's static background. A face guessed on static background ranks below one that moved
  (``skin.layout_labels``); it is not ruled out, since a person who stood still all session is
  background too.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from voodoo_cli.frontends.background import BackgroundModel
from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.frontends.sensor_model import point_weights, stereo_sigma
from voodoo_cli.frontends.stereo import StereoView, rectified_intrinsics
from voodoo_cli.frontends.tof import TofView, ray_grid
from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints, LimbPoints, LineRelations


@numba.njit(cache=True, nogil=True)
def _pixel(x, y, z, rotation, translation, k, d, width, height):
    """ToF camera depth of one world point and the flat row-major index of the pixel it falls
    on (-1: outside the image or behind the camera). ``rotation``, ``translation``: camera <-
    world; ``k`` (3, 3); ``d`` (8,) k1 k2 p1 p2 k3 k4 k5 k6 (plumb_bob or rational_polynomial,
    OpenCV's forward model; zeros: a pinhole)."""
    cx = rotation[0, 0] * x + rotation[0, 1] * y + rotation[0, 2] * z + translation[0]
    cy = rotation[1, 0] * x + rotation[1, 1] * y + rotation[1, 2] * z + translation[1]
    cz = rotation[2, 0] * x + rotation[2, 1] * y + rotation[2, 2] * z + translation[2]
    if cz <= 1e-6:
        return cz, -1
    xn, yn = cx / cz, cy / cz
    r2 = xn * xn + yn * yn
    radial = (1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) / (1.0 + r2 * (d[5] + r2 * (d[6] + r2 * d[7])))
    xd = xn * radial + 2.0 * d[2] * xn * yn + d[3] * (r2 + 2.0 * xn * xn)
    yd = yn * radial + d[2] * (r2 + 2.0 * yn * yn) + 2.0 * d[3] * xn * yn
    u = k[0, 0] * xd + k[0, 1] * yd + k[0, 2] + 0.5  # half a pixel on: truncation rounds
    v = k[1, 1] * yd + k[1, 2] + 0.5
    if not (0.0 <= u < width and 0.0 <= v < height):
        return cz, -1
    return cz, int(v) * width + int(u)


@numba.njit(cache=True, nogil=True)
def _project(points, rotation, translation, k, d, width, height):
    """(N,) ToF depths and flat pixel indices (-1: outside) of (N, 3) world points."""
    n = points.shape[0]
    depth = np.empty(n)
    index = np.empty(n, dtype=np.int64)
    for i in range(n):
        depth[i], index[i] = _pixel(points[i, 0], points[i, 1], points[i, 2], rotation, translation, k, d,
                                    width, height)
    return depth, index


@numba.njit(cache=True, nogil=True)
def _classify_stereo(points, variance, rotation, translation, k, d, width, height, tof_depth, tof_valid,
                     tof_accuracy, tof_noise_per_m, conflict_sigmas, back_depth, back_noise, body_sigmas,
                     tof_covered):
    """(N,) int8 per stereo point: 0 free, 1 on the body (in front of the ToF background), 2 in
    conflict with the ToF surface at its pixel (see the module's docstring), 3 on a ToF pixel
    that ``tof_covered`` (flat, or empty: none) marks. ``variance`` (N,) the stereo depth
    variances; ``back_depth`` empty: no background."""
    n = points.shape[0]
    codes = np.zeros(n, dtype=np.int8)
    background = back_depth.shape[0] > 0
    for i in range(n):
        z, j = _pixel(points[i, 0], points[i, 1], points[i, 2], rotation, translation, k, d, width, height)
        if j < 0:
            continue
        if tof_covered.shape[0] > 0 and tof_covered[j]:
            codes[i] = 3
            continue
        if tof_valid[j]:
            noise = tof_noise_per_m * tof_depth[j]
            off = z - tof_depth[j]
            if off * off > conflict_sigmas**2 * (variance[i] + tof_accuracy**2 + noise * noise):
                codes[i] = 2
                continue
        if background and back_depth[j] == back_depth[j]:  # not NaN
            margin = body_sigmas * np.sqrt(variance[i] + back_noise[j] * back_noise[j])
            if z < back_depth[j] - margin:
                codes[i] = 1
    return codes


def _camera_args(tof: TofView) -> tuple:
    """The ToF camera as the kernels take it: camera <- world, k, d padded to 8, width, height."""
    camera = tof.image.camera
    d = np.zeros(8)
    coefficients = np.asarray(camera.d, dtype=np.float64).ravel()[:8]
    d[: len(coefficients)] = coefficients
    inverse = tof.world_from_camera.inverse()
    height, width = tof.image.depth.shape
    return (np.ascontiguousarray(inverse.rotation), np.ascontiguousarray(inverse.translation),
            np.ascontiguousarray(camera.k, dtype=np.float64), d, width, height)


@dataclass(frozen=True)
class RectifiedTof:
    """The ToF surface as the rectified left camera sees it: ``depth`` (H, W) its camera z in
    metres (NaN: no ToF return drawn there) and ``background`` (H, W) bool, pixels where the
    nearest ToF surface is the session's static background (all False without a background)."""

    depth: np.ndarray
    background: np.ndarray


def tof_in_rectified(tof: TofView, rect_from_world: Transform, k_rect: np.ndarray,
                     shape: tuple[int, int]) -> RectifiedTof:
    """Draw the ToF view's valid pixels into the rectified left image of ``shape`` (H, W).

    Each ToF pixel covers a square of about the ratio of the focal lengths in the rectified
    image (the cameras sit centimetres apart, so depths barely change the footprint); where
    several ToF points fall on one pixel the nearest is kept, as a camera would see it.
    """
    world_from_tof = tof.world_from_camera
    rect_from_tof = Transform(rect_from_world.rotation @ world_from_tof.rotation,
                              rect_from_world.apply(world_from_tof.translation))
    ratio = k_rect[0, 0] / float(np.asarray(tof.image.camera.k)[0, 0])
    reach = max(0, int(np.ceil(ratio / 2.0 - 0.5)))
    rays = ray_grid(tof.image.camera, tof.image.depth.shape)
    foreground = tof.foreground if tof.foreground is not None else np.zeros((0, 0), dtype=bool)
    depth, background = _splat(rays, tof.image.depth, tof.valid, foreground,
                               np.ascontiguousarray(rect_from_tof.rotation),
                               np.ascontiguousarray(rect_from_tof.translation),
                               np.ascontiguousarray(k_rect, dtype=np.float64), shape[0], shape[1], reach)
    return RectifiedTof(depth, background)


@numba.njit(cache=True, nogil=True)
def _splat(rays, depth, valid, foreground, rotation, translation, k, height, width, reach):
    """The z-buffer of :func:`tof_in_rectified`: (height, width) float32 depth (NaN: none) and
    bool background of the ToF pixels (``rays`` (h, w, 2) normalised, ``depth`` (h, w),
    ``valid`` (h, w)); ``foreground`` (h, w), or (0, 0) without a background; ``rotation``,
    ``translation``: rectified <- ToF camera; ``reach``: the footprint's half width in pixels."""
    out = np.full((height, width), np.inf)
    label = np.zeros((height, width), dtype=np.bool_)
    known = foreground.shape[0] > 0
    for v in range(depth.shape[0]):
        for u in range(depth.shape[1]):
            if not valid[v, u]:
                continue
            z = depth[v, u]
            x, y = rays[v, u, 0] * z, rays[v, u, 1] * z
            cx = rotation[0, 0] * x + rotation[0, 1] * y + rotation[0, 2] * z + translation[0]
            cy = rotation[1, 0] * x + rotation[1, 1] * y + rotation[1, 2] * z + translation[1]
            cz = rotation[2, 0] * x + rotation[2, 1] * y + rotation[2, 2] * z + translation[2]
            if cz <= 1e-3:
                continue
            col = int(np.rint(k[0, 0] * cx / cz + k[0, 2]))
            row = int(np.rint(k[1, 1] * cy / cz + k[1, 2]))
            room = known and not foreground[v, u]
            for r in range(max(row - reach, 0), min(row + reach + 1, height)):
                for c in range(max(col - reach, 0), min(col + reach + 1, width)):
                    if cz < out[r, c]:
                        out[r, c] = cz
                        label[r, c] = room
    result = np.full((height, width), np.nan, dtype=np.float32)
    for r in range(height):
        for c in range(width):
            if out[r, c] < np.inf:
                result[r, c] = out[r, c]
    return result, label


def tof_coverage(valid: np.ndarray, cover_px: int) -> np.ndarray:
    """(H, W) bool: the ToF pixels with a return within ``cover_px`` pixels. The gaps the ToF's
    edge filter leaves along silhouettes are covered: there stereo is at its worst (matching
    windows straddle the edge and fatten the nearer surface), and the ToF saw both sides."""
    if cover_px <= 0:
        return valid
    size = 2 * cover_px + 1
    return cv2.dilate(valid.astype(np.uint8), np.ones((size, size), np.uint8)).astype(bool)


def stereo_sigmas(points: np.ndarray, world_from_rect: Transform, left: CameraModel, right: CameraModel,
                  config: FrontendConfig) -> np.ndarray:
    """(N,) stereo depth errors (metres) of (N, 3) world points of the rectified left camera."""
    z = (np.asarray(points, dtype=np.float64) - world_from_rect.translation) @ world_from_rect.rotation[:, 2]
    return stereo_sigma(z, rectified_intrinsics(left)[0, 0], right.baseline, config.stereo)


def stereo_limb_points(items: list[LimbPoints], world_from_rect: Transform, left: CameraModel,
                       right: CameraModel, config: FrontendConfig) -> list[LimbPoints]:
    """Stereo points of labelled skin blobs with their weights times the stereo error model's."""
    return [LimbPoints.make(item.limb, item.points, item.weights * point_weights(
        stereo_sigmas(item.points, world_from_rect, left, right, config), config.tof), item.source)
        for item in items]


def stereo_measurements(view: StereoView, world_from_rect: Transform, left: CameraModel, right: CameraModel,
                        tof: TofView | None, background: BackgroundModel | None, config: FrontendConfig
                        ) -> tuple[FreePoints, BodyPoints | None]:
    """The view's points weighted by the stereo error model, those contradicting the ToF image
    dropped, those in front of the ToF background as points on the body (None: no ToF)."""
    points = view.points
    sigma = stereo_sigma(view.depth.ravel()[view.index], rectified_intrinsics(left)[0, 0], right.baseline,
                         config.stereo)
    weights = point_weights(sigma, config.tof)
    if tof is None:
        return FreePoints.make(points, weights, source="stereo"), None
    use_background = tof.foreground is not None and background is not None
    empty = np.zeros(0, dtype=np.float32)
    codes = _classify_stereo(
        np.ascontiguousarray(points), sigma * sigma, *_camera_args(tof),
        tof.image.depth.ravel(), tof.valid.ravel(), config.tof.accuracy_m, config.tof.noise_at_2m_m / 2.0,
        config.stereo.tof_conflict_sigmas, background.depth.ravel() if use_background else empty,
        background.noise.ravel() if use_background else empty, config.background.sigmas,
        tof_coverage(tof.valid, config.stereo.tof_cover_px).ravel() if config.stereo.tof_fill_only else
        np.zeros(0, dtype=np.bool_))
    free = np.flatnonzero(codes == 0)
    free_points = FreePoints.make(points.take(free, axis=0), weights[free], source="stereo")
    if not use_background:
        return free_points, None
    body = np.flatnonzero(codes == 1)
    return free_points, BodyPoints.make(points.take(body, axis=0), weights[body], source="stereo")


def supported_rays(lines: LineRelations, previous_points: dict[str, np.ndarray] | None,
                   tof: TofView | None, blob_depth: np.ndarray, optical_axis: np.ndarray,
                   config: FrontendConfig) -> LineRelations:
    """``lines`` with each ray's weight reduced where the 3D data along it lie far from the
    point it pulls its model point to (see the module's docstring).

    ``blob_depth`` (N,) the stereo depth (rectified z, metres, NaN: none) of each ray's blob;
    ``optical_axis`` (3,) the rectified camera's z axis in world. Without a last posture, or
    without any 3D data along a ray, the ray keeps its weight.
    """
    if not previous_points:
        return lines
    n = len(lines.model_points)
    known = np.array([name in previous_points for name in lines.model_points])
    model = np.array([previous_points.get(name, np.zeros(3)) for name in lines.model_points]).reshape(n, 3)
    along = np.einsum("ij,ij->i", model - lines.origins, lines.directions)
    pulled = lines.origins + along[:, None] * lines.directions  # closest approach to the model point
    cosine = lines.directions @ optical_axis
    with np.errstate(invalid="ignore", divide="ignore"):
        data = lines.origins + (blob_depth / cosine)[:, None] * lines.directions
    if tof is not None:
        _, flat = _project(np.ascontiguousarray(pulled), *_camera_args(tof))
        seen = (flat >= 0) & tof.valid.ravel()[np.maximum(flat, 0)]
        if np.any(seen):
            rays = ray_grid(tof.image.camera, tof.image.depth.shape).reshape(-1, 2)[flat[seen]]
            depth = tof.image.depth.ravel()[flat[seen]].astype(np.float64)
            cam = np.column_stack([rays * depth[:, None], depth])
            data[seen] = tof.world_from_camera.apply(cam)
    distance = np.linalg.norm(data - pulled, axis=1)
    support = config.skin.ray_support_m
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(known & np.isfinite(distance), np.minimum(1.0, (support / distance) ** 2), 1.0)
    return LineRelations.make(lines.model_points, lines.origins, lines.directions,
                              lines.weights * factor, source=lines.source)

"""Fusion of the sensors before the tracker sees them: each checked against the most accurate.

- Stereo points are weighed by the stereo error model (``sensor_model``) and checked against
  the ToF image of the same frame: a stereo point seen from the ToF camera lies on the ray of
  one ToF pixel; where that pixel has a return and the stereo point lies in front of or behind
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
"""

from __future__ import annotations

import numpy as np

from voodoo_cli.frontends.background import BackgroundModel
from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.frontends.sensor_model import point_weights, stereo_sigma, tof_sigma
from voodoo_cli.frontends.stereo import StereoView, rectified_intrinsics
from voodoo_cli.frontends.tof import TofView, camera_points_to_pixels, ray_grid
from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints, LimbPoints, LineRelations


def _tof_pixels(points: np.ndarray, tof: TofView) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Of (N, 3) world points: ToF camera depth z (N,), pixel row and column (N,) int, and (N,)
    bool whether they fall into the image in front of the camera."""
    camera = tof.image.camera
    cam = tof.world_from_camera.inverse().apply(points)
    z = cam[:, 2]
    ahead = z > 1e-6
    pixels = np.full((len(points), 2), -1.0)
    if np.any(ahead):
        if np.any(camera.d):
            pixels[ahead] = camera_points_to_pixels(cam[ahead], camera)
        else:  # pinhole: no OpenCV call per frame
            k = camera.k
            pixels[ahead] = (cam[ahead, :2] / z[ahead, None]) * np.diag(k)[:2] + k[:2, 2]
    col = np.rint(pixels[:, 0]).astype(np.int64)
    row = np.rint(pixels[:, 1]).astype(np.int64)
    height, width = tof.image.depth.shape
    inside = ahead & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    return z, np.where(inside, row, 0), np.where(inside, col, 0), inside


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
    sigma = stereo_sigmas(points, world_from_rect, left, right, config)
    if tof is None:
        return FreePoints.make(points, point_weights(sigma, config.tof), source="stereo"), None
    z, row, col, inside = _tof_pixels(points, tof)
    z_tof = tof.image.depth[row, col].astype(np.float64)
    seen = inside & tof.valid[row, col]
    limit = config.stereo.tof_conflict_sigmas
    with np.errstate(invalid="ignore"):
        conflict = seen & (np.abs(z - z_tof) > limit * np.hypot(sigma, tof_sigma(z_tof, config.tof)))
        on_body = np.zeros(len(points), dtype=bool)
        if tof.foreground is not None and background is not None:
            z_back = background.depth[row, col].astype(np.float64)
            margin = config.background.sigmas * np.hypot(sigma, background.noise[row, col])
            on_body = inside & ~conflict & (z < z_back - margin)
    weights = point_weights(sigma, config.tof)
    free = ~conflict & ~on_body
    free_points = FreePoints.make(points[free], weights[free], source="stereo")
    if tof.foreground is None:
        return free_points, None
    return free_points, BodyPoints.make(points[on_body], weights[on_body], source="stereo")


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
        _, row, col, inside = _tof_pixels(pulled, tof)
        seen = inside & tof.valid[row, col]
        if np.any(seen):
            rays = ray_grid(tof.image.camera, tof.image.depth.shape)[row[seen], col[seen]]
            depth = tof.image.depth[row[seen], col[seen]].astype(np.float64)
            cam = np.column_stack([rays * depth[:, None], depth])
            data[seen] = tof.world_from_camera.apply(cam)
    distance = np.linalg.norm(data - pulled, axis=1)
    support = config.skin.ray_support_m
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(known & np.isfinite(distance), np.minimum(1.0, (support / distance) ** 2), 1.0)
    return LineRelations.make(lines.model_points, lines.origins, lines.directions,
                              lines.weights * factor, source=lines.source)

"""Time-of-flight front-end: a depth image to free 3D points in world (section III-A).

A depth pixel ``(u, v)`` with depth ``z`` (metres along the optical axis, as ROS depth images
hold it) is the camera-frame point ``z * (x, y, 1)`` where ``(x, y)`` are the normalised image
coordinates of the pixel with the lens distortion removed. Pixels outside the valid range and
flying pixels (mixtures of two surfaces at a depth edge, on neither of them) are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numba
import numpy as np

from voodoo_cli.frontends.config import TofConfig
from voodoo_cli.recording.frames import CameraModel, DepthImage, Transform
from voodoo_cli.frontends.sensor_model import point_weights, tof_sigma
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints

#: Iterate undistortion to convergence: OpenCV's default of 5 steps leaves errors at the corners.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-10)


def undistort_pixels(pixels: np.ndarray, k: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Normalised, undistorted image coordinates of raw pixel positions.

    ``pixels`` (N, 2) as (u, v) in pixels, ``k`` (3, 3), ``d`` (n,) plumb_bob coefficients;
    returns (N, 2) ``(x, y)`` with ``(u, v) = project(x, y, 1)`` through ``k`` and ``d``.
    """
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if not np.any(d):
        return (pixels - k[:2, 2]) / np.diag(k)[:2]
    out = cv2.undistortPoints(pixels.reshape(-1, 1, 2), k, d, criteria=_UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)


@lru_cache(maxsize=8)
def _ray_grid_cached(width: int, height: int, k_bytes: bytes, d_bytes: bytes) -> np.ndarray:
    k = np.frombuffer(k_bytes).reshape(3, 3)
    d = np.frombuffer(d_bytes)
    v, u = np.mgrid[0:height, 0:width]
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    grid = undistort_pixels(pixels, k, d).reshape(height, width, 2)
    grid.setflags(write=False)
    return grid


def ray_grid(camera: CameraModel, shape: tuple[int, int]) -> np.ndarray:
    """(H, W, 2) normalised undistorted coordinates ``(x, y)`` of every pixel centre.

    ``shape`` is the image's (H, W). Computed once per calibration: undistortion is iterative
    and the same for every frame.
    """
    k = np.ascontiguousarray(camera.k, dtype=np.float64)
    d = np.ascontiguousarray(camera.d, dtype=np.float64)
    return _ray_grid_cached(shape[1], shape[0], k.tobytes(), d.tobytes())


def flying_pixels(depth: np.ndarray, config: TofConfig) -> np.ndarray:
    """(H, W) bool: pixels with fewer than ``min_surface_neighbours`` neighbours on their surface.

    ``depth`` (H, W) metres, NaN or 0 where there is no return. A neighbour (of 8) is on the same
    surface when ``|dz| <= max(edge_min_m, edge_relative * z)``: the tolerance grows with depth
    as the sensor noise and the depth step between neighbouring pixels of a slanted surface do.
    A pixel at the edge of a real surface keeps its neighbours on that side; a mixed pixel
    hanging between foreground and background has (almost) none.
    """
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float64)
    height, width = z.shape
    padded = np.pad(z, 1, constant_values=np.nan)
    tolerance = np.maximum(config.edge_min_m, config.edge_relative * z)
    on_surface = np.zeros(z.shape, dtype=np.uint8)
    step = np.empty(z.shape)  # one buffer for every neighbour's depth step: no temporaries
    near = np.empty(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        for dv, du in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
            np.subtract(padded[1 + dv : 1 + dv + height, 1 + du : 1 + du + width], z, out=step)
            np.abs(step, out=step)
            np.less_equal(step, tolerance, out=near)
            on_surface += near
    return np.isfinite(z) & (on_surface < config.min_surface_neighbours)


@numba.njit(cache=True, nogil=True)
def _valid_depth(depth, min_range, max_range, edge_min, edge_relative, min_neighbours):
    """:func:`valid_depth_mask_reference` in one pass over an (H, W) float depth image; the range
    ends of ``depth``'s dtype (numpy compares a float32 image in float32), the surface test in
    float64 as :func:`flying_pixels` does it."""
    height, width = depth.shape
    z = np.full((height + 2, width + 2), np.nan)  # a border of no returns: no bounds checks
    for r in range(height):
        for c in range(width):
            d = depth[r, c]
            z[r + 1, c + 1] = np.float64(d) if np.isfinite(d) and d > 0 else np.nan
    valid = np.zeros((height, width), dtype=np.bool_)
    for r in range(height):
        for c in range(width):
            d = depth[r, c]
            if not (np.isfinite(d) and d >= min_range and d <= max_range):
                continue
            centre = z[r + 1, c + 1]
            if centre != centre:  # a return at or below 0: in range, never a flying pixel
                valid[r, c] = True
                continue
            relative = edge_relative * centre
            tolerance = relative if relative > edge_min else edge_min
            count = ((abs(z[r, c] - centre) <= tolerance) + (abs(z[r, c + 1] - centre) <= tolerance)
                     + (abs(z[r, c + 2] - centre) <= tolerance) + (abs(z[r + 1, c] - centre) <= tolerance)
                     + (abs(z[r + 1, c + 2] - centre) <= tolerance) + (abs(z[r + 2, c] - centre) <= tolerance)
                     + (abs(z[r + 2, c + 1] - centre) <= tolerance)
                     + (abs(z[r + 2, c + 2] - centre) <= tolerance))
            valid[r, c] = count >= min_neighbours
    return valid


def valid_depth_mask(depth: np.ndarray, config: TofConfig) -> np.ndarray:
    """(H, W) bool: returns within ``[min_range_m, max_range_m]`` that are not flying pixels
    (a numba pass over float images, the pixels of :func:`valid_depth_mask_reference`)."""
    if depth.dtype not in (np.float32, np.float64):
        return valid_depth_mask_reference(depth, config)
    kind = depth.dtype.type
    return _valid_depth(np.ascontiguousarray(depth), kind(config.min_range_m), kind(config.max_range_m),
                        float(config.edge_min_m), float(config.edge_relative),
                        int(config.min_surface_neighbours))


def valid_depth_mask_reference(depth: np.ndarray, config: TofConfig) -> np.ndarray:
    """(H, W) bool: returns within ``[min_range_m, max_range_m]`` that are not flying pixels."""
    with np.errstate(invalid="ignore"):
        in_range = np.isfinite(depth) & (depth >= config.min_range_m) & (depth <= config.max_range_m)
    return in_range & ~flying_pixels(depth, config)


def depth_to_camera_points(depth: np.ndarray, camera: CameraModel, mask: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points, metres, of the pixels where ``mask`` (H, W) holds, row-major."""
    rays = ray_grid(camera, depth.shape)[mask]
    z = depth[mask].astype(np.float64)
    return np.column_stack([rays * z[:, None], z])


def camera_points_to_pixels(points: np.ndarray, camera: CameraModel) -> np.ndarray:
    """(N, 2) raw pixel positions of (N, 3) camera-frame points through ``k`` and ``d``.

    The inverse of :func:`depth_to_camera_points`: OpenCV's forward distortion model.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 1, 3)
    pixels, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.k, camera.d)
    return pixels.reshape(-1, 2)


def _world_points(image: DepthImage, world_from_camera: Transform, mask: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their depths z (N,), metres, of the pixels where ``mask`` holds."""
    rays = ray_grid(image.camera, image.depth.shape)
    x, y, z = rays[..., 0][mask], rays[..., 1][mask], image.depth[mask].astype(np.float64)
    # world = z (R (x, y, 1)) + t a coordinate at a time: no (N, 3) camera-frame temporary
    rotation, translation = world_from_camera.rotation, world_from_camera.translation
    points = np.empty((len(z), 3))
    for i in range(3):
        points[:, i] = (rotation[i, 0] * x + rotation[i, 1] * y + rotation[i, 2]) * z + translation[i]
    return points, z


@numba.njit(cache=True, nogil=True)
def _masked_world_points(rays, depth, mask, rotation, translation):
    """:func:`_world_points` as one pass: the same products in the same order (the same
    numbers to the bit), no gathered temporaries."""
    height, width = mask.shape
    n = 0
    for r in range(height):
        for c in range(width):
            if mask[r, c]:
                n += 1
    points = np.empty((n, 3))
    z = np.empty(n)
    j = 0
    for r in range(height):
        for c in range(width):
            if not mask[r, c]:
                continue
            x, y, zj = rays[r, c, 0], rays[r, c, 1], np.float64(depth[r, c])
            for i in range(3):
                points[j, i] = (rotation[i, 0] * x + rotation[i, 1] * y + rotation[i, 2]) * zj + translation[i]
            z[j] = zj
            j += 1
    return points, z


def world_points(image: DepthImage, world_from_camera: Transform, mask: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their depths z (N,), metres, of the pixels where ``mask`` (H, W)
    holds, row-major: the numba pass of :func:`_world_points`."""
    return _masked_world_points(ray_grid(image.camera, image.depth.shape), image.depth,
                                np.ascontiguousarray(mask, dtype=np.bool_),
                                np.ascontiguousarray(world_from_camera.rotation, dtype=np.float64),
                                np.ascontiguousarray(world_from_camera.translation, dtype=np.float64))


def _weighted_points(image: DepthImage, world_from_camera: Transform, mask: np.ndarray,
                     config: TofConfig) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) of the pixels where ``mask`` holds and their ToF weights (N,)."""
    points, z = world_points(image, world_from_camera, mask)
    return points, point_weights(tof_sigma(z, config), config)


def tof_points(image: DepthImage, world_from_camera: Transform, config: TofConfig) -> FreePoints:
    """Free 3D points in world of one ToF depth image, weighted by the ToF error model."""
    return FreePoints.make(*_weighted_points(image, world_from_camera,
                                             valid_depth_mask(image.depth, config), config),
                           source="tof")


@dataclass(frozen=True)
class TofView:
    """One ToF image as the other front-ends need it: ``valid`` (H, W) its usable pixels and
    ``foreground`` (H, W) those in front of the session's background (None without one)."""

    image: DepthImage
    world_from_camera: Transform
    valid: np.ndarray
    foreground: np.ndarray | None


def tof_measurements(view: TofView, config: TofConfig) -> tuple[FreePoints, BodyPoints | None]:
    """The view's points in world weighted by the ToF error model: those in front of the
    background as points on the body, the others as free points (all free without one).

    A pass over each part's pixels: splitting one pass's (N, 3) points by a mask afterwards
    costs numpy three times as much as the second pass (measured, 160 x 124)."""
    free_mask = view.valid if view.foreground is None else view.valid & ~view.foreground
    free = FreePoints.make(*_weighted_points(view.image, view.world_from_camera, free_mask, config),
                           source="tof")
    if view.foreground is None:
        return free, None
    return free, BodyPoints.make(*_weighted_points(view.image, view.world_from_camera,
                                                   view.foreground, config), source="tof")

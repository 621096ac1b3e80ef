"""Stereo front-end: a left/right image pair to free 3D points in world (section III-A).

Raw images are first rectified with the ROS calibration (``k``, ``d``, ``r``, ``p``); the
semi-global matcher then finds the disparity ``d = u_left - u_right`` along the rows of the
rectified pair and ``Q`` (from ``p`` of both cameras) reprojects ``(u, v, d)`` into the rectified
left camera frame. That frame is the raw left optical frame turned by ``r``, so
``p_camera = r.T @ p_rectified`` before ``/tf_static`` places it in world.

The skin-colour front-end works on the same rectified left image, so its blobs index the
disparity image directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numba
import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.frontends.config import StereoConfig
from voodoo_cli.recording.frames import CameraModel, ColorImage, Transform

_MODES = {
    "sgbm": cv2.STEREO_SGBM_MODE_SGBM,
    "hh": cv2.STEREO_SGBM_MODE_HH,
    "sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    "hh4": cv2.STEREO_SGBM_MODE_HH4,
}


def rectified_intrinsics(camera: CameraModel) -> np.ndarray:
    """(3, 3) intrinsics of the rectified image: the left 3 x 3 of ``p`` (``k`` where p is empty)."""
    p = np.asarray(camera.p, dtype=np.float64)
    return p[:, :3].copy() if p[0, 0] > 0 else np.asarray(camera.k, dtype=np.float64)


def needs_rectification(camera: CameraModel) -> bool:
    """False where the raw image already is the rectified one (no distortion, r = I, p = k).
    Decided once per calibration (every frame asks it of both cameras)."""
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (camera.k, camera.d, camera.r, camera.p)]
    return _needs_rectification(*((a.shape, a.tobytes()) for a in arrays))


@lru_cache(maxsize=16)
def _needs_rectification(k, d, r, p) -> bool:
    k, d, r, p = (np.frombuffer(data).reshape(shape) for shape, data in (k, d, r, p))
    camera = CameraModel("", 0, 0, k, d, r, p)
    return not (camera.is_rectified and np.allclose(rectified_intrinsics(camera), camera.k))


@lru_cache(maxsize=8)
def _maps_cached(width, height, k_bytes, d_bytes, r_bytes, new_k_bytes):
    k = np.frombuffer(k_bytes).reshape(3, 3)
    d = np.frombuffer(d_bytes)
    r = np.frombuffer(r_bytes).reshape(3, 3)
    new_k = np.frombuffer(new_k_bytes).reshape(3, 3)
    return cv2.initUndistortRectifyMap(k, d, r, new_k, (width, height), cv2.CV_16SC2)


def rectify(image: ColorImage) -> np.ndarray:
    """(H, W, 3) uint8 RGB of ``image`` resampled into its rectified camera (a view if it is one).

    The maps are computed once per calibration.
    """
    camera = image.camera
    if not needs_rectification(camera):
        return image.rgb
    height, width = image.rgb.shape[:2]
    as_bytes = [np.ascontiguousarray(a, dtype=np.float64).tobytes() for a in
                (camera.k, camera.d, camera.r, rectified_intrinsics(camera))]
    map1, map2 = _maps_cached(width, height, *as_bytes)
    return cv2.remap(image.rgb, map1, map2, cv2.INTER_LINEAR)


def reprojection_matrix(left: CameraModel, right: CameraModel) -> np.ndarray:
    """(4, 4) ``Q``: ``Q @ (u, v, d, 1)`` is the rectified-left point ``(X, Y, Z, 1)`` up to scale.

    From the projection matrices: ``f, c_x, c_y`` of ``p_left``, ``c_x'`` of ``p_right`` and the
    baseline ``b = -p_right[0, 3] / p_right[0, 0]`` (metres), so ``Z = f b / (d - c_x + c_x')``.
    """
    p_left = np.asarray(left.p, dtype=np.float64)
    p_right = np.asarray(right.p, dtype=np.float64)
    if p_left[0, 0] <= 0 or p_right[0, 0] <= 0:
        raise VoodooError("stereo camera_info has no projection matrix p: cannot triangulate")
    baseline = -p_right[0, 3] / p_right[0, 0]
    if baseline <= 0:
        raise VoodooError(
            f"stereo baseline from the right camera's p is {baseline:.4f} m: p[3] must be -fx * baseline"
        )
    fx, fy, cx, cy = p_left[0, 0], p_left[1, 1], p_left[0, 2], p_left[1, 2]
    cx_right = p_right[0, 2]
    return np.array(
        [
            [1.0, 0.0, 0.0, -cx],
            [0.0, fx / fy, 0.0, -cy * fx / fy],
            [0.0, 0.0, 0.0, fx],
            [0.0, 0.0, 1.0 / baseline, (cx_right - cx) / baseline],
        ]
    )


def grey(rgb: np.ndarray) -> np.ndarray:
    """(H, W) uint8 luminance of an (H, W, 3) RGB image."""
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


class DisparityMatcher:
    """OpenCV's semi-global block matcher with the settings of :class:`StereoConfig`.

    With ``match_scale`` s < 1 the pair is matched downscaled by s: the search range shrinks
    with it (``num_disparities * s`` rounded up to a multiple of 16, ``min_disparity * s``), and
    the disparities come back in pixels of the full-size images.
    """

    def __init__(self, config: StereoConfig):
        if config.mode not in _MODES:
            raise VoodooError(
                f"frontends.stereo.mode {config.mode!r} is not one of {', '.join(_MODES)}"
            )
        if config.num_disparities <= 0 or config.num_disparities % 16:
            raise VoodooError("frontends.stereo.num_disparities must be a positive multiple of 16")
        if config.block_size < 1 or config.block_size % 2 == 0:
            raise VoodooError("frontends.stereo.block_size must be an odd number >= 1")
        if not 0.1 <= config.match_scale <= 1.0:
            raise VoodooError("frontends.stereo.match_scale must lie in [0.1, 1]")
        area = config.block_size**2  # one channel: the matcher runs on grey images
        self.config = config
        self.scale = float(config.match_scale)
        #: the search range of the matched (downscaled) images, pixels
        self.min_disparity = int(np.floor(config.min_disparity * self.scale))
        self.num_disparities = int(16 * np.ceil(config.num_disparities * self.scale / 16))
        self._sgbm = cv2.StereoSGBM_create(
            minDisparity=self.min_disparity,
            numDisparities=self.num_disparities,
            blockSize=config.block_size,
            P1=config.p1_factor * area,
            P2=config.p2_factor * area,
            disp12MaxDiff=config.disp12_max_diff,
            preFilterCap=config.pre_filter_cap,
            uniquenessRatio=config.uniqueness_ratio,
            speckleWindowSize=config.speckle_window_size,
            speckleRange=config.speckle_range,
            mode=_MODES[config.mode],
        )

    def matched_shape(self, shape: tuple[int, int]) -> tuple[int, int]:
        """(h, w) of the matched images for full-size images of ``shape`` (H, W)."""
        if self.scale == 1.0:
            return shape
        return max(1, int(round(shape[0] * self.scale))), max(1, int(round(shape[1] * self.scale)))

    def disparity(
        self, left_grey: np.ndarray, right_grey: np.ndarray, window: tuple[int, int, int, int] | None = None
    ) -> np.ndarray:
        """(H, W) float32 disparity in pixels of a rectified grey pair, NaN where none was found.

        With ``window`` (row0, row1, col0, col1) only those pixels are matched (NaN elsewhere):
        the matcher sees the window widened to the left by the search range, so every pixel in
        it has all its candidates. The semi-global paths start at the window's edges, so a few
        per cent of the disparities inside differ slightly from the whole image's, mostly within
        a few tens of pixels of the edges. Downscaled matching (``match_scale`` < 1) gives the
        disparity of each full-size pixel's matched pixel (nearest).
        """
        matched = self.matched(left_grey, right_grey, window)
        if self.scale == 1.0:
            return matched
        height, width = left_grey.shape
        return cv2.resize(matched, (width, height), interpolation=cv2.INTER_NEAREST)

    def matched(
        self, left_grey: np.ndarray, right_grey: np.ndarray, window: tuple[int, int, int, int] | None = None
    ) -> np.ndarray:
        """(h, w) float32 disparity of the matched (downscaled) images, in pixels of the
        full-size images, NaN where none was found; ``window`` in full-size pixels."""
        if self.scale != 1.0:
            h, w = self.matched_shape(left_grey.shape)
            left_grey = cv2.resize(left_grey, (w, h), interpolation=cv2.INTER_AREA)
            right_grey = cv2.resize(right_grey, (w, h), interpolation=cv2.INTER_AREA)
            if window is not None:
                row0, row1, col0, col1 = window
                window = (int(np.floor(row0 * self.scale)), min(h, int(np.ceil(row1 * self.scale))),
                          int(np.floor(col0 * self.scale)), min(w, int(np.ceil(col1 * self.scale))))
        if window is None:
            return self._disparity(left_grey, right_grey)
        row0, row1, col0, col1 = window
        start = max(0, col0 - self.min_disparity - self.num_disparities)
        rows, cols = slice(row0, row1), slice(start, col1)
        inside = self._disparity(np.ascontiguousarray(left_grey[rows, cols]),
                                 np.ascontiguousarray(right_grey[rows, cols]))
        disparity = np.full(left_grey.shape, np.nan, dtype=np.float32)
        disparity[rows, col0:col1] = inside[:, col0 - start :]
        return disparity

    def _disparity(self, left_grey: np.ndarray, right_grey: np.ndarray) -> np.ndarray:
        fixed = self._sgbm.compute(left_grey, right_grey)  # int16, 4 fractional bits
        disparity = fixed.astype(np.float32) * np.float32(1.0 / (16.0 * self.scale))
        disparity[fixed < (self.min_disparity * 16)] = np.nan
        return disparity


def person_window(
    points_world: np.ndarray, camera: CameraModel, world_from_camera: Transform,
    shape: tuple[int, int], config: StereoConfig,
) -> tuple[int, int, int, int] | None:
    """Image window (row0, row1, col0, col1) of the rectified left image around a person.

    ``points_world`` (N, 3) metres: the tracked posture's points; each is widened by
    ``person_margin_m`` at its depth. None (match the whole image) without points, with a zero
    margin, with a point behind or near the camera, or where the window is nearly the whole
    image or too small for the matcher (no wider than its search range).
    """
    points_world = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    if config.person_margin_m <= 0 or len(points_world) == 0:
        return None
    cam = world_from_rectified(camera, world_from_camera).inverse().apply(points_world)
    z = cam[:, 2]
    if z.min() < 0.1:
        return None
    k = rectified_intrinsics(camera)
    u = k[0, 0] * cam[:, 0] / z + k[0, 2]
    v = k[1, 1] * cam[:, 1] / z + k[1, 2]
    du, dv = config.person_margin_m * k[0, 0] / z, config.person_margin_m * k[1, 1] / z
    height, width = shape
    col0 = int(np.clip(np.floor(np.min(u - du)), 0, width))
    col1 = int(np.clip(np.ceil(np.max(u + du)) + 1, 0, width))
    row0 = int(np.clip(np.floor(np.min(v - dv)), 0, height))
    row1 = int(np.clip(np.ceil(np.max(v + dv)) + 1, 0, height))
    lookback = config.min_disparity + config.num_disparities
    matched_width = col1 - max(0, col0 - lookback)
    # the matcher needs an image wider than its search range
    too_small = matched_width <= lookback + config.block_size or row1 - row0 < config.block_size
    if too_small or (row1 - row0) * matched_width > 0.9 * height * width:
        return None
    return row0, row1, col0, col1


def _kept_disparities(disparity: np.ndarray, q: np.ndarray, config: StereoConfig) -> np.ndarray:
    """(N,) flat row-major indices of the pixels whose depth lies in ``[min_range_m, max_range_m]``.

    ``z = q[2, 3] / w`` with ``w = q[3, 2] d + q[3, 3]`` (``Q`` as :func:`reprojection_matrix`
    builds it), so the depth range is a disparity range: one comparison on the disparity image,
    no depth image; NaN (no match) compares false.
    """
    d_near, d_far = _range_disparities(q, config)
    flat = disparity.ravel()
    return np.flatnonzero((flat >= d_far) & (flat <= d_near))


def _reproject(disparity: np.ndarray, index: np.ndarray, q: np.ndarray, to_world: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and rectified depths z (N,), metres, of the flat pixel ``index`` (N,).

    ``to_world`` (3, 4) is ``[R | t]`` of world <- rectified left camera. Only the kept pixels are
    touched.
    """
    u = (index % disparity.shape[1]).astype(np.float64)
    v = (index // disparity.shape[1]).astype(np.float64)
    return _reproject_pixels(u, v, disparity.ravel()[index].astype(np.float64), q, to_world)


def _reproject_pixels(u: np.ndarray, v: np.ndarray, d: np.ndarray, q: np.ndarray, to_world: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and rectified depths z (N,) of the full-size pixel positions ``u``,
    ``v`` (N,) with disparities ``d`` (N,): ``Q @ (u, v, d, 1)`` row by row on flat arrays, the
    rotation folded into ``Q``."""
    inverse_w = 1.0 / (q[3, 0] * u + q[3, 1] * v + q[3, 2] * d + q[3, 3])
    m = to_world[:, :3] @ q[:3]  # (3, 4): world direction of Q's first three rows
    points = np.empty((len(u), 3))
    for i in range(3):
        points[:, i] = (m[i, 0] * u + m[i, 1] * v + m[i, 2] * d + m[i, 3]) * inverse_w + to_world[i, 3]
    z = (q[2, 0] * u + q[2, 1] * v + q[2, 2] * d + q[2, 3]) * inverse_w
    return points, z


@numba.njit(cache=True, nogil=True)
def _kept_points(disparity, d_far, d_near, q, m, to_world):
    """:func:`_kept_disparities`, :func:`_reproject` and the depth image in one pass over a
    (H, W) float32 disparity image: the kept flat indices (N,) int64, world points (N, 3), depths
    (N,) and the (H, W) float64 depth image (NaN: dropped). Every value is computed in the order
    of the numpy functions (the same numbers to the bit); ``m`` (3, 4) is ``to_world[:, :3] @
    q[:3]``."""
    height, width = disparity.shape
    flat = disparity.ravel()
    n = 0
    for i in range(flat.size):
        if flat[i] >= d_far and flat[i] <= d_near:
            n += 1
    index = np.empty(n, dtype=np.int64)
    points = np.empty((n, 3))
    z = np.empty(n)
    depth = np.full(flat.size, np.nan)
    j = 0
    for i in range(flat.size):
        if not (flat[i] >= d_far and flat[i] <= d_near):
            continue
        u = np.float64(i % width)
        v = np.float64(i // width)
        d = np.float64(flat[i])
        inverse_w = 1.0 / (q[3, 0] * u + q[3, 1] * v + q[3, 2] * d + q[3, 3])
        for k in range(3):
            points[j, k] = (m[k, 0] * u + m[k, 1] * v + m[k, 2] * d + m[k, 3]) * inverse_w + to_world[k, 3]
        z[j] = (q[2, 0] * u + q[2, 1] * v + q[2, 2] * d + q[2, 3]) * inverse_w
        depth[i] = z[j]
        index[j] = i
        j += 1
    return index, points, z, depth.reshape(height, width)


def _range_disparities(q: np.ndarray, config: StereoConfig) -> tuple[np.float64, np.float64]:
    """The disparities ``(d_near, d_far)`` of the depth range's ends (see
    :func:`_kept_disparities`); numpy float64 scalars, so that float32 disparities are compared
    with them in float64."""
    fx, scale, offset = q[2, 3], q[3, 2], q[3, 3]
    return (fx / config.min_range_m - offset) / scale, (fx / config.max_range_m - offset) / scale


def disparity_to_points(disparity: np.ndarray, q: np.ndarray, config: StereoConfig) -> np.ndarray:
    """(H, W, 3) rectified-left points in metres of a disparity image, NaN where dropped.

    Invalid disparities and depths outside ``[min_range_m, max_range_m]`` (far-off matches, or
    matches at the far end of the search range that lie behind the room) are dropped.
    """
    index = _kept_disparities(disparity, q, config)
    points, _ = _reproject(disparity, index, q, np.eye(3, 4))
    image = np.full((disparity.size, 3), np.nan)
    image[index] = points
    return image.reshape(disparity.shape + (3,))


def world_from_rectified(camera: CameraModel, world_from_camera: Transform) -> Transform:
    """Pose of the rectified left camera: the raw optical frame turned by ``r``
    (``p_camera = r.T @ p_rect``), same centre."""
    rotation = world_from_camera.rotation @ np.asarray(camera.r, dtype=np.float64).T
    return Transform(rotation, world_from_camera.translation)


@dataclass
class StereoView:
    """The stereo pair of one frame as the other front-ends need it.

    ``left_rgb`` (H, W, 3) rectified left image, ``disparity`` (H, W) pixels (NaN: none),
    ``depth`` (H, W) z in the rectified left frame, metres (NaN: dropped), all pixel-aligned
    with ``left_rgb``; ``points`` (N, 3) the kept points in world, metres, of the flat
    row-major pixel indices ``index`` (N,), ascending.
    """

    left_rgb: np.ndarray
    disparity: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    index: np.ndarray

    def points_in(self, mask: np.ndarray) -> np.ndarray:
        """(M, 3) world points of the kept pixels where ``mask`` (H, W) bool holds, row-major."""
        inside = np.flatnonzero(mask.ravel()[self.index])
        return self.points[inside]

    def points_at(self, flat: np.ndarray) -> np.ndarray:
        """(M, 3) world points of the kept pixels among the flat row-major pixel indices ``flat``
        (ascending): :meth:`points_in` of a mask of those pixels, without a whole-image mask."""
        position = np.searchsorted(self.index, flat)
        hit = position < len(self.index)
        hit[hit] = self.index[position[hit]] == flat[hit]
        return self.points[position[hit]]

    @property
    def points_world(self) -> np.ndarray:
        """(H, W, 3) world points, NaN where dropped (an image of ``points``, for inspection)."""
        image = np.full((self.disparity.size, 3), np.nan)
        image[self.index] = self.points
        return image.reshape(self.disparity.shape + (3,))


def stereo_view(
    left: ColorImage,
    right: ColorImage,
    world_from_left: Transform,
    matcher: DisparityMatcher,
    person_points: np.ndarray | None = None,
) -> StereoView:
    """Rectify, match and reproject one stereo pair into world.

    ``person_points`` (N, 3) world points of the tracked person restrict the matching to the
    image window around them (:func:`person_window`); None: the whole image.
    """
    left_rect = rectify(left)
    right_rect = rectify(right)
    if left_rect.shape != right_rect.shape:
        raise VoodooError(
            f"stereo images differ in size: left {left_rect.shape[:2]}, right {right_rect.shape[:2]}"
        )
    window = None
    if person_points is not None:
        window = person_window(person_points, left.camera, world_from_left, left_rect.shape[:2],
                               matcher.config)
    q = reprojection_matrix(left.camera, right.camera)
    pose = world_from_rectified(left.camera, world_from_left)
    to_world = np.column_stack([pose.rotation, pose.translation])
    if matcher.scale != 1.0:
        return _downscaled_view(left_rect, right_rect, window, matcher, q, to_world)
    disparity = matcher.disparity(grey(left_rect), grey(right_rect), window)
    d_near, d_far = _range_disparities(q, matcher.config)
    index, points, _, depth = _kept_points(disparity, d_far, d_near, q, to_world[:, :3] @ q[:3], to_world)
    return StereoView(left_rect, disparity, depth, points, index)


def _downscaled_view(left_rect: np.ndarray, right_rect: np.ndarray, window, matcher: DisparityMatcher,
                     q: np.ndarray, to_world: np.ndarray) -> StereoView:
    """The view of a pair matched downscaled: a point per matched pixel, reprojected from the
    full-size position of its centre (``(u + 1/2) W / w - 1/2``); the disparity and depth
    images full size (each pixel that of its matched pixel, nearest), the points' ``index``
    the full-size pixel their centre falls on."""
    matched = matcher.matched(grey(left_rect), grey(right_rect), window)
    height, width = left_rect.shape[:2]
    h, w = matched.shape
    kept = _kept_disparities(matched, q, matcher.config)
    u = ((kept % w) + 0.5) * (width / w) - 0.5
    v = ((kept // w) + 0.5) * (height / h) - 0.5
    points, z = _reproject_pixels(u, v, matched.ravel()[kept].astype(np.float64), q, to_world)
    depth_matched = np.full(matched.size, np.nan, dtype=np.float32)
    depth_matched[kept] = z
    size = (width, height)
    disparity = cv2.resize(matched, size, interpolation=cv2.INTER_NEAREST)
    depth = cv2.resize(depth_matched.reshape(h, w), size, interpolation=cv2.INTER_NEAREST).astype(np.float64)
    index = (np.clip(np.floor(v + 0.5), 0, height - 1).astype(np.int64) * width
             + np.clip(np.floor(u + 0.5), 0, width - 1).astype(np.int64))
    return StereoView(left_rect, disparity, depth, points, index)

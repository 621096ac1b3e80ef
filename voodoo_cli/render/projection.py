"""World points into an image: pinhole projection with the ROS camera model, panel scaling,
near-plane clipping of segments and the virtual camera of the 3D view.

All functions work on arrays of points at once. Points are metres; pixel coordinates follow
OpenCV (the centre of the top-left pixel is (0, 0), u to the right, v down).
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from voodoo_cli.recording.frames import CameraModel, Transform

#: Points nearer than this to the camera plane (metres along the optical axis) are not drawn.
NEAR = 0.05

#: With lens distortion, points further out than this many times the image's own extent (in
#: normalised coordinates) are dropped: the distortion polynomial folds back beyond the image.
_DISTORTION_REACH = 1.25


def to_camera(points: np.ndarray, world_from_camera: Transform) -> np.ndarray:
    """(N, 3) world points in the camera's optical frame (x right, y down, z forward)."""
    return world_from_camera.inverse().apply(np.asarray(points, dtype=np.float64).reshape(-1, 3))


def project_camera(points: np.ndarray, camera: CameraModel, near: float = NEAR) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) of camera-frame points (N, 3) in the raw image of ``camera``
    (intrinsics ``k`` and distortion ``d``), and which of them are valid (N,) bool: in front of
    the near plane and, for a distorted lens, within reach of the image. Invalid rows are NaN."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uv = np.full((len(points), 2), np.nan)
    z = points[:, 2]
    valid = z > near
    d = np.asarray(camera.d, dtype=np.float64).ravel()
    distorted = d.size > 0 and np.any(d != 0)
    if distorted:
        x = points[:, :2] / np.where(valid, z, 1.0)[:, None]
        fx, fy, cx, cy = camera.k[0, 0], camera.k[1, 1], camera.k[0, 2], camera.k[1, 2]
        reach = _DISTORTION_REACH * np.array([max(cx, camera.width - cx) / fx, max(cy, camera.height - cy) / fy])
        valid &= np.all(np.abs(x) <= reach, axis=1)
    if not np.any(valid):
        return uv, valid
    inside = points[valid]
    k = np.asarray(camera.k, dtype=np.float64)
    if not distorted:
        uvw = inside @ k.T
        uv[valid] = uvw[:, :2] / uvw[:, 2:3]
    elif camera.distortion_model == "equidistant":
        projected, _ = cv2.fisheye.projectPoints(inside.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), k, d[:4])
        uv[valid] = projected.reshape(-1, 2)
    else:  # plumb_bob and rational_polynomial are OpenCV's 5- and 8-coefficient models
        projected, _ = cv2.projectPoints(inside, np.zeros(3), np.zeros(3), k, d)
        uv[valid] = projected.reshape(-1, 2)
    return uv, valid


def project(points: np.ndarray, camera: CameraModel, world_from_camera: Transform,
            near: float = NEAR) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) of world points (N, 3) and their validity (N,), see
    :func:`project_camera`."""
    return project_camera(to_camera(points, world_from_camera), camera, near)


def clip_to_near(a: np.ndarray, b: np.ndarray, near: float = NEAR) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segments a -> b (N, 3) in a camera frame cut at the plane z = ``near``.

    Returns the kept parts (N, 3) twice and which segments keep anything (N,) bool: an end
    behind the plane moves along the segment onto it."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    za, zb = a[:, 2] - near, b[:, 2] - near
    keep = (za > 0) | (zb > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(za / (za - zb), 0.0, 1.0)[:, None]
    cut = a + t * (b - a)
    # a hair in front of the plane, so that the cut end projects as valid
    cut[:, 2] = np.maximum(cut[:, 2], near * (1 + 1e-9))
    a2 = np.where((za <= 0)[:, None], cut, a)
    b2 = np.where((zb <= 0)[:, None], cut, b)
    return a2, b2, keep


def project_segments(a: np.ndarray, b: np.ndarray, camera: CameraModel, world_from_camera: Transform,
                     near: float = NEAR) -> tuple[np.ndarray, np.ndarray]:
    """Pixel end points (S, 2) and (S, 2) of the visible parts of world segments a -> b (N, 3);
    segments wholly behind the near plane or out of a distorted lens's reach are left out."""
    ca, cb, keep = clip_to_near(to_camera(a, world_from_camera), to_camera(b, world_from_camera), near)
    ua, va = project_camera(ca[keep], camera, near)
    ub, vb = project_camera(cb[keep], camera, near)
    both = va & vb
    return ua[both], ub[both]


def scaled_camera(camera: CameraModel, scale: tuple[float, float], offset: tuple[float, float], width: int,
                  height: int) -> CameraModel:
    """The camera of its image resized by ``scale`` (x, y) and pasted at ``offset`` (x, y)
    pixels into a ``width`` x ``height`` panel: projecting with it gives panel pixels."""
    s = np.array([scale[0], scale[1]], dtype=np.float64)
    # pixel centres: u_panel = (u + 0.5) * scale - 0.5 + offset
    shift = (s - 1) * 0.5 + np.asarray(offset, dtype=np.float64)

    def scale_rows(m: np.ndarray) -> np.ndarray:
        m = np.array(m, dtype=np.float64)
        m[:2] = m[:2] * s[:, None] + shift[:, None] * m[2][None, :]
        return m

    return dataclasses.replace(camera, width=int(width), height=int(height), k=scale_rows(camera.k), p=scale_rows(camera.p))


def pinhole_camera(width: int, height: int, fov_x_deg: float, frame_id: str = "view") -> CameraModel:
    """An ideal camera of the given horizontal field of view, square pixels, centred."""
    f = 0.5 * width / np.tan(np.radians(fov_x_deg) / 2)
    cx, cy = (width - 1) / 2, (height - 1) / 2
    k = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return CameraModel(frame_id, int(width), int(height), k, np.zeros(5), np.eye(3), np.hstack([k, np.zeros((3, 1))]))


def look_at(eye: np.ndarray, target: np.ndarray) -> Transform:
    """World <- optical frame of a camera at ``eye`` looking at ``target`` (both (3,) world,
    z up), its image's x axis horizontal."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:  # looking straight down or up: any horizontal x will do
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return Transform(np.stack([right, down, forward], axis=1), eye)

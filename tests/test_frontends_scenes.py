"""Hand-made scenes for the front-end tests: planes and spheres ray-cast into ToF and stereo images.

Rendering goes through the raw camera model (distortion ``d`` and rectification ``r``), so the
front-ends must undo exactly what a real camera does. Surfaces carry a brightness texture (so the
stereo matcher finds matches) that leaves their chromaticity unchanged (so the skin colour of a
face or hand sphere is one rg value). This module's own tests check the renderer.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from voodoo_cli.recording.frames import CameraModel, ColorImage, DepthImage, Frame, Transform

SKIN_RGB = (200, 135, 100)  # r = 0.46, g = 0.31: a mid skin tone
BACKGROUND, BODY, FACE, L_HAND, R_HAND = 0, 1, 2, 3, 4


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> Transform:
    """Pose ``world <- optical frame`` of a camera at ``position`` looking at ``target``."""
    position = np.asarray(position, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - position
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return Transform(np.column_stack([x, y, z]), position)


def camera_model(frame_id, width=160, height=124, f=150.0, d=None, r=None, tx=0.0, f_rect=None):
    """A CameraModel; ``tx`` is the baseline of a right camera (p[0, 3] = -f' * tx)."""
    k = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
    f_rect = f if f_rect is None else f_rect
    k_rect = np.array([[f_rect, 0, (width - 1) / 2], [0, f_rect, (height - 1) / 2], [0, 0, 1.0]])
    p = np.hstack([k_rect, [[-f_rect * tx], [0], [0]]])
    return CameraModel(
        frame_id, width, height, k, np.zeros(5) if d is None else np.asarray(d, float),
        np.eye(3) if r is None else np.asarray(r, float), p,
    )


@dataclass
class Plane:
    point: tuple
    normal: tuple
    colour: tuple
    label: int = BACKGROUND


@dataclass
class Sphere:
    centre: tuple
    radius: float
    colour: tuple
    label: int = BACKGROUND


@dataclass
class Box:
    """An axis-aligned box from corner ``lo`` to corner ``hi`` (a cabinet, a person's body)."""

    lo: tuple
    hi: tuple
    colour: tuple
    label: int = BACKGROUND


def _box_hits(rays: np.ndarray, origin: np.ndarray, box: Box) -> np.ndarray:
    """(N,) ray parameter of the first hit of each ray with the box (slabs), inf for a miss."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (np.asarray(box.lo, float) - origin) / rays
        t1 = (np.asarray(box.hi, float) - origin) / rays
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return np.where((near <= far) & (near > 0), near, np.inf)


def _texture(points: np.ndarray, seed: int = 3) -> np.ndarray:
    """(N,) brightness factors in [0.55, 1.0] of world points: a sum of 3D waves, 2-8 cm long."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(8, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    wave = directions * (2 * np.pi / rng.uniform(0.02, 0.08, size=(8, 1)))
    phase = rng.uniform(0, 2 * np.pi, size=8)
    s = np.sin(points @ wave.T + phase).mean(axis=1)
    return 0.775 + 0.225 * np.clip(s * 2.0, -1, 1)


def pixel_rays(camera: CameraModel, pose: Transform) -> np.ndarray:
    """(H, W, 3) world directions with camera-frame z = 1 of every raw pixel (t along it is depth)."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    pix = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    xy = cv2.undistortPoints(pix, camera.k, camera.d, criteria=crit).reshape(-1, 2)
    rays = np.column_stack([xy, np.ones(len(xy))]) @ pose.rotation.T
    return rays.reshape(camera.height, camera.width, 3)


def render(scene, camera: CameraModel, pose: Transform, noise: float = 0.0, seed: int = 0):
    """Depth z (H, W) metres (NaN: nothing), RGB (H, W, 3) uint8 and labels (H, W) uint8."""
    rays = pixel_rays(camera, pose).reshape(-1, 3)
    o = pose.translation
    best_t = np.full(len(rays), np.inf)
    colour = np.zeros((len(rays), 3))
    labels = np.zeros(len(rays), dtype=np.uint8)
    for item in scene:
        if isinstance(item, Box):
            t = _box_hits(rays, o, item)
        elif isinstance(item, Plane):
            n = np.asarray(item.normal, float)
            denom = rays @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (np.asarray(item.point, float) - o) @ n / denom
        else:
            oc = o - np.asarray(item.centre, float)
            a = np.einsum("ij,ij->i", rays, rays)
            b = 2 * rays @ oc
            c = oc @ oc - item.radius**2
            disc = b * b - 4 * a * c
            with np.errstate(invalid="ignore"):
                t = (-b - np.sqrt(disc)) / (2 * a)
        hit = np.isfinite(t) & (t > 0) & (t < best_t)
        best_t[hit] = t[hit]
        colour[hit] = item.colour
        labels[hit] = item.label
    found = np.isfinite(best_t)
    points = o + rays[found] * best_t[found, None]
    colour[found] *= _texture(points)[:, None]
    if noise:
        colour += np.random.default_rng(seed).normal(0, noise, colour.shape)
    depth = np.where(found, best_t, np.nan).reshape(camera.height, camera.width).astype(np.float32)
    rgb = np.clip(colour, 0, 255).astype(np.uint8).reshape(camera.height, camera.width, 3)
    return depth, rgb, labels.reshape(camera.height, camera.width)


def room(person_y=2.5, face=(0.0, 1.6), l_hand=(0.25, 1.0), r_hand=(-0.25, 1.0), hand_y=-0.1):
    """A wall, a floor, a torso and skin spheres for the face and hands.

    The person stands at ``y = person_y`` facing the camera (at the origin, looking along +y):
    the person's left (``l_hand``, given as (x, z)) is at world +x, seen on the image's right.
    Hands are ``hand_y`` in front of (negative) the face plane.
    """
    y = person_y
    return [
        Plane((0, 5.0, 0), (0, -1, 0), (90, 110, 150)),
        Plane((0, 0, 0), (0, 0, 1), (120, 120, 110)),
        Sphere((0, y + 0.05, 1.25), 0.22, (40, 90, 60), BODY),
        Sphere((face[0], y, face[1]), 0.09, SKIN_RGB, FACE),
        Sphere((l_hand[0], y + hand_y, l_hand[1]), 0.055, SKIN_RGB, L_HAND),
        Sphere((r_hand[0], y + hand_y, r_hand[1]), 0.055, SKIN_RGB, R_HAND),
    ]


def person_points(face=(0.0, 1.6), l_hand=(0.25, 1.0), r_hand=(-0.25, 1.0), person_y=2.5, hand_y=-0.1):
    """World positions of the face and hand centres of :func:`room` by model point name."""
    from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS

    return {
        FACE_POINT: np.array([face[0], person_y, face[1]]),
        HAND_POINTS["l"]: np.array([l_hand[0], person_y + hand_y, l_hand[1]]),
        HAND_POINTS["r"]: np.array([r_hand[0], person_y + hand_y, r_hand[1]]),
    }


def stereo_rig(width=320, height=240, f=300.0, baseline=0.09, d=None, r_left=None, r_right=None,
               position=(0.0, 0.0, 1.3), target=(0.0, 2.5, 1.3)):
    """Left and right cameras and their raw optical poses for a stereo head.

    The rectified left frame looks from ``position`` at ``target``; the rectified right frame is
    ``baseline`` further along its x. Raw frames are turned by ``r``: ``p_rect = r @ p_raw``.
    """
    rect_left = look_at(position, target)
    rect_right = Transform(rect_left.rotation, rect_left.translation + baseline * rect_left.rotation[:, 0])
    r_left = np.eye(3) if r_left is None else np.asarray(r_left, float)
    r_right = np.eye(3) if r_right is None else np.asarray(r_right, float)
    left = camera_model("stereo_left", width, height, f, d, r_left)
    right = camera_model("stereo_right", width, height, f, d, r_right, tx=baseline)
    pose_left = Transform(rect_left.rotation @ r_left, rect_left.translation)
    pose_right = Transform(rect_right.rotation @ r_right, rect_right.translation)
    return left, right, pose_left, pose_right


def make_frame(scene, *, tof=True, stereo=True, index=0, noise=2.0, d=None, r_left=None, r_right=None):
    """A Frame of ``scene`` with a ToF camera and a stereo head; also the rendered labels.

    Returns (frame, truth) where truth holds ``tof_depth`` and ``left_labels``.
    """
    frame = Frame(index=index, stamp=0.1 * index)
    truth = {}
    if tof:
        cam = camera_model("tof")
        pose = look_at((0.1, 0.0, 1.35), (0.1, 2.5, 1.3))
        depth, _, labels = render(scene, cam, pose)
        frame.depth = DepthImage(frame.stamp, "tof", depth, cam)
        frame.world_from_camera["tof"] = pose
        truth["tof_depth"] = depth
        truth["tof_labels"] = labels
    if stereo:
        left, right, pose_l, pose_r = stereo_rig(d=d, r_left=r_left, r_right=r_right)
        depth_l, rgb_l, labels_l = render(scene, left, pose_l, noise, seed=index)
        _, rgb_r, _ = render(scene, right, pose_r, noise, seed=index + 1000)
        frame.left = ColorImage(frame.stamp, "stereo_left", rgb_l, left)
        frame.right = ColorImage(frame.stamp, "stereo_right", rgb_r, right)
        frame.world_from_camera["stereo_left"] = pose_l
        frame.world_from_camera["stereo_right"] = pose_r
        truth["left_labels"] = labels_l
        truth["left_depth"] = depth_l
    return frame, truth


def test_plane_depth_is_its_distance_along_the_axis():
    cam = camera_model("c")
    pose = look_at((0, 0, 1), (0, 1, 1))
    depth, rgb, labels = render([Plane((0, 3.0, 0), (0, -1, 0), (100, 100, 100))], cam, pose)
    assert np.allclose(depth, 3.0, atol=1e-5)
    assert rgb.shape == (124, 160, 3) and np.all(labels == BACKGROUND)


def test_box_front_face_is_seen_at_its_distance():
    cam = camera_model("c")
    pose = look_at((0, 0, 1), (0, 1, 1))
    box = Box((-0.3, 2.0, 0.5), (0.3, 2.5, 1.5), (100, 100, 100), BODY)
    depth, _, labels = render([Plane((0, 4.0, 0), (0, -1, 0), (90, 90, 90)), box], cam, pose)
    assert np.allclose(depth[labels == BODY], 2.0, atol=1e-5)
    # the face spans 0.6 m x 1.0 m at 2 m: 45 x 75 pixels at f = 150
    assert abs((labels == BODY).sum() - 45 * 75) < 0.06 * 45 * 75


def test_sphere_is_seen_where_it_projects():
    cam = camera_model("c")
    pose = look_at((0, 0, 1), (0, 1, 1))
    depth, _, labels = render([Sphere((0, 2.0, 1.0), 0.1, SKIN_RGB, FACE)], cam, pose)
    v, u = np.nonzero(labels == FACE)
    assert abs(u.mean() - 79.5) < 0.5 and abs(v.mean() - 61.5) < 0.5
    assert np.nanmin(depth) == np.float32(1.9) or abs(np.nanmin(depth) - 1.9) < 1e-3
    # the disc radius is f * r / sqrt(z^2 - r^2) pixels
    radius = 150 * 0.1 / np.sqrt(2.0**2 - 0.1**2)
    assert abs(len(u) - np.pi * radius**2) < 0.05 * np.pi * radius**2

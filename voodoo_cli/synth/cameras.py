"""The robot's sensor head: a ToF camera and a rectified stereo pair, their models and rays.

The robot stands at the world origin looking along +x; the head sits ``height_m`` above the floor
and looks down by ``pitch_deg``. Cameras are ideal pinholes (no distortion, ``r`` identity: the
stereo pair is rectified), pixel centres at integer coordinates as in OpenCV.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.synth.config import SensorHeadConfig, StereoConfig, ToFConfig

TOF_FRAME = "tof_optical_frame"
LEFT_FRAME = "stereo_left_optical_frame"
RIGHT_FRAME = "stereo_right_optical_frame"

#: Head frame (x forward, y left, z up) <- optical frame (x right, y down, z forward).
_HEAD_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Camera:
    """A camera's model and its pose in world."""

    model: CameraModel
    world_from_camera: Transform

    @property
    def frame_id(self) -> str:
        return self.model.frame_id

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3,) and ray directions (H, W, 3) float32 in world through every pixel centre.

        A direction has unit length along the optical axis, so a hit distance along it is the
        hit's depth z.
        """
        return self.world_from_camera.translation, self._pixel_directions

    @cached_property
    def _pixel_directions(self) -> np.ndarray:
        v, u = np.mgrid[0 : self.model.height, 0 : self.model.width].astype(np.float64)
        return self.directions_at(np.stack([u, v], axis=-1)).astype(np.float32)

    def directions_at(self, uv: np.ndarray) -> np.ndarray:
        """World directions (..., 3) of rays through pixel coordinates ``uv`` (..., 2)."""
        p = self.model.p
        x = (uv[..., 0] - p[0, 2]) / p[0, 0]
        y = (uv[..., 1] - p[1, 2]) / p[1, 1]
        optical = np.stack([x, y, np.ones_like(x)], axis=-1)
        return optical @ self.world_from_camera.rotation.T

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and depths z (N,) of world points (N, 3)."""
        cam = self.world_from_camera.inverse().apply(np.asarray(points, dtype=np.float64))
        z = cam[:, 2]
        p = self.model.p
        # The right camera's p[0, 3] = -fx * baseline refers to the left camera's frame; our
        # points are already in this camera's own frame, so only the 3 x 3 part applies.
        uv = np.stack([p[0, 0] * cam[:, 0] / z + p[0, 2], p[1, 1] * cam[:, 1] / z + p[1, 2]], axis=1)
        return uv, z


def pinhole(frame_id: str, width: int, height: int, fov_x_deg: float, baseline_m: float = 0.0) -> CameraModel:
    """An ideal rectified camera; ``baseline_m`` > 0 makes it the right camera of a pair."""
    f = 0.5 * width / np.tan(np.radians(fov_x_deg) / 2.0)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    k = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    p = np.hstack([k, [[-f * baseline_m], [0.0], [0.0]]])
    return CameraModel(frame_id=frame_id, width=width, height=height, k=k, d=np.zeros(5),
                       r=np.eye(3), p=p)


@dataclass(frozen=True)
class SensorHead:
    """The three cameras of the robot's head."""

    tof: Camera
    left: Camera
    right: Camera

    @property
    def cameras(self) -> tuple[Camera, Camera, Camera]:
        return (self.tof, self.left, self.right)

    def world_from_camera(self) -> dict[str, Transform]:
        """Pose of every camera by frame id (what ``/tf_static`` holds)."""
        return {c.frame_id: c.world_from_camera for c in self.cameras}


def sensor_head(head: SensorHeadConfig, tof: ToFConfig, stereo: StereoConfig) -> SensorHead:
    """Cameras on a head at ``head.height_m`` pitched down by ``head.pitch_deg``.

    The head frame's origin lies midway between the stereo cameras; the left camera is
    ``baseline / 2`` to the left (+y), the right one as far to the right.
    """
    pitch = np.radians(head.pitch_deg)
    c, s = np.cos(pitch), np.sin(pitch)
    world_from_head_rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    head_origin = np.array([0.0, 0.0, head.height_m])
    rot = world_from_head_rot @ _HEAD_FROM_OPTICAL
    half = 0.5 * stereo.baseline_m

    def at(offset_head: np.ndarray) -> Transform:
        return Transform(rot, head_origin + world_from_head_rot @ offset_head)

    left_offset = np.array([0.0, half, 0.0])
    return SensorHead(
        tof=Camera(pinhole(TOF_FRAME, tof.width, tof.height, tof.fov_x_deg),
                   at(left_offset + np.asarray(head.tof_offset_m))),
        left=Camera(pinhole(LEFT_FRAME, stereo.width, stereo.height, stereo.fov_x_deg), at(left_offset)),
        right=Camera(pinhole(RIGHT_FRAME, stereo.width, stereo.height, stereo.fov_x_deg, stereo.baseline_m),
                     at(np.array([0.0, -half, 0.0]))),
    )

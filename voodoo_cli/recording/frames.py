"""What a recorded session yields: cameras, images and frames assembled by stamp.

Units: metres, seconds. Camera frames are optical (x right, y down, z forward); ``world`` is z up
with the floor at z = 0. A :class:`Transform` maps points of its child frame into its parent.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Transform:
    """A rigid transform ``parent <- child``: ``p_parent = rotation @ p_child + translation``."""

    rotation: np.ndarray  #: (3, 3) rotation matrix
    translation: np.ndarray  #: (3,) metres

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map (..., 3) points of the child frame into the parent frame."""
        return points @ self.rotation.T + self.translation

    def inverse(self) -> "Transform":
        rt = self.rotation.T
        return Transform(rt, -rt @ self.translation)


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera as ROS ``CameraInfo`` describes it (ROS 2 field meanings).

    ``k`` (3, 3) intrinsics of the raw image, ``d`` (n,) distortion (``plumb_bob``: k1 k2 t1 t2 k3),
    ``r`` (3, 3) rectification, ``p`` (3, 4) projection of the rectified image; for the right
    camera of a stereo pair ``p[0, 3] = -fx' * baseline``.
    """

    frame_id: str
    width: int
    height: int
    k: np.ndarray
    d: np.ndarray
    r: np.ndarray
    p: np.ndarray
    distortion_model: str = "plumb_bob"

    @property
    def baseline(self) -> float:
        """Stereo baseline in metres from ``p`` (0 for a single camera)."""
        return float(-self.p[0, 3] / self.p[0, 0]) if self.p[0, 0] else 0.0

    @property
    def is_rectified(self) -> bool:
        """True where the images need no rectification: no distortion and ``r`` identity."""
        return bool(np.allclose(self.d, 0.0) and np.allclose(self.r, np.eye(3)))


@dataclass
class DepthImage:
    """A time-of-flight depth image."""

    stamp: float  #: header.stamp, seconds
    frame_id: str
    depth: np.ndarray  #: (H, W) float32 metres, NaN where the sensor had no return
    camera: CameraModel


@dataclass
class ColorImage:
    """A colour (or grey) camera image."""

    stamp: float  #: header.stamp, seconds
    frame_id: str
    rgb: np.ndarray  #: (H, W, 3) uint8 RGB (a mono8 image is repeated into three channels)
    camera: CameraModel


@dataclass
class Frame:
    """One time step: the driving stream's message and those of the others within half a period.

    ``world_from_camera`` maps each camera ``frame_id`` to its pose in ``world`` (from
    ``/tf_static``). ``ground_truth`` holds joint centres (3,) in world by H-Anim name where the
    session carries ``/ground_truth/tf`` within half a frame period of ``stamp``.
    """

    index: int
    stamp: float  #: header.stamp of the driving message, seconds
    depth: DepthImage | None = None
    left: ColorImage | None = None
    right: ColorImage | None = None
    world_from_camera: dict[str, Transform] = field(default_factory=dict)
    ground_truth: dict[str, np.ndarray] | None = None
    #: Decoded messages of external keypoint/marker inputs within half a frame period, each a
    #: mapping in the schema of ``voodoo_cli.frontends.external``.
    external: list[dict] = field(default_factory=list)
    #: ``stamp`` exactly, in integer nanoseconds (float seconds cannot hold every nanosecond of
    #: an epoch stamp); None for a frame that did not come from a recording.
    stamp_ns: int | None = None

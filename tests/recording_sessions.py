"""Small sessions written with SessionWriter for the recording tests, and what went into them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.recording.writer import SessionWriter
from voodoo_cli.skeleton import JOINT_NAMES

TOF_SIZE = (16, 12)  # width, height
STEREO_SIZE = (20, 14)


def camera(frame_id: str, size: tuple[int, int], baseline: float = 0.0) -> CameraModel:
    w, h = size
    f = 1.1 * w
    k = np.array([[f, 0.0, w / 2 - 0.5], [0.0, f * 1.01, h / 2 + 0.25], [0.0, 0.0, 1.0]])
    p = np.hstack([k, np.array([[-f * baseline], [0.0], [0.0]])])
    return CameraModel(frame_id, w, h, k, np.array([0.01, -0.002, 0.0, 0.0, 0.0]), np.eye(3), p)


def rotation_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class Written:
    """Everything a test session holds, by topic: (stamp, array) lists, cameras, poses."""

    images: dict[str, list[tuple[float, np.ndarray]]] = field(default_factory=dict)
    cameras: dict[str, CameraModel] = field(default_factory=dict)
    poses: dict[str, Transform] = field(default_factory=dict)
    ground_truth: list[tuple[float, dict[str, np.ndarray]]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def depth_pixels(rng: np.random.Generator, encoding: str) -> np.ndarray:
    w, h = TOF_SIZE
    if encoding == "16UC1":
        mm = rng.integers(0, 7500, (h, w)).astype(np.uint16)
        mm[0, :3] = 0  # no return
        return mm
    metres = rng.uniform(0.5, 7.5, (h, w)).astype(np.float32)
    metres[0, :3] = [0.0, np.nan, 0.0]
    return metres


def color_pixels(rng: np.random.Generator, encoding: str) -> np.ndarray:
    w, h = STEREO_SIZE
    shape = (h, w) if encoding == "mono8" else (h, w, 3)
    return rng.integers(0, 256, shape).astype(np.uint8)


def write_session(
    path: Path,
    *,
    frames: int = 8,
    tof: bool = True,
    stereo: bool = True,
    ground_truth: bool = True,
    depth_encoding: str = "16UC1",
    color_encoding: str = "rgb8",
    tof_period: float = 0.05,
    stereo_period: float = 0.1,
    stereo_offset: float = 0.004,
    compression: str = "zstd",
    chunked: bool = True,
    indexed: bool = True,
    topics: dict[str, str] | None = None,
    seed: int = 0,
    start: float = 100.0,
    chunk_size_bytes: int | None = None,
) -> Written:
    """A session of ``frames`` ToF periods; stereo at its own period with a small stamp offset.

    ``topics`` renames topics (default name -> name written).
    """
    from voodoo_cli.recording.config import RecordingConfig

    rename = topics or {}
    config = RecordingConfig()
    if chunk_size_bytes is not None:
        config.chunk_size_bytes = chunk_size_bytes
    config.tf_static_topic = rename.get("/tf_static", "/tf_static")
    config.ground_truth_topic = rename.get("/ground_truth/tf", "/ground_truth/tf")
    rng = np.random.default_rng(seed)
    out = Written()
    tof_cam = camera("tof_optical", TOF_SIZE)
    left_cam = camera("left_optical", STEREO_SIZE)
    right_cam = camera("right_optical", STEREO_SIZE, baseline=0.09)
    out.poses = {
        "tof_optical": Transform(rotation_z(0.3), np.array([0.1, -2.0, 1.2])),
        "left_optical": Transform(rotation_z(-0.2), np.array([-0.3, -2.5, 1.5])),
        "right_optical": Transform(rotation_z(-0.2), np.array([-0.21, -2.5, 1.5])),
    }
    out.metadata = {"voodoo.sequence": {"movement": "wave", "subject": "s03", "note": "ünïcode ok"}}
    stamps: list[tuple[float, str]] = []
    duration = frames * tof_period
    if tof:
        stamps += [(start + i * tof_period, "tof") for i in range(frames)]
    if stereo:
        n = int(round(duration / stereo_period))
        stamps += [(start + stereo_offset + i * stereo_period, "stereo") for i in range(n)]
    stamps.sort()
    name = lambda default: rename.get(default, default)  # noqa: E731
    with SessionWriter(path, config, compression=compression, chunked=chunked, indexed=indexed) as w:
        for key, data in out.metadata.items():
            w.add_metadata(key, data)
        w.write_static_transforms(start, out.poses)
        for stamp, sensor in stamps:
            if sensor == "tof":
                topic = name("/tof/depth")
                pixels = depth_pixels(rng, depth_encoding)
                w.write_camera_info(name("/tof/camera_info"), stamp, tof_cam)
                w.write_image(topic, stamp, "tof_optical", pixels, depth_encoding)
                out.images.setdefault(topic, []).append((stamp, pixels))
                out.cameras[name("/tof/camera_info")] = tof_cam
                if ground_truth:
                    joints = {j: rng.normal(size=3) for j in JOINT_NAMES}
                    w.write_ground_truth(stamp, joints)
                    out.ground_truth.append((stamp, joints))
            else:
                for side, cam in (("left", left_cam), ("right", right_cam)):
                    topic = name(f"/stereo/{side}/image_raw")
                    info = name(f"/stereo/{side}/camera_info")
                    pixels = color_pixels(rng, color_encoding)
                    w.write_camera_info(info, stamp, cam)
                    w.write_image(topic, stamp, cam.frame_id, pixels, color_encoding)
                    out.images.setdefault(topic, []).append((stamp, pixels))
                    out.cameras[info] = cam
    return out

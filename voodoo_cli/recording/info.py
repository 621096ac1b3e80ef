"""``voodoo info``: what a session holds and what the tracker would make of it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from voodoo_cli.frontends.config import BackgroundConfig
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.frames import CameraModel
from voodoo_cli.recording.session import Session

_CAMERA_ROLE = {"tof": "depth", "left": "left", "right": "right"}
#: The MCAP metadata record in which rosbag2 keeps its bag metadata (YAML).
ROSBAG2_METADATA = "rosbag2"
_STORAGE_NAMES = {
    "mcap": "MCAP",
    "sqlite3": "rosbag2 sqlite3 (read by rosbags)",
    "compressed mcap": "rosbag2 compressed MCAP (read by rosbags)",
    "ros1": "ROS 1 bag (read by rosbags)",
}


def rosbag2_summary(information: Any) -> str:
    """One line of a rosbag2 metadata (``rosbag2_bagfile_information``, parsed): storage, ROS
    distribution, duration, message count per topic, compression."""
    if isinstance(information, dict) and "rosbag2_bagfile_information" in information:
        information = information["rosbag2_bagfile_information"]
    if not isinstance(information, dict):
        return "(unreadable rosbag2 metadata)"
    parts = [f"storage {information.get('storage_identifier', '?')}"]
    if information.get("ros_distro"):
        parts.append(f"ROS {information['ros_distro']}")
    ns = (information.get("duration") or {}).get("nanoseconds")
    if isinstance(ns, (int, float)):
        parts.append(f"duration {ns * 1e-9:.6g} s")
    topics = information.get("topics_with_message_count") or []
    counts = [f"{(t.get('topic_metadata') or {}).get('name', '?')} {t.get('message_count', 0)}"
              for t in topics if isinstance(t, dict)]
    parts.append(f"{information.get('message_count', 0)} msgs" + (f" ({', '.join(counts)})" if counts else ""))
    if information.get("compression_mode"):
        parts.append(f"compressed {information['compression_mode']} {information.get('compression_format', '')}".rstrip())
    return ", ".join(parts)


def _metadata_line(name: str, data: dict[str, str]) -> str:
    if name == ROSBAG2_METADATA and "serialized_metadata" in data:
        try:
            return f"  {name}: {rosbag2_summary(yaml.safe_load(data['serialized_metadata']))}"
        except yaml.YAMLError:
            return f"  {name}: (unreadable serialized_metadata)"
    return f"  {name}: " + ", ".join(f"{k}={v}" for k, v in data.items())


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError("unreachable")


def _camera_line(name: str, topic: str, camera: CameraModel, image_size: tuple[int, int] | None) -> str:
    k = camera.k
    distortion = "none" if np.allclose(camera.d, 0) else " ".join(f"{v:.4g}" for v in camera.d)
    line = (
        f"  {name:<5} {topic}  frame {camera.frame_id}  {camera.width}x{camera.height}  "
        f"fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f}  "
        f"distortion {camera.distortion_model}: {distortion}"
    )
    if camera.baseline:
        line += f"  baseline {camera.baseline:.4f} m"
    if image_size is not None and image_size != (camera.width, camera.height):
        line += f"  DOES NOT MATCH its {image_size[0]}x{image_size[1]} images"
    return line


def describe_session(path: Path, config: RecordingConfig, background: BackgroundConfig | None = None) -> str:
    """A plain-text description of the session at ``path`` (VoodooError for bad input);
    ``background`` the settings that say when the cameras count as static."""
    session = Session.open(path, config)
    lines = [f"session: {session.path}"]
    storages = sorted({c.storage for c in session.contents})
    lines.append(f"storage: {', '.join(_STORAGE_NAMES.get(s, s) for s in storages)}")
    bag_yaml = session.path / "metadata.yaml"
    if session.path.is_dir() and bag_yaml.is_file():
        try:
            lines.append(f"rosbag2 bag: {rosbag2_summary(yaml.safe_load(bag_yaml.read_text()))}")
        except yaml.YAMLError:
            lines.append("rosbag2 bag: (unreadable metadata.yaml)")
    for c in session.contents:
        if c.storage != "mcap":
            compression = ", ".join(sorted(x for x in c.compressions if x))
            lines.append(f"  bag {c.path.name}: {_size(c.size)}" + (f", {compression}" if compression else ""))
            continue
        layout = "indexed" if c.indexed else "no index (scanned)"
        compressions = "/".join(sorted(x or "uncompressed" for x in c.compressions))
        chunks = f"chunked, {compressions}" if c.chunked else "unchunked"
        cut = f", CUT at byte {c.cut_at}" if c.truncated else ""
        lines.append(f"  file {c.path.name}: {_size(c.size)}, {layout}, {chunks}{cut}")
    lines.append(f"truncated: {'yes' if session.truncated else 'no'}")
    lines.append(f"duration: {session.duration:.6g} s")

    role_of = {topic: role for role, topic in session.roles.items()}
    lines.append("topics:")
    width = max((len(t.name) for t in session.topics), default=0)
    type_width = max((len(t.type) for t in session.topics), default=0)
    for t in session.topics:
        line = f"  {t.name:<{width}}  {t.type:<{type_width}}  {t.count:>6} msgs  {t.rate:>9.4g} Hz"
        fmt = session.image_formats.get(t.name)
        if fmt is not None:
            line += f"  {fmt.encoding} {fmt.width}x{fmt.height}"
        if t.name in role_of:
            line += f"  <- {role_of[t.name]}"
        lines.append(line)
    if not session.topics:
        lines.append("  (none)")

    lines.append("cameras:")
    for name, camera in session.cameras.items():
        image_topic = session.roles.get(_CAMERA_ROLE[name])
        fmt = session.image_formats.get(image_topic) if image_topic else None
        size = (fmt.width, fmt.height) if fmt else None
        lines.append(_camera_line(name, session.camera_topics[name], camera, size))
    if not session.cameras:
        lines.append("  (none)")
    if session.static_transforms:
        lines.append(f"camera poses in world: {', '.join(sorted(session.static_transforms))}")
    else:
        lines.append("camera poses in world: none (no tf_static)")
    from voodoo_cli.frontends.background import sensor_motion  # the tracker's view of the poses

    lines.append(sensor_motion(session, background or BackgroundConfig()))

    lines.append("tracker inputs:")
    inputs = _tracker_inputs(session)
    lines.extend(f"  {line}" for line in inputs)
    if session.driver:
        lines.append(
            f"frames: driven by {session.roles[session.driver]} ({session.driver}), "
            f"period {session.frame_period:.4f} s"
        )
    else:
        lines.append(
            "frames: none - no depth or stereo image topic to track; "
            f"the session has: {session.describe_topics()}"
        )
    if session.has_ground_truth:
        gt = session.roles["ground_truth"]
        count = next(t.count for t in session.topics if t.name == gt)
        lines.append(f"ground truth: yes ({gt}, {count} msgs)")
    else:
        lines.append("ground truth: no")
    lines.append("metadata:")
    for name, data in session.metadata.items():
        lines.append(_metadata_line(name, data))
    if not session.metadata:
        lines.append("  (none)")
    return "\n".join(lines)


def _tracker_inputs(session: Session) -> list[str]:
    """Which sensor gives which input of section IV-A, for the sensors present and calibrated."""
    present = {camera for camera, role in _CAMERA_ROLE.items() if role in session.roles}
    usable = present & set(session.cameras)
    out = []
    if "tof" in usable:
        out.append("ToF depth -> free 3D points")
    if {"left", "right"} <= usable:
        out.append("stereo pair -> free 3D points")
    if "left" in usable:
        extra = " and 3D points of face/hands" if "right" in usable else ""
        out.append(f"left colour -> skin-colour 2D lines{extra}")
    if "external" in session.roles:
        out.append(f"{session.roles['external']} -> external keypoint lines and marker points (--inputs external)")
    uncalibrated = [session.roles[_CAMERA_ROLE[c]] for c in sorted(present - usable)]
    if uncalibrated:
        out.append(f"unusable without camera info: {', '.join(uncalibrated)}")
    return out or ["none"]

"""External inputs: 2D keypoints of another detector and 3D markers, as relations (section IV-A).

A 2D keypoint becomes a point-to-line relation (the ray through the pixel, like a skin blob), a
3D marker a point-to-point relation, both to a named model point. The reader hands each decoded
message over as a plain mapping (for example one JSON-encoded MCAP message); this module checks
it and turns it into measurements. In a recording they are JSON messages on the topic
``recording.external_topic`` (default ``/voodoo/external``); an optional ``"stamp"`` (seconds,
sensor time) matches each to the frame within half a period, else its log time does.

Message schema (JSON; keys not listed are ignored)::

    {"type": "keypoints_2d",
     "frame_id": "<camera frame_id>",          # pose from /tf_static, as for the recorded cameras
     "camera": {"k": [9 numbers], "d": [...]},  # optional where a recorded camera has frame_id
     "keypoints": [{"name": "left_wrist", "u": 201.5, "v": 88.0, "confidence": 0.9}, ...]}

    {"type": "markers_3d",
     "frame_id": "world",                       # or any frame of /tf_static
     "markers": [{"name": "l_wrist", "position": [x, y, z], "confidence": 1.0}, ...]}

Instead of the list of records, the array form ``"names": [...]`` with ``"uv": [[u, v], ...]``
(keypoints) or ``"positions": [[x, y, z], ...]`` (markers) and optional ``"confidence": [...]``
is accepted. ``u, v`` are raw pixel coordinates (the distortion ``d`` is removed here), positions
are metres. Names pass through ``frontends.external.name_map`` (COCO names by default) and must
then be a joint of ``voodoo_cli.skeleton.JOINT_NAMES`` or a feature point the front-ends measure;
other names are dropped (a detector's eyes and ears have no model point).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.frontends.config import ExternalConfig
from voodoo_cli.frontends.tof import undistort_pixels
from voodoo_cli.recording.frames import Frame, Transform
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS, LineRelations, PointRelations

#: Model points an external source may name.
MODEL_POINTS: frozenset[str] = frozenset(JOINT_NAMES) | {FACE_POINT, *HAND_POINTS.values()}


@dataclass(frozen=True)
class ExternalKeypoints:
    """2D keypoints in one camera: ``pixels`` (N, 2) raw (u, v), ``confidence`` (N,)."""

    frame_id: str
    names: tuple[str, ...]
    pixels: np.ndarray
    confidence: np.ndarray
    k: np.ndarray | None = None  #: (3, 3) where the message brings its own intrinsics
    d: np.ndarray | None = None  #: (n,)


@dataclass(frozen=True)
class ExternalMarkers:
    """3D markers: ``positions`` (N, 3) metres in ``frame_id``, ``confidence`` (N,)."""

    frame_id: str
    names: tuple[str, ...]
    positions: np.ndarray
    confidence: np.ndarray


def _array(value, width: int, what: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64).reshape(-1, width)
    except (TypeError, ValueError):
        raise VoodooError(f"external {what} must be numbers, {width} per entry") from None
    if not np.all(np.isfinite(array)):
        raise VoodooError(f"external {what} must be finite numbers")
    return array


def _columns(message: Mapping, records_key: str, value_keys: tuple[str, ...], array_key: str):
    """(names, values (N, len(value_keys)), confidence (N,)) from the record or array form."""
    width = 3 if array_key == "positions" else 2
    if records_key in message:
        records = message[records_key]
        if not isinstance(records, (list, tuple)) or not all(isinstance(r, Mapping) for r in records):
            raise VoodooError(f"external {records_key} must be a list of mappings")
        try:
            names = [str(r["name"]) for r in records]
            if array_key == "positions":
                values = [r["position"] for r in records]
            else:
                values = [[r[key] for key in value_keys] for r in records]
        except KeyError as missing:
            raise VoodooError(f"external {records_key} entry lacks {missing}") from None
        confidence = [r.get("confidence", 1.0) for r in records]
    elif "names" in message and array_key in message:
        names = [str(n) for n in message["names"]]
        values = message[array_key]
        confidence = message.get("confidence", [1.0] * len(names))
    else:
        raise VoodooError(f"external message needs {records_key!r} or 'names' with {array_key!r}")
    values = _array(values, width, array_key)
    confidence = _array(confidence, 1, "confidence").ravel()
    if not (len(names) == len(values) == len(confidence)):
        raise VoodooError("external message: names, coordinates and confidences differ in number")
    return tuple(names), values, confidence


def parse_external(message: Mapping) -> ExternalKeypoints | ExternalMarkers:
    """Check one decoded message of the schema above; VoodooError says what is wrong."""
    if not isinstance(message, Mapping):
        raise VoodooError("external message must be a mapping")
    kind = message.get("type")
    frame_id = message.get("frame_id")
    if not isinstance(frame_id, str) or not frame_id:
        raise VoodooError("external message needs a 'frame_id' string")
    if kind == "keypoints_2d":
        names, pixels, confidence = _columns(message, "keypoints", ("u", "v"), "uv")
        camera = message.get("camera")
        k = d = None
        if camera is not None:
            if not isinstance(camera, Mapping) or "k" not in camera:
                raise VoodooError("external keypoints 'camera' needs 'k' (9 numbers)")
            k = _array(camera["k"], 3, "camera.k")
            if k.shape != (3, 3):
                raise VoodooError("external keypoints camera.k must have 9 numbers")
            d = _array(camera.get("d", []), 1, "camera.d").ravel()
        return ExternalKeypoints(frame_id, names, pixels, confidence, k, d)
    if kind == "markers_3d":
        names, positions, confidence = _columns(message, "markers", (), "positions")
        return ExternalMarkers(frame_id, names, positions, confidence)
    raise VoodooError(f"external message type {kind!r} is not one of keypoints_2d, markers_3d")


def _pose(frame: Frame, frame_id: str) -> Transform:
    if frame_id == "world":
        return Transform(np.eye(3), np.zeros(3))
    if frame_id not in frame.world_from_camera:
        raise VoodooError(f"no /tf_static transform world -> {frame_id} for an external input")
    return frame.world_from_camera[frame_id]


def _kept(names: tuple[str, ...], confidence: np.ndarray, config: ExternalConfig):
    """Model point names after ``name_map`` and the mask (N,) of entries to keep."""
    mapped = tuple(config.name_map.get(n, n) for n in names)
    keep = np.array([n in MODEL_POINTS for n in mapped], dtype=bool) & (confidence >= config.min_confidence)
    return mapped, keep


def keypoint_relations(item: ExternalKeypoints, frame: Frame, config: ExternalConfig) -> LineRelations | None:
    """Rays in world through the keypoints, weight ``keypoint_weight * confidence``."""
    k, d = item.k, item.d
    if k is None:
        cameras = [img.camera for img in (frame.left, frame.right, frame.depth) if img is not None]
        match = [c for c in cameras if c.frame_id == item.frame_id]
        if not match:
            raise VoodooError(
                f"external keypoints in {item.frame_id!r}: no camera of that frame_id in the session"
            )
        k, d = np.asarray(match[0].k, dtype=np.float64), np.asarray(match[0].d, dtype=np.float64)
    names, keep = _kept(item.names, item.confidence, config)
    if not keep.any():
        return None
    pose = _pose(frame, item.frame_id)
    normalised = undistort_pixels(item.pixels[keep], k, d if d is not None else np.zeros(0))
    directions = np.column_stack([normalised, np.ones(len(normalised))]) @ pose.rotation.T
    origins = np.broadcast_to(pose.translation, directions.shape)
    kept_names = [n for n, k_ in zip(names, keep) if k_]
    weights = config.keypoint_weight * item.confidence[keep]
    return LineRelations.make(kept_names, origins, directions, weights, source="external")


def marker_relations(item: ExternalMarkers, frame: Frame, config: ExternalConfig) -> PointRelations | None:
    """Marker positions in world for their model points, weight ``marker_weight * confidence``."""
    names, keep = _kept(item.names, item.confidence, config)
    if not keep.any():
        return None
    points = _pose(frame, item.frame_id).apply(item.positions[keep])
    kept_names = [n for n, k_ in zip(names, keep) if k_]
    weights = config.marker_weight * item.confidence[keep]
    return PointRelations.make(kept_names, points, weights, source="external")

"""The tracker's output: ``tracks.mcap`` (Foxglove, ROS 2 tools) and ``tracks.csv`` (pandas).

tracks.mcap, profile ``ros2``, one message per topic and tracked frame, ``log_time`` =
``header.stamp`` = the frame's stamp:

=================  ==========================  ============================================
topic              schema (encoding)           content
=================  ==========================  ============================================
/voodoo/joints     tf2_msgs/msg/TFMessage      parent ``world``, child the H-Anim joint name,
                   (ros2msg, CDR)              translation = joint centre, identity rotation
/voodoo/limbs      tf2_msgs/msg/TFMessage      parent ``world``, child the limb name, the
                   (ros2msg, CDR)              limb pose (world <- limb)
/voodoo/scene      foxglove.SceneUpdate        limb frustums, skeleton, correspondences
                   (jsonschema, JSON)
/voodoo/fit        voodoo.FitStatus            iterations, converged, per limb points,
                   (jsonschema, JSON)          residual (m, null without points), lost
=================  ==========================  ============================================

tracks.csv: long format ``frame,stamp,joint,x,y,z``, one row per frame and joint of
:data:`~voodoo_cli.skeleton.JOINT_NAMES`; x, y, z empty where the tracker did not output the
joint (pandas reads NaN). Floats are written at full precision, so the CSV holds the same
numbers as the MCAP.

Both files are written under temporary names in the output folder and renamed into place only
when the ``with`` block ends without an exception: an interrupted run leaves no file that looks
complete.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import IO, Any, Mapping

import numpy as np
from mcap.writer import CompressionType, Writer

from voodoo_cli.atomic import TemporaryBeside, write_failed
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.messages import (
    SCHEMA_TEXTS,
    TF_MESSAGE,
    header_dict,
    make_encoder,
    to_stamp_ns,
)
from voodoo_cli.skeleton import BONES, JOINT_NAMES
from voodoo_cli.tracker.model import LimbShape
from voodoo_cli.tracks import foxglove

TRACKS_MCAP = "tracks.mcap"
TRACKS_CSV = "tracks.csv"
JOINTS_TOPIC = "/voodoo/joints"
LIMBS_TOPIC = "/voodoo/limbs"
SCENE_TOPIC = "/voodoo/scene"
FIT_TOPIC = "/voodoo/fit"
WORLD = "world"
CSV_COLUMNS = ("frame", "stamp", "joint", "x", "y", "z")

FIT_SCHEMA_NAME = "voodoo.FitStatus"
#: JSON schema of the per-frame fit status on FIT_TOPIC.
FIT_SCHEMA: dict[str, Any] = {
    "title": FIT_SCHEMA_NAME,
    "description": "How the ICP fit of one frame went (paper section IV-B)",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
            "required": ["sec", "nsec"],
            "description": "Stamp of the tracked frame",
        },
        "iterations": {"type": "integer", "minimum": 0, "description": "ICP iterations run"},
        "converged": {"type": "boolean", "description": "Improvement fell below epsilon"},
        "lost": {"type": "array", "items": {"type": "string"}, "description": "Names of lost limbs"},
        "limbs": {
            "type": "array",
            "description": "One entry per limb of the body model",
            "items": {
                "type": "object",
                "properties": {
                    "limb": {"type": "string", "description": "Limb name"},
                    "n_points": {"type": "integer", "minimum": 0, "description": "Data points used"},
                    "residual": {
                        "type": ["number", "null"],
                        "description": "Weighted RMS distance of the correspondences, metres (null without points)",
                    },
                    "lost": {"type": "boolean", "description": "The tracker considers the limb lost"},
                },
                "required": ["limb", "n_points", "residual", "lost"],
            },
        },
    },
    "required": ["timestamp", "iterations", "converged", "lost", "limbs"],
}

def fit_status(posture) -> dict[str, Any]:
    """The FIT_SCHEMA message of a posture (``stamp``, ``iterations``, ``converged``, ``fits``)."""
    limbs = []
    for name, fit in posture.fits.items():
        residual = float(fit.residual)
        limbs.append(
            {
                "limb": name,
                "n_points": int(fit.n_points),
                # JSON has no NaN: a limb without points has no residual.
                "residual": residual if np.isfinite(residual) else None,
                "lost": bool(fit.lost),
            }
        )
    sec, nsec = divmod(to_stamp_ns(float(posture.stamp)), 1_000_000_000)
    return {
        "timestamp": {"sec": sec, "nsec": nsec},
        "iterations": int(posture.iterations),
        "converged": bool(posture.converged),
        "lost": [entry["limb"] for entry in limbs if entry["lost"]],
        "limbs": limbs,
    }


def _correspondence_arrays(posture) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    c = getattr(posture, "correspondences", None)
    if c is None:
        return None
    data = np.asarray(c.data, dtype=np.float64).reshape(-1, 3)
    model = np.asarray(c.model, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(data), axis=1) & np.all(np.isfinite(model), axis=1)
    return data[finite], model[finite], np.asarray(c.kind)[finite]


_IDENTITY_QUATERNION = np.array([0.0, 0.0, 0.0, 1.0])


def _tf_message(stamp_ns: int, children: list[str], quaternions: np.ndarray, translations) -> dict[str, Any]:
    """A tf2_msgs/msg/TFMessage dict: parent ``world``, quaternions (N, 4) x y z w, translations (N, 3)."""
    header = header_dict(stamp_ns, WORLD)
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4).tolist()
    t = np.asarray(translations, dtype=np.float64).reshape(-1, 3).tolist()
    return {
        "transforms": [
            {
                "header": header,
                "child_frame_id": child,
                "transform": {
                    "translation": {"x": tx, "y": ty, "z": tz},
                    "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
            }
            for child, (qx, qy, qz, qw), (tx, ty, tz) in zip(children, q, t)
        ]
    }


class TrackWriter:
    """Writes one tracked session's postures to ``out_dir/tracks.mcap`` and ``out_dir/tracks.csv``.

    ``limb_shapes``: limb -> (a_bottom, b_bottom, a_top, b_top, length) metres of its elliptic
    frustum in the limb frame (axis z, bottom ellipse at z = 0; see
    :func:`voodoo_cli.tracker.model.limb_shapes`);
    limbs without a shape get no mesh in the scene. ``max_lines`` bounds the correspondence
    lines drawn per frame; ``mesh_segments`` is the number of points around each ellipse of a
    limb's mesh.

    :meth:`write` takes a tracker ``Posture`` and reads only these attributes (duck typing):
    ``stamp`` (s), ``joints`` {name: (3,) m in world, missing when not output},
    ``limb_poses`` {limb: Transform world <- limb}, ``fits`` {limb: object with ``n_points``,
    ``residual`` (m), ``lost``}, ``iterations``, ``converged`` and ``correspondences`` (None or
    an object with ``data`` (M, 3), ``model`` (M, 3) and ``kind`` (M,) names).

    Use as a context manager; the files are renamed into place by a clean ``__exit__`` only.
    """

    def __init__(
        self,
        out_dir: Path,
        limb_shapes: Mapping[str, LimbShape] | None = None,
        *,
        max_lines: int = 500,
        mesh_segments: int = 24,
    ) -> None:
        if max_lines < 0:
            raise VoodooError("tracks max_lines must not be negative")
        if mesh_segments < 3:
            raise VoodooError("tracks mesh_segments must be at least 3")
        self.out_dir = Path(out_dir)
        self.limb_shapes: dict[str, LimbShape] = dict(limb_shapes or {})
        self.max_lines = int(max_lines)
        self.mesh_segments = int(mesh_segments)
        self.frames = 0
        self._mcap_tmp: TemporaryBeside | None = None
        self._csv_tmp: TemporaryBeside | None = None
        self._mcap_file: IO[bytes] | None = None
        self._csv_file: IO[str] | None = None

    # --- life cycle ---------------------------------------------------------------------------
    def __enter__(self) -> "TrackWriter":
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise VoodooError(f"cannot create output folder {self.out_dir}: {exc.strerror}") from None
        try:
            self._mcap_tmp = TemporaryBeside(self.out_dir / TRACKS_MCAP)
            self._mcap_file = open(self._mcap_tmp.path, "wb")
            self._csv_tmp = TemporaryBeside(self.out_dir / TRACKS_CSV)
            self._csv_file = open(self._csv_tmp.path, "w", newline="")
        except (OSError, VoodooError) as exc:
            self._discard()
            if isinstance(exc, VoodooError):
                raise
            raise write_failed(self.out_dir, exc) from None
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(CSV_COLUMNS)
        self._mcap = Writer(self._mcap_file, compression=CompressionType.ZSTD)
        self._mcap.start(profile="ros2", library="voodoo")
        tf_schema = self._mcap.register_schema(TF_MESSAGE, "ros2msg", SCHEMA_TEXTS[TF_MESSAGE].encode())
        scene_schema = self._mcap.register_schema(
            foxglove.SCENE_UPDATE_SCHEMA_NAME,
            foxglove.JSONSCHEMA_ENCODING,
            json.dumps(foxglove.scene_update_schema()).encode(),
        )
        fit_schema = self._mcap.register_schema(
            FIT_SCHEMA_NAME, foxglove.JSONSCHEMA_ENCODING, json.dumps(FIT_SCHEMA).encode()
        )
        self._channels = {
            JOINTS_TOPIC: self._mcap.register_channel(JOINTS_TOPIC, "cdr", tf_schema),
            LIMBS_TOPIC: self._mcap.register_channel(LIMBS_TOPIC, "cdr", tf_schema),
            SCENE_TOPIC: self._mcap.register_channel(SCENE_TOPIC, foxglove.JSON_ENCODING, scene_schema),
            FIT_TOPIC: self._mcap.register_channel(FIT_TOPIC, foxglove.JSON_ENCODING, fit_schema),
        }
        self._encode_tf = make_encoder(TF_MESSAGE)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self._mcap.finish()
                self._close()
                self._mcap_tmp.commit()
                self._csv_tmp.commit()
                return
        except BaseException:
            self._discard()
            raise
        self._discard()

    def _close(self) -> None:
        for f in (self._mcap_file, self._csv_file):
            if f is not None:
                f.close()
        self._mcap_file = self._csv_file = None

    def _discard(self) -> None:
        """Close and remove the temporary files of a run that did not finish."""
        self._close()
        for tmp in (self._mcap_tmp, self._csv_tmp):
            if tmp is not None:
                tmp.discard()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """An MCAP metadata record in tracks.mcap, e.g. the session's ``voodoo.sequence`` so the
        track names its movement and subject like the recording does (values are strings)."""
        if self._mcap_file is None:
            raise RuntimeError("TrackWriter.add_metadata outside its with block")
        self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # --- frames -------------------------------------------------------------------------------
    def write(self, posture, limb_shapes: Mapping[str, LimbShape] | None = None) -> None:
        """Append one tracked frame. ``limb_shapes`` replaces the shapes from this frame on
        (the paper lets the model change between frames, e.g. its scale at initialisation)."""
        if self._mcap_file is None:
            raise RuntimeError("TrackWriter.write outside its with block")
        if limb_shapes is not None:
            self.limb_shapes = dict(limb_shapes)
        stamp_ns = to_stamp_ns(float(posture.stamp))
        joints = {}
        for name in JOINT_NAMES:
            p = np.asarray(posture.joints.get(name, np.full(3, np.nan)), dtype=np.float64).reshape(3)
            if np.all(np.isfinite(p)):  # a NaN joint is one the tracker did not output
                joints[name] = p

        # a pose with NaN (a tracker's failed fit) is left out like a missing one; JSON has no NaN
        limb_poses = {
            name: pose
            for name, pose in posture.limb_poses.items()
            if np.all(np.isfinite(pose.rotation)) and np.all(np.isfinite(pose.translation))
        }
        limbs = list(limb_poses)
        identity = np.tile(_IDENTITY_QUATERNION, (len(joints), 1))
        joint_tf = _tf_message(stamp_ns, list(joints), identity, list(joints.values()))
        limb_tf = _tf_message(
            stamp_ns,
            limbs,
            foxglove.quaternions(np.array([limb_poses[n].rotation for n in limbs])),
            [limb_poses[n].translation for n in limbs],
        )
        scene = foxglove.scene_update(
            stamp_ns,
            limb_poses,
            self.limb_shapes,
            {name: bool(fit.lost) for name, fit in posture.fits.items()},
            joints,
            BONES,
            _correspondence_arrays(posture),
            self.max_lines,
            self.mesh_segments,
        )
        self._add(JOINTS_TOPIC, stamp_ns, self._encode_tf(joint_tf))
        self._add(LIMBS_TOPIC, stamp_ns, self._encode_tf(limb_tf))
        self._add(SCENE_TOPIC, stamp_ns, json.dumps(scene, allow_nan=False).encode())
        self._add(FIT_TOPIC, stamp_ns, json.dumps(fit_status(posture), allow_nan=False).encode())

        stamp_s = stamp_ns / 1e9
        for name in JOINT_NAMES:
            xyz = [float(v) for v in joints[name]] if name in joints else ["", "", ""]
            self._csv.writerow([self.frames, stamp_s, name, *xyz])
        self.frames += 1

    def _add(self, topic: str, stamp_ns: int, data: bytes) -> None:
        self._mcap.add_message(
            channel_id=self._channels[topic],
            log_time=stamp_ns,
            publish_time=stamp_ns,
            data=data,
            sequence=self.frames,
        )

"""The tracker's output: ``tracks.mcap`` (a ROS 2 bag: Foxglove, RViz, ``ros2 bag``, rosbags)
and ``tracks.csv`` (pandas).

tracks.mcap is an MCAP file in the layout of ``ros2 bag record -s mcap``: profile ``ros2``, every
channel ``cdr`` with a ``ros2msg`` schema (the standard definitions) and the
``offered_qos_profiles`` metadata rosbag2 writes (reliable, volatile). One message per topic and
tracked frame, ``log_time`` = ``header.stamp`` = the stamp of the frame's driving message, to the
nanosecond:

=================  ==================================  ====================================
topic              type                                content
=================  ==================================  ====================================
/voodoo/joints     tf2_msgs/msg/TFMessage              parent ``world``, child
                                                       ``<frame_prefix><joint>`` (H-Anim
                                                       name), translation = joint centre,
                                                       identity rotation
/voodoo/limbs      tf2_msgs/msg/TFMessage              parent ``world``, child
                                                       ``<frame_prefix><limb>``, the limb
                                                       pose (world <- limb)
/voodoo/scene      visualization_msgs/msg/MarkerArray  limb frustums, bones, correspondence
                                                       lines where asked (:mod:`.scene`)
/voodoo/fit        diagnostic_msgs/msg/DiagnosticArray one status per limb (points,
                                                       residual, lost, iterations) and one
                                                       for the frame (iterations, converged)
=================  ==================================  ====================================

The frame prefix (``tracks.frame_prefix``, default ``voodoo/``) keeps the track's frames apart
from the input session's: opened together, ``/ground_truth/tf``'s ``l_elbow`` and the track's
``voodoo/l_elbow`` are two frames of one TF tree. A metadata record ``voodoo.tracks`` names the
prefix, so readers strip it again.

tracks.csv: long format ``frame,stamp,stamp_ns,joint,x,y,z``, one row per frame and joint of
:data:`~voodoo_cli.skeleton.JOINT_NAMES` (names without prefix); ``stamp`` float seconds,
``stamp_ns`` the exact integer nanoseconds; x, y, z empty where the tracker did not output the
joint (pandas reads NaN). Floats are written at full precision, so the CSV holds the same
numbers as the MCAP.

Both files are written under temporary names in the output folder and renamed into place only
when the ``with`` block ends without an exception: an interrupted run leaves no file that looks
complete.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import IO, Mapping

import numpy as np
from mcap.writer import CompressionType, Writer

from voodoo_cli.atomic import TemporaryBeside, write_failed
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording import messages
from voodoo_cli.skeleton import BONES, JOINT_NAMES
from voodoo_cli.tracker.model import LimbShape
from voodoo_cli.tracks import cdr, scene
from voodoo_cli.tracks.config import TracksConfig

TRACKS_MCAP = "tracks.mcap"
TRACKS_CSV = "tracks.csv"
JOINTS_TOPIC = "/voodoo/joints"
LIMBS_TOPIC = "/voodoo/limbs"
SCENE_TOPIC = "/voodoo/scene"
FIT_TOPIC = "/voodoo/fit"
WORLD = "world"
CSV_COLUMNS = ("frame", "stamp", "stamp_ns", "joint", "x", "y", "z")
#: The metadata record naming the frame prefix (key ``frame_prefix``) and parent frame.
TRACKS_METADATA = "voodoo.tracks"

MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
TOPIC_TYPES = {
    JOINTS_TOPIC: messages.TF_MESSAGE,
    LIMBS_TOPIC: messages.TF_MESSAGE,
    SCENE_TOPIC: MARKER_ARRAY,
    FIT_TOPIC: DIAGNOSTIC_ARRAY,
}
#: diagnostic_msgs/msg/DiagnosticStatus levels.
OK, WARN, ERROR = 0, 1, 2
#: The hardware_id and name prefix of the fit statuses.
FIT_NAME = "voodoo fit"


Status = tuple[int, str, str, str, list[tuple[str, str]]]


def _status(name: str, level: int, message: str, values: dict[str, str]) -> Status:
    return level, f"{FIT_NAME}: {name}", message, "voodoo", list(values.items())


def fit_statuses(posture) -> list[Status]:
    """The DiagnosticStatus entries (level, name, message, hardware_id, key/values) of a
    posture's fit: ``voodoo fit: frame`` (iterations, converged, lost limbs) and one per limb
    ``voodoo fit: <limb>`` with ``points``, ``residual`` (weighted RMS distance of its
    correspondences, metres; ``nan`` without points), ``lost`` and ``iterations``; level ERROR
    for a lost limb, WARN for one without points, else OK."""
    iterations = str(int(posture.iterations))
    statuses = []
    lost = []
    for name, fit in posture.fits.items():
        residual = float(fit.residual)
        if fit.lost:
            lost.append(name)
            level, text = ERROR, "lost"
        elif int(fit.n_points) == 0:
            level, text = WARN, "no points"
        else:
            level, text = OK, "tracked"
        statuses.append(_status(name, level, text, {
            "points": str(int(fit.n_points)),
            "residual": repr(residual) if np.isfinite(residual) else "nan",
            "lost": "true" if fit.lost else "false",
            "iterations": iterations,
        }))
    frame = _status("frame", ERROR if lost else OK, "lost: " + ", ".join(lost) if lost else "tracked", {
        "iterations": iterations,
        "converged": str(bool(posture.converged)).lower(),
        "lost": ",".join(lost),
    })
    return [frame, *statuses]


def _correspondence_arrays(posture) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    c = getattr(posture, "correspondences", None)
    if c is None:
        return None
    data = np.asarray(c.data, dtype=np.float64).reshape(-1, 3)
    model = np.asarray(c.model, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(data), axis=1) & np.all(np.isfinite(model), axis=1)
    return data[finite], model[finite], np.asarray(c.kind)[finite]


_IDENTITY_QUATERNION = np.array([0.0, 0.0, 0.0, 1.0])
_NO_JOINT = np.full(3, np.nan)


class TrackWriter:
    """Writes one tracked session's postures to ``out_dir/tracks.mcap`` and ``out_dir/tracks.csv``.

    ``limb_shapes``: limb -> (a_bottom, b_bottom, a_top, b_top, length) metres of its elliptic
    frustum in the limb frame (axis z, bottom ellipse at z = 0; see
    :func:`voodoo_cli.tracker.model.limb_shapes`); limbs without a shape get no mesh in the
    scene. ``config``: frame prefix, correspondence lines per frame and mesh resolution.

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
        config: TracksConfig | None = None,
    ) -> None:
        self.config = config or TracksConfig()
        if self.config.max_lines < 0:
            raise VoodooError("tracks.max_lines must not be negative")
        if self.config.mesh_segments < 3:
            raise VoodooError("tracks.mesh_segments must be at least 3")
        if any(c.isspace() for c in self.config.frame_prefix):
            raise VoodooError(f"tracks.frame_prefix {self.config.frame_prefix!r} must not hold white space")
        self.out_dir = Path(out_dir)
        self.limb_shapes: dict[str, LimbShape] = dict(limb_shapes or {})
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
        schemas = {
            name: self._mcap.register_schema(name, "ros2msg", messages.schema_text(name).encode())
            for name in sorted(set(TOPIC_TYPES.values()))
        }
        qos = {"offered_qos_profiles": messages.offered_qos_profiles(transient_local=False)}
        self._channels = {
            topic: self._mcap.register_channel(topic, "cdr", schemas[name], metadata=qos)
            for topic, name in TOPIC_TYPES.items()
        }
        self._mcap.add_metadata(TRACKS_METADATA, {"frame_prefix": self.config.frame_prefix, "parent_frame": WORLD})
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
    def write(self, posture, limb_shapes: Mapping[str, LimbShape] | None = None, *,
              stamp_ns: int | None = None) -> None:
        """Append one tracked frame. ``limb_shapes`` replaces the shapes from this frame on
        (the paper lets the model change between frames, e.g. its scale at initialisation).
        ``stamp_ns``: the frame's exact stamp (``Frame.stamp_ns``); without it the posture's
        float ``stamp`` is rounded to nanoseconds, which cannot hold every nanosecond of an
        epoch stamp."""
        if self._mcap_file is None:
            raise RuntimeError("TrackWriter.write outside its with block")
        if limb_shapes is not None:
            self.limb_shapes = dict(limb_shapes)
        if stamp_ns is None:
            stamp_ns = messages.to_stamp_ns(float(posture.stamp))
        stamp_ns = int(stamp_ns)
        xyz = np.array([np.asarray(posture.joints.get(name, _NO_JOINT), dtype=np.float64).reshape(3)
                        for name in JOINT_NAMES])
        present = np.all(np.isfinite(xyz), axis=1)  # a NaN joint is one the tracker did not output
        joints = {name: xyz[j] for j, name in enumerate(JOINT_NAMES) if present[j]}
        # a pose with NaN (a tracker's failed fit) is left out like a missing one
        limb_poses = {
            name: pose
            for name, pose in posture.limb_poses.items()
            if np.all(np.isfinite(pose.rotation)) and np.all(np.isfinite(pose.translation))
        }
        limbs = list(limb_poses)
        limb_quaternions = scene.quaternions(np.array([limb_poses[n].rotation for n in limbs]))
        prefix = self.config.frame_prefix
        joint_tf = cdr.tf_message(stamp_ns, WORLD, [prefix + n for n in joints],
                                  np.tile(_IDENTITY_QUATERNION, (len(joints), 1)), xyz[present])
        limb_tf = cdr.tf_message(stamp_ns, WORLD, [prefix + n for n in limbs], limb_quaternions,
                                 np.array([limb_poses[n].translation for n in limbs]))
        markers = scene.scene_markers(
            limb_poses,
            limb_quaternions,
            self.limb_shapes,
            {name: bool(fit.lost) for name, fit in posture.fits.items()},
            joints,
            BONES,
            _correspondence_arrays(posture) if self.config.max_lines else None,
            self.config.max_lines,
            self.config.mesh_segments,
        )
        self._add(JOINTS_TOPIC, stamp_ns, joint_tf)
        self._add(LIMBS_TOPIC, stamp_ns, limb_tf)
        self._add(SCENE_TOPIC, stamp_ns, cdr.marker_array(stamp_ns, WORLD, markers))
        self._add(FIT_TOPIC, stamp_ns, cdr.diagnostic_array(stamp_ns, fit_statuses(posture)))

        stamp_s = stamp_ns / 1e9
        self._csv.writerows(
            [self.frames, stamp_s, stamp_ns, name, *(xyz[j].tolist() if present[j] else ("", "", ""))]
            for j, name in enumerate(JOINT_NAMES)
        )
        self.frames += 1

    def _add(self, topic: str, stamp_ns: int, data: bytes) -> None:
        self._mcap.add_message(
            channel_id=self._channels[topic],
            log_time=stamp_ns,
            publish_time=stamp_ns,
            data=data,
            sequence=self.frames,
        )

"""Settings of the recording stage: which topic carries what, and how files are written.

Every topic name is a setting so that recordings of other tools work through the configuration
alone. Where a topic left at its default is absent from a session, the single topic of the right
kind takes its place (see :mod:`voodoo_cli.recording.session`); an empty name switches the
stream off.
"""

from dataclasses import dataclass


@dataclass
class RecordingConfig:
    """Topic names of ``recording-format.md`` and reading/writing settings."""

    depth_topic: str = "/tof/depth"
    depth_info_topic: str = "/tof/camera_info"
    left_topic: str = "/stereo/left/image_raw"
    left_info_topic: str = "/stereo/left/camera_info"
    right_topic: str = "/stereo/right/image_raw"
    right_info_topic: str = "/stereo/right/camera_info"
    tf_static_topic: str = "/tf_static"
    ground_truth_topic: str = "/ground_truth/tf"
    #: JSON messages of external keypoints or markers (schema: voodoo_cli/frontends/external.py).
    external_topic: str = "/voodoo/external"
    #: How many driving messages may wait for a lagging stream (file order is not stamp order)
    #: before a frame is given out without it; bounds the reader's memory.
    max_pending_frames: int = 32
    #: Uncompressed size at which files voodoo writes start a new chunk.
    chunk_size_bytes: int = 1048576

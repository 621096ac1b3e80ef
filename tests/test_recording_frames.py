"""Frames by stamp, topic roles and fallbacks, image encodings and camera infos."""

from __future__ import annotations

import tracemalloc
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from mcap.writer import Writer

from recording_sessions import STEREO_SIZE, TOF_SIZE, camera, color_pixels, depth_pixels, write_session
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording import images, messages
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.frames import Transform
from voodoo_cli.recording.session import Session, world_poses
from voodoo_cli.recording.writer import SessionWriter


def joined(stamps_driver, stamps_other, period):
    """Brute force: per driver stamp, the nearest other stamp within half a period (or None)."""
    out = []
    for t in stamps_driver:
        near = [s for s in stamps_other if abs(s - t) <= period / 2 + 1e-9]
        out.append(min(near, key=lambda s: abs(s - t)) if near else None)
    return out


@pytest.mark.parametrize(
    "tof_period, stereo_period, offset, driver",
    [(0.05, 0.1, 0.004, "depth"), (0.1, 0.05, 0.004, "left"), (0.05, 0.1, 0.03, "depth"), (0.05, 0.05, 0.02, "depth")],
)
def test_fastest_stream_drives_and_others_join_within_half_a_period(tmp_path, tof_period, stereo_period, offset, driver):
    path = tmp_path / "s.mcap"
    written = write_session(path, frames=10, tof_period=tof_period, stereo_period=stereo_period, stereo_offset=offset)
    session = Session.open(path)
    assert session.driver == driver
    period = min(tof_period, stereo_period)
    assert session.frame_period == pytest.approx(period, rel=1e-6)
    frames = list(session.frames())
    depth_stamps = [s for s, _ in written.images["/tof/depth"]]
    left_stamps = [s for s, _ in written.images["/stereo/left/image_raw"]]
    driver_stamps, other_role, other_stamps = (
        (depth_stamps, "left", left_stamps) if driver == "depth" else (left_stamps, "depth", depth_stamps))
    assert [f.index for f in frames] == list(range(len(driver_stamps)))
    assert [f.stamp for f in frames] == pytest.approx(driver_stamps, abs=1e-9)
    got = [getattr(f, other_role).stamp if getattr(f, other_role) is not None else None for f in frames]
    want = joined(driver_stamps, other_stamps, period)
    assert [g is None for g in got] == [w is None for w in want]
    assert [g for g in got if g is not None] == pytest.approx([w for w in want if w is not None], abs=1e-9)
    assert all((f.left is None) == (f.right is None) for f in frames)


@pytest.mark.parametrize("tof_period, stereo_period", [(0.05, 0.1), (0.1, 0.05)])
def test_frames_of_some_images_only_are_the_same_frames_without_the_others(tmp_path, tof_period, stereo_period):
    path = tmp_path / "s.mcap"
    write_session(path, frames=10, tof_period=tof_period, stereo_period=stereo_period, stereo_offset=0.004)
    session = Session.open(path)
    every = list(session.frames())
    for images_wanted in ({"depth"}, {"left", "right"}, {"left"}, set()):
        some = list(session.frames(images=images_wanted, ground_truth=False))
        assert [(f.index, f.stamp_ns) for f in some] == [(f.index, f.stamp_ns) for f in every]
        for a, b in zip(every, some):
            assert b.ground_truth is None
            assert set(b.world_from_camera) == set(a.world_from_camera)
            for role in ("depth", "left", "right"):
                mine, theirs = getattr(b, role), getattr(a, role)
                if role not in images_wanted:
                    assert mine is None
                elif theirs is None:
                    assert mine is None
                else:
                    pixels = "depth" if role == "depth" else "rgb"
                    assert mine.stamp == theirs.stamp
                    np.testing.assert_array_equal(getattr(mine, pixels), getattr(theirs, pixels))


def test_stream_late_in_file_order_still_joins_its_frames(tmp_path):
    """A recorder may write a stream's messages well after others of the same stamp."""
    path = tmp_path / "late.mcap"
    rng = np.random.default_rng(1)
    tof, left = camera("tof", TOF_SIZE), camera("left", STEREO_SIZE)
    stamps = [10.0 + 0.05 * i for i in range(12)]
    lag = 4  # stereo messages follow the ToF message 4 frames after their own stamp
    with SessionWriter(path) as w:
        w.write_camera_info("/tof/camera_info", stamps[0], tof)
        w.write_camera_info("/stereo/left/camera_info", stamps[0], left)
        for i in range(len(stamps) + lag):
            if i < len(stamps):
                w.write_image("/tof/depth", stamps[i], "tof", depth_pixels(rng, "16UC1"), "16UC1")
            if i >= lag and (i - lag) % 2 == 0:
                w.write_image("/stereo/left/image_raw", stamps[i - lag] + 0.001, "left", color_pixels(rng, "rgb8"), "rgb8")
    frames = list(Session.open(path).frames())
    assert len(frames) == len(stamps)
    assert [f.left is not None for f in frames] == [i % 2 == 0 for i in range(len(stamps))]
    assert all(f.right is None and f.ground_truth is None for f in frames)


def test_only_tof_or_only_stereo_is_a_valid_session(tmp_path):
    write_session(tmp_path / "tof.mcap", stereo=False)
    write_session(tmp_path / "stereo.mcap", tof=False, ground_truth=False)
    tof_frames = list(Session.open(tmp_path / "tof.mcap").frames())
    assert len(tof_frames) == 8 and all(f.depth is not None and f.left is None for f in tof_frames)
    stereo = Session.open(tmp_path / "stereo.mcap")
    assert set(stereo.cameras) == {"left", "right"} and not stereo.has_ground_truth
    frames = list(stereo.frames())
    assert len(frames) == 4 and all(f.depth is None and f.left is not None and f.right is not None for f in frames)


RENAMED = {
    "/tof/depth": "/kinect/depth/image",
    "/tof/camera_info": "/kinect/depth/info",
    "/stereo/left/image_raw": "/bumblebee/image_left",
    "/stereo/left/camera_info": "/bumblebee/info_left",
    "/stereo/right/image_raw": "/bumblebee/image_right",
    "/stereo/right/camera_info": "/bumblebee/info_right",
    "/tf_static": "/robot/tf_static",
    "/ground_truth/tf": "/mocap/joints",
}


def test_absent_default_topics_fall_back_to_the_single_topic_of_their_kind(tmp_path):
    path = tmp_path / "renamed.mcap"
    write_session(path, topics=RENAMED, stereo=False)
    session = Session.open(path)
    assert session.roles == {
        "depth": "/kinect/depth/image", "depth_info": "/kinect/depth/info",
        "tf_static": "/robot/tf_static", "ground_truth": "/mocap/joints",
    }
    assert len(list(session.frames())) == 8


def test_two_colour_topics_are_ambiguous_until_named_in_the_settings(tmp_path):
    path = tmp_path / "renamed.mcap"
    write_session(path, topics=RENAMED)
    session = Session.open(path)
    assert "left" not in session.roles and "right" not in session.roles
    assert session.roles["depth"] == "/kinect/depth/image"
    config = RecordingConfig(left_topic="/bumblebee/image_left", right_topic="/bumblebee/image_right",
                             left_info_topic="/bumblebee/info_left")
    named = Session.open(path, config)
    assert named.roles["left"] == "/bumblebee/image_left"
    assert named.roles["right_info"] == "/bumblebee/info_right"  # by the right image's frame id
    assert set(named.cameras) == {"tof", "left", "right"}


def test_a_topic_named_in_the_settings_must_exist_and_have_the_right_type(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path)
    with pytest.raises(VoodooError, match=r"/no/such \(recording.depth_topic\) is not in .*it has: .*/tof/depth \(sensor_msgs/msg/Image\)"):
        Session.open(path, RecordingConfig(depth_topic="/no/such"))
    with pytest.raises(VoodooError, match=r"/tof/camera_info \(recording.depth_topic\) is a sensor_msgs/msg/CameraInfo"):
        Session.open(path, RecordingConfig(depth_topic="/tof/camera_info"))


def test_an_empty_topic_name_switches_a_stream_off(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path)
    session = Session.open(path, RecordingConfig(left_topic="", right_topic=""))
    assert session.driver == "depth"
    assert all(f.left is None and f.right is None for f in session.frames())


def image_message(pixels: np.ndarray, encoding: str, *, pad: int = 0, bigendian: bool = False):
    h, w = pixels.shape[:2]
    stored = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<"))
    rows = stored.reshape(h, -1).view(np.uint8)
    padded = np.zeros((h, rows.shape[1] + pad), np.uint8)
    padded[:, : rows.shape[1]] = rows
    return SimpleNamespace(encoding=encoding, height=h, width=w, step=padded.shape[1],
                           is_bigendian=int(bigendian), data=padded.tobytes())


@pytest.mark.parametrize("encoding", list(images.ENCODINGS))
@pytest.mark.parametrize("pad, bigendian", [(0, False), (6, False), (3, True)])
def test_pixels_honour_step_and_byte_order(encoding, pad, bigendian):
    rng = np.random.default_rng(2)
    dtype, channels = images.ENCODINGS[encoding]
    shape = (5, 7) if channels == 1 else (5, 7, channels)
    pixels = (rng.uniform(0, 200, shape)).astype(dtype)
    got = images.decode_pixels(image_message(pixels, encoding, pad=pad, bigendian=bigendian), "/t")
    assert got.dtype == dtype and np.array_equal(got, pixels)


def test_bad_pixel_buffers_and_encodings_are_one_clear_error():
    msg = image_message(np.zeros((4, 4), np.uint16), "16UC1")
    msg.step = 4  # less than a row of 16-bit pixels
    with pytest.raises(VoodooError, match="/d is 4x4 16UC1 but has step 4"):
        images.decode_pixels(msg, "/d")
    with pytest.raises(VoodooError, match=r"encoding 'yuv422'"):
        images.decode_pixels(image_message(np.zeros((2, 2), np.uint16), "yuv422"), "/d")
    with pytest.raises(VoodooError, match="voodoo reads 16UC1, 32FC1 there"):
        images.depth_metres(np.zeros((2, 2), np.uint8), "mono8", "/d")


def test_unknown_encoding_in_a_session_fails_its_frames(tmp_path):
    path = tmp_path / "s.mcap"
    with SessionWriter(path) as w:
        w.write_camera_info("/tof/camera_info", 1.0, camera("tof", TOF_SIZE))
        w.write_image("/tof/depth", 1.0, "tof", np.zeros(TOF_SIZE[::-1], np.uint8), "mono8")
    session = Session.open(path, RecordingConfig())
    with pytest.raises(VoodooError, match=r"image on /tof/depth has encoding 'mono8'; voodoo reads 16UC1, 32FC1"):
        list(session.frames())


def test_calibration_of_another_size_than_its_images_is_refused(tmp_path):
    path = tmp_path / "s.mcap"
    with SessionWriter(path) as w:
        w.write_camera_info("/tof/camera_info", 1.0, camera("tof", (32, 24)))
        w.write_image("/tof/depth", 1.0, "tof", np.ones(TOF_SIZE[::-1], np.uint16), "16UC1")
    with pytest.raises(VoodooError, match=r"camera info /tof/camera_info is 32x24 but the images on /tof/depth are 16x12"):
        list(Session.open(path).frames())


def test_image_without_camera_info_is_refused_when_frames_are_asked(tmp_path):
    path = tmp_path / "s.mcap"
    with SessionWriter(path) as w:
        w.write_image("/tof/depth", 1.0, "tof", np.ones(TOF_SIZE[::-1], np.uint16), "16UC1")
    session = Session.open(path)
    with pytest.raises(VoodooError, match="image topic /tof/depth has no camera info"):
        session.frames()


ROS1_CAMERA_INFO = messages.schema_text(messages.CAMERA_INFO).replace("float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p",
                                                                        "float64[] D\nfloat64[9] K\nfloat64[9] R\nfloat64[12] P")


def test_camera_info_with_ros1_upper_case_fields_is_read(tmp_path):
    path = tmp_path / "ros1.mcap"
    cam = camera("tof", TOF_SIZE)
    fields = messages.camera_info_dict(5_000_000_000, cam)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        schema = w.register_schema(messages.CAMERA_INFO, "ros2msg", ROS1_CAMERA_INFO.encode())
        channel = w.register_channel("/tof/camera_info", "cdr", schema)
        # CDR is positional: the ROS 2 encoder writes the bytes the ROS 1 spelling describes.
        w.add_message(channel, 5_000_000_000, messages.make_encoder(messages.CAMERA_INFO)(fields), 5_000_000_000)
        w.finish()
    got = Session.open(path).cameras["tof"]
    for a in "kdrp":
        assert np.array_equal(getattr(got, a), getattr(cam, a))


def test_camera_poses_compose_along_a_chain_to_world():
    base = Transform(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), np.array([1.0, 2, 0]))
    mount = Transform(np.eye(3), np.array([0.0, 0, 1.5]))
    poses = world_poses({"base": ("world", base), "cam": ("base", mount), "lost": ("elsewhere", mount)})
    assert set(poses) == {"base", "cam"}
    p = np.array([0.3, -0.2, 2.0])
    np.testing.assert_allclose(poses["cam"].apply(p), base.apply(mount.apply(p)))


def peak_bytes_reading_frames(path: Path) -> tuple[int, int]:
    """Peak traced bytes while reading all frames of ``path``, and the number of frames."""
    session = Session.open(path)
    tracemalloc.start()
    try:
        count = sum(1 for _ in session.frames())
        return tracemalloc.get_traced_memory()[1], count
    finally:
        tracemalloc.stop()


def test_reading_frames_takes_memory_independent_of_the_session_length(tmp_path):
    for frames in (30, 240):
        write_session(tmp_path / f"{frames}.mcap", frames=frames, chunk_size_bytes=8000)
    short, n_short = peak_bytes_reading_frames(tmp_path / "30.mcap")
    long, n_long = peak_bytes_reading_frames(tmp_path / "240.mcap")
    assert (n_short, n_long) == (30, 240)
    assert long < 1.5 * short


STRING_IDL = """module std_msgs {
  module msg {
    struct String {
      string data;
    };
  };
};
"""


@pytest.mark.parametrize("text", [STRING_IDL, "=" * 80 + "\nIDL: std_msgs/msg/String\n" + STRING_IDL])
def test_ros2idl_schemas_decode(text):
    raw = bytes(messages.TYPESTORE.serialize_cdr(
        messages.TYPESTORE.types["std_msgs/msg/String"](data="hello"), "std_msgs/msg/String"))
    assert messages.make_decoder("std_msgs/msg/String", "ros2idl", text)(raw).data == "hello"
    with pytest.raises(VoodooError, match="voodoo reads ros2msg and ros2idl"):
        messages.make_decoder("std_msgs/msg/String", "jsonschema", text)

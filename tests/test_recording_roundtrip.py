"""SessionWriter -> Session round trips: pixels to the bit, cameras, poses, ground truth, metadata."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from recording_sessions import STEREO_SIZE, TOF_SIZE, write_session
from voodoo_cli.recording import images
from voodoo_cli.recording.frames import ColorImage, DepthImage
from voodoo_cli.recording.reader import read_messages
from voodoo_cli.recording.session import Session
from voodoo_cli.recording.writer import SessionWriter


def raw_pixels(session: Session, topic: str) -> list[tuple[float, str, np.ndarray]]:
    out = []
    for raw in read_messages(session.files, [topic]):
        m = raw.message
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        out.append((stamp, m.encoding, images.decode_pixels(m, topic)))
    return out


@pytest.mark.parametrize("depth_encoding", ["16UC1", "32FC1"])
@pytest.mark.parametrize("color_encoding", ["rgb8", "bgr8", "mono8"])
def test_pixels_round_trip_to_the_bit(tmp_path, depth_encoding, color_encoding):
    path = tmp_path / "s.mcap"
    written = write_session(path, depth_encoding=depth_encoding, color_encoding=color_encoding)
    session = Session.open(path)
    for topic, expected in written.images.items():
        got = raw_pixels(session, topic)
        assert len(got) == len(expected)
        for (stamp, encoding, pixels), (want_stamp, want) in zip(got, expected):
            assert stamp == pytest.approx(want_stamp, abs=1e-9)
            assert pixels.dtype == want.dtype and pixels.shape == want.shape
            assert pixels.tobytes() == want.tobytes()


def test_frames_convert_depth_to_metres_and_colour_to_rgb(tmp_path):
    path = tmp_path / "s.mcap"
    written = write_session(path, depth_encoding="16UC1", color_encoding="bgr8")
    frames = list(Session.open(path).frames())
    depth_written = dict(written.images["/tof/depth"])
    left_written = dict(written.images["/stereo/left/image_raw"])
    assert len(frames) == len(depth_written)
    joined_left = 0
    for frame in frames:
        mm = depth_written[min(depth_written, key=lambda s: abs(s - frame.stamp))]
        d = frame.depth.depth
        assert d.dtype == np.float32 and d.shape == (TOF_SIZE[1], TOF_SIZE[0])
        assert np.array_equal(np.isnan(d), mm == 0)
        valid = mm > 0
        assert np.array_equal(d[valid], (mm[valid] / 1000.0).astype(np.float32))
        if frame.left is not None:
            joined_left += 1
            bgr = left_written[min(left_written, key=lambda s: abs(s - frame.left.stamp))]
            assert frame.left.rgb.shape == (STEREO_SIZE[1], STEREO_SIZE[0], 3)
            assert np.array_equal(frame.left.rgb, bgr[:, :, ::-1])
    assert joined_left == len(left_written)


def test_mono8_is_repeated_and_32fc1_zero_is_no_return(tmp_path):
    path = tmp_path / "s.mcap"
    written = write_session(path, depth_encoding="32FC1", color_encoding="mono8")
    frame = next(Session.open(path).frames())
    metres = written.images["/tof/depth"][0][1]
    assert np.isnan(frame.depth.depth[0, :3]).all()
    assert np.array_equal(frame.depth.depth[1:], metres[1:])
    grey = written.images["/stereo/left/image_raw"][0][1]
    assert np.array_equal(frame.left.rgb, np.repeat(grey[:, :, None], 3, axis=2))


def test_cameras_poses_ground_truth_and_metadata_round_trip(tmp_path):
    path = tmp_path / "s.mcap"
    written = write_session(path)
    session = Session.open(path)
    for name, topic in (("tof", "/tof/camera_info"), ("left", "/stereo/left/camera_info"), ("right", "/stereo/right/camera_info")):
        got, want = session.cameras[name], written.cameras[topic]
        assert (got.frame_id, got.width, got.height, got.distortion_model) == (
            want.frame_id, want.width, want.height, want.distortion_model)
        for a in ("k", "d", "r", "p"):
            assert np.asarray(getattr(got, a)).tobytes() == np.asarray(getattr(want, a), dtype=np.float64).tobytes()
    assert session.cameras["right"].baseline == pytest.approx(0.09)
    assert set(session.static_transforms) == set(written.poses)
    for frame_id, pose in written.poses.items():
        got = session.static_transforms[frame_id]
        assert got.translation.tobytes() == pose.translation.tobytes()
        np.testing.assert_allclose(got.rotation, pose.rotation, atol=1e-12)
    truth = list(session.ground_truth())
    assert len(truth) == len(written.ground_truth)
    for (stamp, joints), (want_stamp, want) in zip(truth, written.ground_truth):
        assert stamp == pytest.approx(want_stamp, abs=1e-9)
        assert set(joints) == set(want)
        assert all(joints[j].tobytes() == want[j].tobytes() for j in want)
    assert session.metadata == written.metadata
    assert session.sequence == written.metadata["voodoo.sequence"]
    assert session.has_ground_truth


def test_frames_carry_poses_and_ground_truth_of_their_stamp(tmp_path):
    path = tmp_path / "s.mcap"
    written = write_session(path)
    frames = list(Session.open(path).frames())
    truth = dict(written.ground_truth)
    for frame in frames:
        assert set(frame.world_from_camera) == set(written.poses)
        want = truth[min(truth, key=lambda s: abs(s - frame.stamp))]
        assert frame.ground_truth is not None
        assert all(np.array_equal(frame.ground_truth[j], want[j]) for j in want)


LAYOUTS = [
    dict(compression="zstd"),
    dict(compression="lz4"),
    dict(compression="none"),
    dict(compression="zstd", chunked=False),
    dict(compression="lz4", indexed=False),
    dict(compression="none", chunked=False, indexed=False),
    dict(compression="zstd", chunk_size_bytes=1000),  # one message a chunk
]


def image_signature(image: DepthImage | ColorImage | None):
    if image is None:
        return None
    pixels = image.depth if isinstance(image, DepthImage) else image.rgb
    return image.stamp, image.frame_id, np.nan_to_num(pixels, nan=-1.0).tobytes()


def frame_signature(session: Session) -> list:
    """Everything the frames of ``session`` carry, in comparable form."""
    out = []
    for f in session.frames():
        truth = None if f.ground_truth is None else sorted((k, v.tobytes()) for k, v in f.ground_truth.items())
        out.append([f.index, f.stamp, *(image_signature(i) for i in (f.depth, f.left, f.right)), truth])
    return out


def test_every_layout_reads_the_same(tmp_path):
    reference = None
    for i, layout in enumerate(LAYOUTS):
        path = tmp_path / f"s{i}.mcap"
        write_session(path, **layout)
        session = Session.open(path)
        assert session.contents[0].indexed == layout.get("indexed", True)
        assert session.contents[0].chunked == layout.get("chunked", True)
        summary = ([(t.name, t.type, t.count, round(t.rate, 9)) for t in session.topics], session.metadata,
                   round(session.duration, 9), session.frame_period, session.driver)
        signature = frame_signature(session)
        if reference is None:
            reference = (summary, signature)
            assert len(signature) == 8
        assert (summary, signature) == reference, layout


def test_bag_folder_of_split_files_reads_as_one_session(tmp_path):
    whole = write_session(tmp_path / "whole.mcap", frames=8)
    bag = tmp_path / "bag"
    bag.mkdir()
    # Two halves with the same content as the whole, split by stamp as rosbag2 splits by time.
    session = Session.open(tmp_path / "whole.mcap")
    names = ["bag_0.mcap", "bag_1.mcap"]
    cut = 100.0 + 4 * 0.05 - 1e-6
    for name, keep in zip(names, (lambda s: s < cut, lambda s: s >= cut)):
        with SessionWriter(bag / name) as w:
            if name == names[0]:
                for key, data in whole.metadata.items():
                    w.add_metadata(key, data)
                w.write_static_transforms(100.0, whole.poses)
            events = []
            for topic, items in whole.images.items():
                info = topic.replace("depth", "camera_info").replace("image_raw", "camera_info")
                for stamp, pixels in items:
                    if keep(stamp):
                        events.append((stamp, topic, info, pixels))
            for stamp, topic, info, pixels in sorted(events, key=lambda e: e[0]):
                w.write_camera_info(info, stamp, whole.cameras[info])
                encoding = "16UC1" if pixels.dtype == np.uint16 else "rgb8"
                w.write_image(topic, stamp, whole.cameras[info].frame_id, pixels, encoding)
                if topic == "/tof/depth":
                    w.write_ground_truth(stamp, dict(whole.ground_truth)[stamp])
    (bag / "metadata.yaml").write_text(yaml.safe_dump(
        {"rosbag2_bagfile_information": {"relative_file_paths": names, "storage_identifier": "mcap"}}))
    split = Session.open(bag)
    assert split.files == [bag / n for n in names]
    assert {t.name: t.count for t in split.topics} == {t.name: t.count for t in session.topics}
    assert split.metadata == session.metadata
    assert frame_signature(split) == frame_signature(session)


def test_integer_stamps_are_written_and_read_to_the_nanosecond(tmp_path):
    from recording_sessions import camera

    path = tmp_path / "ns.mcap"
    stamps = [1_700_000_000_123_456_789 + k * 50_000_001 for k in range(4)]
    cam = camera("tof", TOF_SIZE)
    with SessionWriter(path) as w:
        for ns in stamps:
            w.write_camera_info("/tof/camera_info", ns, cam)
            w.write_image("/tof/depth", ns, "tof", np.full(TOF_SIZE[::-1], 1000, np.uint16), "16UC1")
            w.write_ground_truth(ns + 1, {"l_wrist": np.array([1.0, 2.0, 3.0])})
    session = Session.open(path)
    assert [f.stamp_ns for f in session.frames()] == stamps
    assert session.ground_truth_arrays()[0].tolist() == [ns + 1 for ns in stamps]

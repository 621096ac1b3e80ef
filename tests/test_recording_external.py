"""External keypoints and markers travel from a JSON channel of the recording to the tracker input."""

from __future__ import annotations

import numpy as np

from voodoo_cli.config import Config
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.recording.info import describe_session
from voodoo_cli.recording.session import Session
from voodoo_cli.recording.writer import SessionWriter

K = np.array([[180.0, 0.0, 79.5], [0.0, 180.0, 61.5], [0.0, 0.0, 1.0]])
TOF = CameraModel("tof_optical_frame", 160, 124, K, np.zeros(5), np.eye(3), np.hstack([K, np.zeros((3, 1))]))


def _session(path, n_frames=5):
    with SessionWriter(path) as writer:
        writer.write_static_transforms(0.0, {"tof_optical_frame": Transform(np.eye(3), np.zeros(3))})
        for i in range(n_frames):
            stamp = 100.0 + 0.05 * i
            writer.write_camera_info("/tof/camera_info", stamp, TOF)
            writer.write_image("/tof/depth", stamp, "tof_optical_frame", np.full((124, 160), 2000, np.uint16), "16UC1")
            if i % 2 == 0:  # markers at half the rate: frames in between get none
                writer.write_external(stamp + 0.01, {
                    "type": "markers_3d", "frame_id": "world",
                    "markers": [{"name": "l_wrist", "position": [0.1 * i, 0.0, 1.0], "confidence": 1.0}],
                })
    return path


def test_external_messages_join_the_frames_within_half_a_period(tmp_path):
    session = Session.open(_session(tmp_path / "s.mcap"))
    assert session.roles["external"] == "/voodoo/external"
    frames = list(session.frames())
    assert [len(f.external) for f in frames] == [1, 0, 1, 0, 1]
    assert frames[2].external[0]["markers"][0]["position"] == [0.2, 0.0, 1.0]
    assert abs(frames[2].external[0]["stamp"] - 100.11) < 1e-9
    assert "external keypoint lines and marker points" in describe_session(tmp_path / "s.mcap", Config().recording)


def test_external_markers_become_point_relations_of_the_tracker(tmp_path):
    frames = list(Session.open(_session(tmp_path / "s.mcap")).frames())
    measurements = FrontEnds(Config().frontends, parse_inputs("external")).measure(frames[4])
    relations = measurements.point_relations
    assert len(relations) == 1 and relations[0].model_points == ("l_wrist",)
    np.testing.assert_allclose(relations[0].points, [[0.4, 0.0, 1.0]])
    assert not measurements.free  # ToF is not among the chosen inputs

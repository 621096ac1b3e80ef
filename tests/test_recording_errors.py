"""Bad input: one clear VoodooError line; cut files read up to the cut with one warning; the CLI."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from recording_sessions import write_session
from voodoo_cli.cli import app
from voodoo_cli.errors import VoodooError
from voodoo_cli.paths import shared_data_dir
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.info import describe_session
from voodoo_cli.recording.session import Session
from test_recording_roundtrip import frame_signature


def test_missing_path(tmp_path):
    with pytest.raises(VoodooError, match="session not found"):
        Session.open(tmp_path / "absent.mcap")


@pytest.mark.parametrize("content", [b"", b"\x89MCA", b"hello, this is text\n" * 10])
def test_a_file_that_is_not_mcap(tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    with pytest.raises(VoodooError, match="is not an MCAP file"):
        Session.open(path)


def test_folder_without_mcap_files_and_metadata_naming_missing_files(tmp_path):
    with pytest.raises(VoodooError, match="without MCAP files"):
        Session.open(tmp_path)
    (tmp_path / "metadata.yaml").write_text(yaml.safe_dump(
        {"rosbag2_bagfile_information": {"relative_file_paths": ["b_0.mcap", "b_1.mcap"]}}))
    write_session(tmp_path / "b_0.mcap")
    with pytest.raises(VoodooError, match="lists files that are not in .*: b_1.mcap"):
        Session.open(tmp_path)
    (tmp_path / "metadata.yaml").write_text("just: [text")
    with pytest.raises(VoodooError, match="not a rosbag2 metadata file"):
        Session.open(tmp_path)


def test_folder_without_metadata_reads_its_splits_in_number_order(tmp_path):
    for i in (10, 2, 1):
        write_session(tmp_path / f"b_{i}.mcap", frames=2, start=float(i))
    session = Session.open(tmp_path)
    assert [f.name for f in session.files] == ["b_1.mcap", "b_2.mcap", "b_10.mcap"]
    stamps = [f.stamp for f in session.frames()]
    assert stamps == sorted(stamps) and len(stamps) == 6


def warnings_in(captured) -> list[str]:
    return [line for line in captured.err.splitlines() if line.startswith("warning:")]


@pytest.mark.parametrize("layout", [dict(compression="zstd", chunk_size_bytes=3000), dict(compression="none", chunked=False)])
@pytest.mark.parametrize("fraction", [0.5, 0.77])
def test_a_cut_file_reads_up_to_the_cut_with_one_warning(tmp_path, capsys, layout, fraction):
    whole = tmp_path / "whole.mcap"
    write_session(whole, frames=20, **layout)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    full = frame_signature(Session.open(whole))
    capsys.readouterr()

    session = Session.open(cut)
    partial = frame_signature(session)
    assert session.truncated
    assert 0 < len(partial) < len(full)
    # Every frame before the cut is as in the whole file; the last may miss a stream cut off.
    assert partial[:-1] == full[: len(partial) - 1]
    assert partial[-1][:3] == full[len(partial) - 1][:3]
    assert list(session.ground_truth())
    lines = warnings_in(capsys.readouterr())
    assert len(lines) == 1 and "was cut at byte" in lines[0] and str(cut) in lines[0]
    assert "truncated: yes" in describe_session(cut, RecordingConfig())


def test_a_file_without_its_end_is_cut_even_at_a_record_boundary(tmp_path, capsys):
    whole = tmp_path / "whole.mcap"
    write_session(whole, compression="none", chunked=False, indexed=False)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:-8])  # only the closing magic is missing
    session = Session.open(cut)
    assert session.truncated
    assert frame_signature(session) == frame_signature(Session.open(whole))
    assert len(warnings_in(capsys.readouterr())) == 1


def test_a_damaged_chunk_is_one_clear_error(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path, compression="zstd", frames=4)
    data = bytearray(path.read_bytes())
    middle = len(data) // 3
    data[middle : middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(VoodooError, match="damaged"):
        list(Session.open(path).frames())


def shared_bag(name: str):
    root = shared_data_dir()
    if root is None or not (root / "rosbag2" / name).exists():
        pytest.skip("the shared rosbag2 data (../shared/data/rosbag2) is not on this machine")
    return root / "rosbag2" / name


@pytest.mark.parametrize(
    "name, topics",
    [
        ("talker", ["/topic (std_msgs/msg/String)", "/rosout (rcl_interfaces/msg/Log)"]),
        ("talker/talker.mcap", ["/topic (std_msgs/msg/String)", "/parameter_events (rcl_interfaces/msg/ParameterEvent)"]),
        ("wbag", ["AAA (std_msgs/msg/String)", "HHH (std_msgs/msg/String)"]),
    ],
)
def test_real_rosbag2_bags_read_and_refuse_frames_naming_their_topics(name, topics):
    path = shared_bag(name)
    session = Session.open(path)
    assert not session.truncated and session.topics
    counts = {t.name: t.count for t in session.topics}
    if name == "wbag":
        assert len(session.files) == 5
        info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert sum(counts.values()) == info["message_count"]
        assert counts == {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    else:
        assert counts["/topic"] == 10 and counts["/rosout"] == 10
    text = describe_session(path, RecordingConfig())
    assert "tracker inputs:\n  none" in text and "ground truth: no" in text
    with pytest.raises(VoodooError) as error:
        session.frames()  # refused by the call itself, before reading
    message = str(error.value)
    assert "no depth or stereo image topic" in message and "\n" not in message
    assert all(t in message for t in topics)


def test_real_bag_messages_decode_by_their_own_schemas():
    from voodoo_cli.recording.reader import read_messages

    session = Session.open(shared_bag("talker"))
    texts = [raw.message.data for raw in read_messages(session.files, ["/topic"])]
    assert len(texts) == 10 and all(isinstance(t, str) and t for t in texts)


def test_cli_info_on_a_written_session_and_on_bad_input(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path)
    runner = CliRunner()
    result = runner.invoke(app, ["info", str(path)])
    assert result.exit_code == 0, result.output
    for part in ("/tof/depth", "16UC1 16x12", "ToF depth -> free 3D points", "stereo pair -> free 3D points",
                 "ground truth: yes", "voodoo.sequence: movement=wave", "truncated: no", "baseline 0.0900 m"):
        assert part in result.stdout
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("not a recording\n")
    for bad in (tmp_path / "absent.mcap", tmp_path / "empty", tmp_path / "notes.txt"):
        result = runner.invoke(app, ["info", str(bad)])
        assert result.exit_code != 0
        assert "Traceback" not in result.output and isinstance(result.exception, SystemExit)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("voodoo: error:")


def test_cli_info_with_settings_naming_a_missing_topic(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path, stereo=False)
    settings = tmp_path / "c.yaml"
    settings.write_text("recording:\n  depth_topic: /camera/depth\n")
    result = CliRunner().invoke(app, ["info", str(path), "--config", str(settings)])
    assert result.exit_code != 0
    (line,) = result.stderr.strip().splitlines()
    assert "/camera/depth (recording.depth_topic) is not in" in line and "/tof/depth (sensor_msgs/msg/Image)" in line


def test_writer_leaves_nothing_behind_on_an_exception(tmp_path):
    from voodoo_cli.recording.writer import SessionWriter

    path = tmp_path / "s.mcap"
    with pytest.raises(RuntimeError):
        with SessionWriter(path) as w:
            w.write_image("/tof/depth", 1.0, "tof", np.zeros((2, 2), np.uint16), "16UC1")
            raise RuntimeError("generator failed")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(VoodooError, match="a 16UC1 image must be"):
        with SessionWriter(path) as w:
            w.write_image("/tof/depth", 1.0, "tof", np.zeros((2, 2), np.float32), "16UC1")
    assert list(tmp_path.iterdir()) == []


def test_a_chunk_of_an_unknown_compression_is_named(tmp_path):
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, Header

    from voodoo_cli.recording.reader import MAGIC

    builder = RecordBuilder()
    Header(profile="ros2", library="test").write(builder)
    Chunk(compression="bz2", data=b"BZh9", message_end_time=0, message_start_time=0,
          uncompressed_crc=0, uncompressed_size=4).write(builder)
    path = tmp_path / "bz2.mcap"
    path.write_bytes(MAGIC + builder.end())
    with pytest.raises(VoodooError, match=r"chunk compressed with 'bz2' at byte \d+; voodoo reads none, zstd, lz4"):
        Session.open(path)

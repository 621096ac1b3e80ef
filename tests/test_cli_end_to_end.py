"""The commands end to end through Typer's test runner, on generated sessions with ground truth.

Outputs must exist, parse and agree with each other; bad input must give one clear line and a
non-zero exit code.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from voodoo_cli.cli import app
from voodoo_cli.paths import shared_data_dir
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import generate_session
from voodoo_cli.tracks.reader import read_track

runner = CliRunner()


@pytest.fixture(scope="module")
def sequences(tmp_path_factory) -> Path:
    """Two short generated sequences with ground truth (2 s each)."""
    folder = tmp_path_factory.mktemp("sequences")
    config = dataclasses.replace(SynthConfig(), duration_s=2.0)
    generate_session(folder / "wave_s00.mcap", "wave", 0, seed=0, config=config)
    generate_session(folder / "bow_s01.mcap", "bow", 1, seed=2, config=config)
    return folder


def _invoke(*args: str):
    result = runner.invoke(app, list(args))
    return result


def _assert_one_line_error(result, *needles: str) -> None:
    assert result.exit_code != 0
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_track_writes_agreeing_mcap_and_csv(sequences, tmp_path):
    out = tmp_path / "out"
    result = _invoke("track", str(sequences / "wave_s00.mcap"), "-o", str(out), "--no-progress")
    assert result.exit_code == 0, result.output
    assert "tracked 40 frames" in result.output
    assert (out / "tracks.mcap").is_file() and (out / "tracks.csv").is_file()
    from_mcap = read_track(out / "tracks.mcap")
    from_csv = read_track(out / "tracks.csv")
    assert from_mcap.joints.shape == (40, len(JOINT_NAMES), 3)
    np.testing.assert_allclose(from_csv.stamps, from_mcap.stamps, atol=1e-6)
    np.testing.assert_allclose(from_csv.joints, from_mcap.joints, atol=1e-6, equal_nan=True)
    with open(out / "tracks.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert set(rows[0]) == {"frame", "stamp", "stamp_ns", "joint", "x", "y", "z"}
    assert {row["joint"] for row in rows} == set(JOINT_NAMES)
    # the person was found and followed: most joints are output in most frames
    assert np.isfinite(from_mcap.joints).mean() > 0.9
    # the body's estimated proportions: in the summary and a voodoo.body metadata record
    assert "body " in result.output and "shoulders " in result.output
    from mcap.reader import make_reader
    with open(out / "tracks.mcap", "rb") as handle:
        metadata = {m.name: m.metadata for m in make_reader(handle).iter_metadata()}
    body = metadata["voodoo.body"]
    assert 1.4 < float(body["height_m"]) < 2.1
    assert 0.12 < float(body["shoulder_width_m"]) < 0.26 and 0.5 < float(body["leg_length_m"]) < 1.1


def test_export_bvh_after_track(sequences, tmp_path):
    out = tmp_path / "out"
    assert _invoke("track", str(sequences / "bow_s01.mcap"), "-o", str(out), "--no-progress").exit_code == 0
    bvh = tmp_path / "bow.bvh"
    result = _invoke("export", str(out / "tracks.mcap"), "--bvh", str(bvh))
    assert result.exit_code == 0, result.output
    text = bvh.read_text()
    assert text.startswith("HIERARCHY") and "MOTION" in text
    frames_line = next(line for line in text.splitlines() if line.startswith("Frames:"))
    assert int(frames_line.split()[1]) == 40
    assert "Frame Time:\t0.05" in text or "Frame Time: 0.05" in text


def test_evaluate_writes_agreeing_reports(sequences, tmp_path):
    out = tmp_path / "eval"
    result = _invoke("evaluate", str(sequences), "-o", str(out), "--inputs", "3d,fused",
                     "--workers", "1", "--no-progress")
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(open(out / "evaluation.csv", newline="")))
    data = json.loads((out / "evaluation.json").read_text())
    records = data["sequences"]
    assert len(rows) == len(records) == 4  # two sequences x two input configurations
    assert [(r["sequence"], r["inputs"]) for r in records] == [(r["sequence"], r["inputs"]) for r in rows]
    totals = {t["inputs"]: t for t in data["tables"] if t["movement"] == "all"}
    assert set(totals) == {"3d", "fused"}
    for inputs, table in totals.items():
        classes = [int(r["class"]) for r in rows if r["inputs"] == inputs]
        assert [table[f"class_{k}"] for k in range(3)] == [classes.count(k) for k in range(3)]
    assert {(r["sequence"], r["inputs"]) for r in rows} == {
        (s, i) for s in ("wave_s00", "bow_s01") for i in ("3d", "fused")
    }
    assert all(r["movement"] in ("wave", "bow") for r in rows)
    assert all(r["class"] in ("0", "1", "2") for r in rows), rows
    markdown = (out / "evaluation.md").read_text()
    assert "Input configuration: 3d" in markdown and "Input configuration: fused" in markdown
    # tracks were kept where the reuse option finds them, and reuse scores the same
    again = tmp_path / "again"
    result = _invoke("evaluate", str(sequences), "-o", str(again), "--inputs", "3d,fused",
                     "--tracks", str(out / "tracks"), "--workers", "1", "--no-progress")
    assert result.exit_code == 0, result.output
    assert list(csv.DictReader(open(again / "evaluation.csv", newline=""))) == rows


def test_evaluate_tracking_has_a_known_answer(sequences, tmp_path):
    """The tracker on the generated wave (ToF alone, a person standing 2-3 m away in a room):
    found in the grace time and followed, class 2 and MPJPE under 100 mm. A tracker that
    loses every sequence fails here."""
    out = tmp_path / "eval"
    result = _invoke("evaluate", str(sequences), "-o", str(out), "--inputs", "tof",
                     "--workers", "1", "--no-progress")
    assert result.exit_code == 0, result.output
    rows = {r["sequence"]: r for r in csv.DictReader(open(out / "evaluation.csv", newline=""))}
    print({name: (r["class"], r["mpjpe_mm"]) for name, r in rows.items()})
    assert rows["wave_s00"]["class"] == "2"
    assert float(rows["wave_s00"]["mpjpe_mm"]) < 100.0


def _tracks_from_truth(sequences: Path, out: Path, offset: float) -> None:
    """tracks.mcap per sequence whose joints are the ground truth moved ``offset`` m along x."""
    from voodoo_cli.recording.session import Session
    from voodoo_cli.tracker.tracker import Posture
    from voodoo_cli.tracks.writer import TrackWriter

    for path in sorted(sequences.glob("*.mcap")):
        session = Session.open(path)
        with TrackWriter(out / path.stem) as writer:
            for stamp, joints in session.ground_truth():
                moved = {j: np.asarray(p, dtype=float) + [offset, 0.0, 0.0] for j, p in joints.items()}
                writer.write(Posture(stamp=stamp, joints=moved))


@pytest.mark.parametrize("offset, klass, mpjpe_mm", [(0.0, "2", 0.0), (0.5, "0", 500.0)])
def test_evaluate_scores_known_tracks(sequences, tmp_path, offset, klass, mpjpe_mm):
    """Reused tracks with a known answer: the ground truth itself is class 2 with MPJPE 0;
    the ground truth half a metre off (a track of the wall behind) is class 0, MPJPE 500 mm."""
    _tracks_from_truth(sequences, tmp_path / "tracks", offset)
    out = tmp_path / "eval"
    result = _invoke("evaluate", str(sequences), "-o", str(out), "--inputs", "3d",
                     "--tracks", str(tmp_path / "tracks"), "--workers", "1", "--no-progress")
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(open(out / "evaluation.csv", newline="")))
    assert len(rows) == 2
    for row in rows:
        assert row["class"] == klass
        assert float(row["mpjpe_mm"]) == pytest.approx(mpjpe_mm, abs=0.5)


def test_evaluate_with_labels_needs_no_tracking(sequences, tmp_path):
    labels = tmp_path / "labels.csv"
    labels.write_text("sequence,class\nwave_s00,2\nbow_s01,1\n")
    result = _invoke("evaluate", str(sequences), "-o", str(tmp_path / "eval"), "--labels", str(labels),
                     "--no-progress")
    assert result.exit_code == 0, result.output
    rows = {r["sequence"]: r["class"] for r in csv.DictReader(open(tmp_path / "eval" / "evaluation.csv"))}
    assert rows == {"wave_s00": "2", "bow_s01": "1"}


def test_track_missing_path(tmp_path):
    _assert_one_line_error(_invoke("track", str(tmp_path / "absent.mcap"), "-o", str(tmp_path / "o")), "absent.mcap")


def test_track_not_mcap(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("these are not the bytes of an MCAP file\n" * 10)
    _assert_one_line_error(_invoke("track", str(bad), "-o", str(tmp_path / "o"), "--no-progress"))
    assert not (tmp_path / "o" / "tracks.mcap").exists()


def test_track_bad_inputs_names_the_choices(sequences, tmp_path):
    result = _invoke("track", str(sequences / "wave_s00.mcap"), "--inputs", "sonar", "-o", str(tmp_path / "o"))
    _assert_one_line_error(result, "sonar", "fused")


def test_track_session_without_cameras_names_its_topics(tmp_path):
    data = shared_data_dir()
    if data is None:
        pytest.skip("../shared/data is absent")
    result = _invoke("track", str(data / "rosbag2" / "talker"), "-o", str(tmp_path / "o"), "--no-progress")
    _assert_one_line_error(result, "/topic")
    assert not (tmp_path / "o" / "tracks.mcap").exists()


def test_evaluate_empty_folder(tmp_path):
    _assert_one_line_error(_invoke("evaluate", str(tmp_path), "-o", str(tmp_path / "e")), "no sessions")


def test_export_missing_tracks(tmp_path):
    _assert_one_line_error(_invoke("export", str(tmp_path / "tracks.mcap"), "--bvh", str(tmp_path / "x.bvh")))


def test_render_pictures_and_video_from_tracking_and_from_tracks(sequences, tmp_path):
    import cv2

    session = str(sequences / "wave_s00.mcap")
    frames = tmp_path / "frames"
    result = _invoke("render", session, "-o", str(frames), "--every", "10", "--video", str(tmp_path / "v.mp4"),
                     "--no-progress")
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in frames.glob("*.png"))
    assert names == [f"frame_{i:06d}.png" for i in (0, 10, 20, 30)]
    picture = cv2.imread(str(frames / names[-1]))
    assert picture is not None and picture.shape[0] > 0 and picture.shape[1] == 3 * picture.shape[0] * 4 // 3
    video = cv2.VideoCapture(str(tmp_path / "v.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 4
    # from a tracks file: same pictures' names and size, model drawn from the stored poses
    out = tmp_path / "out"
    assert _invoke("track", session, "-o", str(out), "--no-progress").exit_code == 0
    again = tmp_path / "again"
    result = _invoke("render", session, "--tracks", str(out / "tracks.mcap"), "-o", str(again), "--every", "10",
                     "--no-progress")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in again.glob("*.png")) == names
    assert cv2.imread(str(again / names[-1])).shape == picture.shape


def test_render_bad_every(sequences, tmp_path):
    result = _invoke("render", str(sequences / "wave_s00.mcap"), "-o", str(tmp_path / "f"), "--every", "0",
                     "--no-progress")
    _assert_one_line_error(result, "every")


def test_a_bug_is_one_line_without_traceback(monkeypatch, tmp_path):
    import voodoo_cli.recording.info as info

    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(info, "describe_session", broken)
    monkeypatch.delenv("VOODOO_DEBUG", raising=False)
    result = _invoke("info", str(tmp_path))
    assert result.exit_code == 3
    _assert_one_line_error(result, "internal error", "ZeroDivisionError", "VOODOO_DEBUG")


def test_a_reader_that_goes_away_ends_the_command_quietly():
    # ``voodoo info SESSION | head -0``: the pipe is closed before voodoo writes to it
    import subprocess
    import sys

    demo = Path(__file__).resolve().parents[1] / "recordings" / "demo.mcap"
    process = subprocess.Popen([sys.executable, "-m", "voodoo_cli", "info", str(demo)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141
    assert "error" not in stderr and "Traceback" not in stderr, stderr

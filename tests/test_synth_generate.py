"""Sequences and session files: determinism by seed, placement, read-back through the reader."""

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from voodoo_cli.cli import app
from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.movements import MOVEMENTS, make_motion
from voodoo_cli.motion.subjects import make_subjects
from voodoo_cli.recording.session import Session
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import (
    NEAREST_M,
    dataset_jobs,
    frame_times,
    generate_dataset,
    generate_session,
    place_motion,
    pose_at,
    prepare_sequence,
    synthetic_frames,
)

SHORT = SynthConfig(duration_s=1.0)


def image_bytes(rendered):
    f = rendered.frame
    return f.depth.depth.tobytes() + f.left.rgb.tobytes() + f.right.rgb.tobytes()


def test_same_seed_gives_identical_images_and_another_seed_does_not():
    times = [0.25, 0.5]
    first = [image_bytes(r) for r in synthetic_frames("wave", 1, seed=3, times_s=times, config=SHORT)]
    again = [image_bytes(r) for r in synthetic_frames("wave", 1, seed=3, times_s=times, config=SHORT)]
    other = [image_bytes(r) for r in synthetic_frames("wave", 1, seed=4, times_s=times, config=SHORT)]
    assert first == again
    assert all(a != b for a, b in zip(first, other))


@pytest.mark.parametrize("movement", MOVEMENTS)
def test_ground_truth_joints_land_on_the_person_in_every_movement(movement):
    rendered = next(synthetic_frames(movement, 2, seed=0, times_s=[4.0],
                                     config=dataclasses.replace(SHORT, duration_s=6.0)))
    frame = rendered.frame
    camera = frame.depth.camera
    cam_from_world = frame.world_from_camera[camera.frame_id].inverse()
    joints = np.array([frame.ground_truth[n] for n in JOINT_NAMES])
    p = cam_from_world.apply(joints)
    u = np.round(camera.p[0, 0] * p[:, 0] / p[:, 2] + camera.p[0, 2]).astype(int)
    v = np.round(camera.p[1, 1] * p[:, 1] / p[:, 2] + camera.p[1, 2]).astype(int)
    inside = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    assert inside.mean() >= 0.8, movement
    on_body = rendered.tof_labels[v[inside], u[inside]] > 0
    # Occlusions (an arm in front of the torso) leave a joint on the person, not behind it.
    in_front = p[inside, 2] - rendered.tof_true_depth[v[inside], u[inside]]
    assert on_body.mean() >= 0.9, movement
    assert np.all(in_front[on_body] > -0.02), movement


def test_walk_is_placed_facing_the_robot_and_never_too_near():
    subject = make_subjects(10)[0]
    motion = make_motion("walk", subject, seed=0, duration_s=12.0)
    for k in range(5):
        placed, distance, yaw = place_motion(motion, np.random.default_rng(k), SynthConfig())
        assert placed.joints[:, 0, 0].min() >= NEAREST_M - 1e-9
        torso_forward = placed.orientations[0, 0, :, 0]
        assert torso_forward[0] < -np.cos(np.radians(16.0))


def test_sit_down_brings_its_chair():
    seq = prepare_sequence("sit_down", 0, 0, SHORT)
    assert "seat" in [m.name for m in seq.renderer.static.mesh.materials]
    seq = prepare_sequence("wave", 0, 0, SHORT)
    assert "seat" not in [m.name for m in seq.renderer.static.mesh.materials]


def test_pose_is_interpolated_between_frames():
    seq = prepare_sequence("clap", 0, 0, SHORT)
    m = seq.motion
    j0, o0 = pose_at(m, 5 / m.fps)
    np.testing.assert_array_equal(j0, m.joints[5])
    j, o = pose_at(m, 5.5 / m.fps)
    np.testing.assert_allclose(j, 0.5 * (m.joints[5] + m.joints[6]))
    np.testing.assert_allclose(o @ np.swapaxes(o, 1, 2), np.broadcast_to(np.eye(3), o.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(o), 1.0)


def test_session_reads_back_with_every_stream_metadata_and_consistent_stamps(tmp_path):
    config = dataclasses.replace(SHORT, stereo=dataclasses.replace(SHORT.stereo, rate_hz=10.0))
    path = generate_session(tmp_path / "bow.mcap", "bow", 3, seed=5, config=config)
    session = Session.open(path)
    meta = session.sequence
    assert meta["movement"] == "bow" and meta["subject"] == "subject03" and meta["seed"] == "5"
    assert float(meta["height_m"]) == pytest.approx(make_subjects(10)[3].height_m, abs=1e-3)
    assert meta["stereo_rate_hz"] == "10"
    frames = list(session.frames())
    expected = list(synthetic_frames("bow", 3, seed=5, config=config))
    assert len(frames) == len(frame_times(config)) == 20
    stamps = np.array([f.stamp for f in frames])
    np.testing.assert_allclose(np.diff(stamps), 1.0 / config.tof.rate_hz, atol=1e-6)
    stereo_stamps = np.array([f.left.stamp for f in frames if f.left is not None])
    np.testing.assert_allclose(np.diff(stereo_stamps), 1.0 / config.stereo.rate_hz, atol=1e-6)
    for f, r in zip(frames, expected):
        assert f.stamp == pytest.approx(r.stamp, abs=1e-6)
        np.testing.assert_array_equal(f.depth.depth, r.frame.depth.depth)
        assert set(f.world_from_camera) == set(r.frame.world_from_camera)
        for name in JOINT_NAMES:
            np.testing.assert_allclose(f.ground_truth[name], r.frame.ground_truth[name], atol=1e-9)
        if f.index % 2 == 0:
            assert f.left.stamp == pytest.approx(f.stamp, abs=1e-6)
            np.testing.assert_array_equal(f.left.rgb, r.frame.left.rgb)
            np.testing.assert_array_equal(f.right.rgb, r.frame.right.rgb)
            assert f.right.camera.baseline == pytest.approx(config.stereo.baseline_m)
        else:
            assert f.left is None and f.right is None
    assert frames[0].depth.camera.width == 160 and frames[0].depth.camera.height == 124


def test_stereo_rate_must_divide_the_tof_rate(tmp_path):
    config = dataclasses.replace(SHORT, stereo=dataclasses.replace(SHORT.stereo, rate_hz=7.0))
    with pytest.raises(VoodooError, match="whole number"):
        generate_session(tmp_path / "x.mcap", "wave", 0, config=config)
    assert not list(tmp_path.iterdir())


def test_dataset_names_and_seeds():
    jobs = dataset_jobs("out", SynthConfig(seed=10))
    assert len(jobs) == 100
    assert {j[0].name for j in jobs} >= {"wave_s00.mcap", "sit_down_s09.mcap"}
    assert {(j[1], j[2]): j[3] for j in jobs}[("bow", 7)] == 17
    with pytest.raises(VoodooError, match="dance"):
        dataset_jobs("out", SynthConfig(movements=["wave", "dance"]))


def test_dataset_runs_in_worker_processes(tmp_path):
    config = SynthConfig(movements=["wave"], subjects=2, duration_s=0.3)
    done = []
    paths = generate_dataset(tmp_path, config, workers=2, on_done=done.append)
    assert [p.name for p in paths] == ["wave_s00.mcap", "wave_s01.mcap"]
    assert sorted(done) == paths
    assert all(Session.open(p).sequence["movement"] == "wave" for p in paths)


def test_cli_writes_the_set_and_reports_bad_input_in_one_line(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["synth", str(tmp_path / "set"), "--movements", "clap", "--subjects", "1",
                                 "--duration", "0.2", "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "set" / "clap_s00.mcap").is_file()
    settings = tmp_path / "short.yaml"
    settings.write_text("synth:\n  demo:\n    duration_s: 0.5\n")
    result = runner.invoke(app, ["synth", "--demo", str(tmp_path / "demo.mcap"), "-c", str(settings)])
    assert result.exit_code == 0, result.output
    assert Session.open(tmp_path / "demo.mcap").sequence["movement"] == SynthConfig().demo.movement
    result = runner.invoke(app, ["synth", str(tmp_path / "set"), "--movements", "dance"])
    assert result.exit_code != 0
    assert "dance" in result.output and "Traceback" not in result.output


def test_bundled_demo_is_small_and_complete():
    from voodoo_cli.paths import REPO_ROOT

    path = REPO_ROOT / "recordings" / "demo.mcap"
    assert path.stat().st_size <= 10_000_000
    session = Session.open(path)
    demo = SynthConfig().demo
    assert session.sequence["movement"] == demo.movement
    assert session.sequence["stereo_rate_hz"] == f"{demo.stereo_rate_hz:g}"
    frames = list(session.frames())
    assert len(frames) == round(demo.duration_s * SynthConfig().tof.rate_hz)
    assert all(f.depth is not None and f.ground_truth is not None for f in frames)
    assert sum(f.left is not None and f.right is not None for f in frames) == round(demo.duration_s * demo.stereo_rate_hz)

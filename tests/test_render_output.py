"""voodoo render, output: the picture's size and panels, placeholders for absent sensors, the
model and correspondences drawn where they project, the PNG folder, the video, the tracks file."""

import dataclasses

import cv2
import numpy as np
import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import CameraModel, ColorImage, DepthImage, Frame
from voodoo_cli.render import draw
from voodoo_cli.render.compose import FrameWriter, check_config, frame_name, render_frame, render_frames
from voodoo_cli.render.config import RenderConfig
from voodoo_cli.render.projection import look_at, pinhole_camera, project, scaled_camera
from voodoo_cli.render.tracks import TrackPostures, scale_of_poses
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.tracker.config import BodyModelConfig
from voodoo_cli.tracker.model import BodyModel, limb_shapes
from voodoo_cli.tracker.tracker import Posture, PostureCorrespondences
from voodoo_cli.tracks.writer import TrackWriter

CONFIG = RenderConfig(panel_width=160, panel_height=120)
PANEL = (120, 160)
GREY = 90


def _camera(frame_id: str, width: int, height: int, fov: float) -> CameraModel:
    return dataclasses.replace(pinhole_camera(width, height, fov), frame_id=frame_id)


def _frame(index=0, depth=True, colour=True) -> Frame:
    pose = look_at(np.array([0.0, 0.0, 1.4]), np.array([3.0, 0.0, 1.0]))
    tof, left = _camera("tof", 40, 30, 50.0), _camera("left", 64, 48, 60.0)
    d = np.full((30, 40), 3.0, np.float32)
    d[12:17, 34:39] = np.nan  # no return in a patch clear of the captions
    rgb = np.full((48, 64, 3), 150, np.uint8)
    return Frame(
        index=index, stamp=100.0 + 0.05 * index,
        depth=DepthImage(0.0, "tof", d, tof) if depth else None,
        left=ColorImage(0.0, "left", rgb, left) if colour else None,
        world_from_camera={"tof": pose, "left": pose},
        ground_truth={"humanoid_root": np.array([3.0, 0.0, 0.95])},
    )


def _model(scale=1.0) -> BodyModel:
    return BodyModel.from_config(BodyModelConfig(scale=scale))


def _posture(model: BodyModel, stamp=100.0, correspondences=None) -> Posture:
    rot, trans = model.standing_poses((3.0, 0.0), np.pi)
    points = {name: np.mean([rot[i] @ p + trans[i] for i, p in where], axis=0)
              for name, where in model.point_locations.items()}
    from voodoo_cli.recording.frames import Transform

    return Posture(stamp=stamp, limb_poses={n: Transform(rot[i], trans[i]) for i, n in enumerate(model.names)},
                   joints={n: points[n] for n in JOINT_NAMES}, points=points, correspondences=correspondences)


@pytest.mark.parametrize("depth,colour,with_posture", [(True, True, True), (False, True, True), (True, False, True),
                                                       (False, False, False), (True, True, False)])
def test_picture_has_the_fixed_size_and_dtype(depth, colour, with_posture):
    model = _model()
    picture = render_frame(_frame(depth=depth, colour=colour), _posture(model) if with_posture else None, model,
                           config=CONFIG)
    assert picture.shape == (120, 480, 3) and picture.dtype == np.uint8


def _grey_share(panel: np.ndarray) -> float:
    return float(np.mean(np.all(panel == GREY, axis=2)))


def test_absent_sensors_give_placeholders():
    model = _model()
    picture = render_frame(_frame(depth=False, colour=False), _posture(model), model, config=CONFIG)
    colour, depth, scene = picture[:, :160], picture[:, 160:320], picture[:, 320:]
    assert _grey_share(depth) > 0.9
    assert _grey_share(colour) > 0.8  # the frame number and stamp are written on it
    assert _grey_share(scene) < 0.1
    full = render_frame(_frame(), _posture(model), model, config=CONFIG)
    assert _grey_share(full[:, 160:320]) < 0.1 and _grey_share(full[:, :160]) < 0.1


def test_model_is_drawn_where_it_projects():
    model = _model()
    frame = _frame()
    bare = render_frame(frame, None, model, config=CONFIG)
    drawn = render_frame(frame, _posture(model), model, config=CONFIG)
    # the torso's middle, projected into the colour panel with the panel's own camera
    middle = _posture(model).limb_poses["torso"].apply(np.array([0.0, 0.0, 0.3]))
    camera = scaled_camera(frame.left.camera, (2.5, 2.5), (0, 0), 160, 120)
    uv, ok = project(middle[None], camera, frame.world_from_camera["left"])
    u, v = np.round(uv[0]).astype(int)
    assert ok[0] and 0 <= u < 160 and 0 <= v < 120
    assert np.abs(drawn[v, u].astype(int) - bare[v, u]).sum() > 30
    # far from the person the colour panel is the image
    np.testing.assert_array_equal(drawn[60:100, 5:40], bare[60:100, 5:40])


def test_depth_panel_shows_no_return_black_and_correspondences_at_their_pixels():
    model = _model()
    frame = _frame()
    data = np.array([[3.0, 0.3, 1.2]])
    corr = PostureCorrespondences(data, data + [0.0, 0.0, 0.02], np.array([0]), np.array(["point"]))
    picture = render_frame(frame, _posture(model, correspondences=corr), model, config=CONFIG)
    depth = picture[:, 160:320]
    # the no-return patch of the ToF image (5 x 5 pixels, x 4 in the panel) is black
    scale = 160 / 40
    y0 = (120 - 30 * scale) / 2
    patch = depth[int(y0 + 12 * scale) + 1:int(y0 + 17 * scale) - 1, int(34 * scale) + 1:int(39 * scale) - 1]
    assert patch.size and not patch.any()
    assert depth[int(y0 + 12 * scale) - 2, int(34 * scale) - 2].any()
    camera = scaled_camera(frame.depth.camera, (scale, scale), (0, y0), 160, 120)
    uv, _ = project(data, camera, frame.world_from_camera["tof"])
    u, v = np.round(uv[0]).astype(int)
    np.testing.assert_array_equal(depth[v, u], draw.KIND_COLOURS["point"])


def test_colourised_depth_is_brightest_near_and_black_without_return():
    depth = np.array([[0.5, 2.0, 5.0, 7.5, np.nan]], np.float32)
    rgb = draw.colourise_depth(depth, 0.5, 7.5, "bone")
    brightness = rgb.astype(int).sum(axis=2)[0]
    assert np.all(np.diff(brightness[:4]) < 0)
    assert brightness[4] == 0
    with pytest.raises(VoodooError, match="colour map"):
        draw.colourise_depth(depth, 0.5, 7.5, "no_such_map")


def test_frame_writer_writes_every_kth_frame_whole_and_a_video(tmp_path):
    out, video = tmp_path / "frames", tmp_path / "run.mp4"
    model = _model()
    pictures = {}
    with FrameWriter(out, every=3, video=video) as writer:
        for index in range(10):
            if writer.wants(index):
                frame = _frame(index)
                pictures[index] = render_frame(frame, _posture(model, frame.stamp), model, config=CONFIG)
                writer.write(index, frame.stamp, pictures[index])
    assert sorted(p.name for p in out.iterdir()) == [frame_name(i) for i in (0, 3, 6, 9)]
    assert frame_name(123) == "frame_000123.png"
    for index, picture in pictures.items():
        back = cv2.cvtColor(cv2.imread(str(out / frame_name(index))), cv2.COLOR_BGR2RGB)
        np.testing.assert_array_equal(back, picture)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames", "run.mp4"]
    capture = cv2.VideoCapture(str(video))
    assert capture.isOpened()
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(1 / 0.15, rel=1e-3)
    count = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        assert image.shape == (120, 480, 3)
        count += 1
    capture.release()
    assert count == 4


def test_interrupted_run_keeps_whole_pictures_and_writes_no_video(tmp_path):
    video = tmp_path / "run.mp4"
    with pytest.raises(RuntimeError):
        with FrameWriter(tmp_path / "frames", video=video) as writer:
            writer.write(0, 0.0, np.zeros((64, 64, 3), np.uint8))
            raise RuntimeError("stopped")
    assert [p.name for p in (tmp_path / "frames").iterdir()] == [frame_name(0)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]


def test_frame_writer_refuses_bad_arguments(tmp_path):
    with pytest.raises(VoodooError, match="--every"):
        FrameWriter(tmp_path, every=0)
    with pytest.raises(VoodooError, match="mp4"):
        FrameWriter(tmp_path, video=tmp_path / "run.avi")
    with FrameWriter(tmp_path) as writer:
        writer.write(0, 0.0, np.zeros((64, 64, 3), np.uint8))
        with pytest.raises(ValueError, match="run's"):
            writer.write(1, 0.1, np.zeros((64, 66, 3), np.uint8))


@pytest.mark.parametrize("change,key", [({"panel_width": 161}, "panel_width"), ({"depth_max": 0.2}, "depth_max"),
                                        ({"fill_alpha": 1.5}, "fill_alpha"), ({"depth_colormap": "x"}, "depth_colormap"),
                                        ({"ellipse_samples": 2}, "ellipse_samples"), ({"view_fov_deg": 0.0}, "view_fov_deg")])
def test_bad_settings_are_named(change, key):
    with pytest.raises(VoodooError, match=key):
        check_config(dataclasses.replace(CONFIG, **change))


def test_track_postures_read_back_with_the_trackers_scale(tmp_path):
    model = _model(scale=1.1)  # the tracker rescaled its model to a taller person
    stamps = [100.0, 100.05]
    with TrackWriter(tmp_path, limb_shapes(model)) as writer:
        for stamp in stamps:
            writer.write(_posture(model, stamp))
    track = TrackPostures.read(tmp_path / "tracks.mcap", BodyModelConfig())
    posture, shapes = track.at(100.05)
    assert posture.stamp == pytest.approx(100.05)
    expected = _posture(model, 100.05)
    for name in JOINT_NAMES:
        np.testing.assert_allclose(posture.joints[name], expected.joints[name], atol=1e-9)
    for name, pose in expected.limb_poses.items():
        np.testing.assert_allclose(posture.limb_poses[name].rotation, pose.rotation, atol=1e-9)
    for name, shape in limb_shapes(model).items():
        np.testing.assert_allclose(shapes[name], shape, rtol=1e-6)
    assert track.at(100.5)[0] is None
    picture = render_frame(_frame(), posture, shapes, config=CONFIG)
    assert picture.shape == (120, 480, 3)


def test_scale_of_poses_is_one_for_the_model_itself_and_without_pairs():
    model = _model()
    rot, trans = model.standing_poses((1.0, 2.0), 0.3)
    rotations = {n: rot[i] for i, n in enumerate(model.names)}
    translations = {n: trans[i] for i, n in enumerate(model.names)}
    assert scale_of_poses(model, rotations, translations) == pytest.approx(1.0)
    assert scale_of_poses(model, {"torso": rot[0]}, {"torso": trans[0]}) == 1.0


def test_limb_shapes_of_a_model_and_of_a_mapping_are_the_known_sizes():
    shapes = limb_shapes(_model(scale=2.0))
    # the configured torso and head (configs/default.yaml) at twice the size
    assert shapes["torso"] == pytest.approx((0.23, 0.30, 0.24, 0.34, 1.032))
    assert shapes["head"] == pytest.approx((0.12, 0.12, 0.20, 0.17, 0.568))
    assert all(isinstance(v, float) for v in shapes["torso"])
    mapping = {"box": (np.float32(0.5), 1, 0.25, 2, 0.75)}
    assert limb_shapes(mapping) == {"box": (0.5, 1.0, 0.25, 2.0, 0.75)}
    assert limb_shapes(None) == {}


def test_render_frames_renders_a_run(tmp_path):
    model = _model()
    frames = [_frame(i) for i in range(5)]
    items = ((f, _posture(model, f.stamp) if f.index != 2 else None, model, None) for f in frames)
    paths = render_frames(items, tmp_path / "out", every=2, config=CONFIG)
    assert [p.name for p in paths] == [frame_name(i) for i in (0, 2, 4)]
    assert all(p.is_file() for p in paths)


def test_camera_without_pose_shows_its_image_without_overlays():
    model = _model()
    frame = _frame()
    frame.world_from_camera = {"tof": frame.world_from_camera["tof"]}
    picture = render_frame(frame, _posture(model), model, config=CONFIG)
    plain = cv2.resize(frame.left.rgb, (160, 120), interpolation=cv2.INTER_LINEAR)
    np.testing.assert_array_equal(picture[50:100, :, :][:, :160], plain[50:100])  # the caption is below


def test_generated_frame_without_posture_shows_the_sensor_images():
    from voodoo_cli.synth.generate import synthetic_frames

    frame = next(synthetic_frames("wave", 0, times_s=[0.0])).frame
    config = RenderConfig()
    picture = render_frame(frame, None, {}, config=config)
    assert picture.shape == (config.panel_height, 3 * config.panel_width, 3)
    plain = cv2.resize(frame.left.rgb, (config.panel_width, config.panel_height), interpolation=cv2.INTER_LINEAR)
    # all but the caption lines at the top are the image itself
    np.testing.assert_array_equal(picture[60:, :config.panel_width], plain[60:])
    depth = picture[:, config.panel_width:2 * config.panel_width]
    blank = np.zeros((*frame.depth.depth.shape, 3), np.uint8)
    _, (sx, sy), (x0, y0) = draw.fit_image(blank, config.panel_width, config.panel_height, cv2.INTER_NEAREST_EXACT)
    v, u = np.nonzero(np.isnan(frame.depth.depth[20:-10]))  # clear of the captions
    rows = np.round((v + 20 + 0.5) * sy - 0.5).astype(int) + y0
    cols = np.round((u + 0.5) * sx - 0.5).astype(int) + x0
    assert len(v) and not depth[rows, cols].any()

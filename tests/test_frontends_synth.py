"""Front-ends on generated sessions: clouds against the truth, skin regions and labels over time.

The previous posture that keeps the skin labels on the person stands in for the tracker's: the
previous frame's true joints (head centre; hand point 8 cm beyond the wrist along the forearm).
Figures for the report come from ``scripts/bench_frontends.py --quality``.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from voodoo_cli.synth import generate  # the project's own module: an import error must fail

from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.frontends.tof import depth_to_camera_points
from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS

CODES = {"face": 2, "l_hand": 3, "r_hand": 4}


def previous_points(truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Face and hand model points of a posture with the given joints (world, metres)."""
    points = {FACE_POINT: 0.5 * (truth["skullbase"] + truth["skull_vertex"])}
    for side in "lr":
        forearm = truth[f"{side}_wrist"] - truth[f"{side}_elbow"]
        points[HAND_POINTS[side]] = truth[f"{side}_wrist"] + 0.08 * forearm / np.linalg.norm(forearm)
    return points


def region_is_right(feature, labels: np.ndarray, code: int) -> bool:
    """A labelled region is right when at least a third of its pixels show that label.

    A third, not a half: two overlapping hands measured as one shared region are right for both.
    """
    return bool(np.mean(labels[feature.pixels[:, 0], feature.pixels[:, 1]] == code) >= 1 / 3)


def region_iou(feature, labels: np.ndarray, code: int) -> float:
    region = np.zeros(labels.shape, dtype=bool)
    region[feature.pixels[:, 0], feature.pixels[:, 1]] = True
    truth = labels == code
    return float((region & truth).sum() / max((region | truth).sum(), 1))


def track_labels(movement: str, times_s, inputs: str = "2d", subject: int = 0):
    """Per frame and label: (visible px, labelled, right, IoU) over a sequence."""
    fe = FrontEnds(FrontendConfig(), parse_inputs(inputs))
    previous = None
    rows = []
    for rendered in generate.synthetic_frames(movement, subject, times_s=times_s):
        m = fe.measure(rendered.frame, previous)
        labels = rendered.left_labels
        for label, code in CODES.items():
            feature = fe.last_skin.features.get(label)
            visible = int((labels == code).sum())
            if feature is None:
                rows.append((label, visible, False, False, 0.0, 0.0))
            else:
                rows.append((label, visible, True, region_is_right(feature, labels, code),
                             region_iou(feature, labels, code), feature.confidence))
        previous = previous_points(rendered.frame.ground_truth)
        assert sum(FACE_POINT == name for lr in m.line_relations for name in lr.model_points) <= 1
    return rows


def _rates(rows):
    labelled = [r for r in rows if r[2]]
    right = sum(r[3] for r in labelled)
    visible = sum(r[1] >= 20 for r in rows)
    return right / max(len(labelled), 1), len(labelled) / max(visible, 1), labelled


@pytest.mark.parametrize("movement", ["wave", "clap"])
def test_labels_stay_right_through_a_sequence(movement):
    times = np.arange(1.0, 3.0, 0.05)  # the generator's 20 Hz, while the arms move most
    rows = track_labels(movement, times)
    right_rate, found_rate, labelled = _rates(rows)
    assert right_rate >= 0.95, right_rate
    assert found_rate >= 0.8, found_rate
    # a wrong label is one the front-end was not sure of, or one frame's slip
    wrong = [r for r in labelled if not r[3]]
    assert len(wrong) <= 0.05 * len(labelled) + 1


def test_skin_regions_cover_the_rendered_face_and_hands():
    rows = track_labels("wave", np.arange(0.0, 1.0, 0.1), inputs="fused")
    by_label = {label: [r[4] for r in rows if r[0] == label and r[2]] for label in CODES}
    assert np.mean(by_label["face"]) > 0.6  # the hair and the neck edge are not skin, nor all of it
    assert np.mean(by_label["l_hand"] + by_label["r_hand"]) > 0.55


def test_first_frame_guess_is_the_person_not_the_furniture():
    rendered = next(generate.synthetic_frames("wave", 0, times_s=[0.0]))
    for inputs in ("2d", "fused"):
        fe = FrontEnds(FrontendConfig(), parse_inputs(inputs))
        m = fe.measure(rendered.frame)  # no posture yet
        face = fe.last_skin.features["face"]
        assert region_is_right(face, rendered.left_labels, CODES["face"])
        if inputs == "2d":  # the guess is the 2D tracker's start, at a low weight
            (lines,) = m.line_relations
            assert lines.weights.max() <= 0.3 * 30.0 + 1e-9
        else:  # with 3D data the tracker starts on those: a guess is no measurement yet
            assert not m.line_relations and not m.limb


def test_tof_and_stereo_clouds_against_the_truth():
    rendered = next(generate.synthetic_frames("wave", 0, times_s=[1.0]))
    frame = rendered.frame
    m = FrontEnds(FrontendConfig(), parse_inputs("3d")).measure(frame)
    clouds = {f.source: f.points for f in m.free}
    camera, pose = frame.depth.camera, frame.world_from_camera[frame.depth.frame_id]
    true = rendered.tof_true_depth
    truth = cKDTree(pose.apply(depth_to_camera_points(true, camera, np.isfinite(true))))
    tof_error, _ = truth.query(clouds["tof"])
    # ToF noise is ~1 cm at 2 m; flying pixels (tens of centimetres off) are nearly all gone
    assert np.median(tof_error) < 0.03 and np.mean(tof_error > 0.10) < 0.005
    raw = pose.apply(depth_to_camera_points(frame.depth.depth, camera, np.isfinite(frame.depth.depth)))
    raw_error, _ = truth.query(raw)
    assert (tof_error > 0.10).sum() < 0.4 * (raw_error > 0.10).sum()
    # stereo points on the person (the rendered labels) against the true surface and the ToF cloud
    from voodoo_cli.frontends.stereo import DisparityMatcher, stereo_view

    view = stereo_view(frame.left, frame.right, frame.world_from_camera[frame.left.frame_id],
                       DisparityMatcher(FrontendConfig().stereo))
    on_person = view.points_world[(rendered.left_labels > 0) & np.isfinite(view.points_world[..., 2])]
    to_truth, _ = truth.query(on_person)
    to_tof, _ = cKDTree(clouds["tof"]).query(on_person)
    assert len(on_person) > 2000
    assert np.median(to_truth) < 0.05 and np.quantile(to_truth, 0.9) < 0.12
    assert np.median(to_tof) < 0.04 and np.quantile(to_tof, 0.9) < 0.10


def test_dark_frame_of_a_generated_session_gives_no_relation():
    rendered = next(generate.synthetic_frames("wave", 0, times_s=[1.0]))
    frame = rendered.frame
    frame.left.rgb = (frame.left.rgb // 10).astype(np.uint8)
    frame.right.rgb = (frame.right.rgb // 10).astype(np.uint8)
    m = FrontEnds(FrontendConfig(), parse_inputs("fused")).measure(frame, previous_points(frame.ground_truth))
    assert not m.line_relations and not m.limb


def test_matching_in_the_person_window_keeps_the_points_near_the_person():
    # The window is the tracked joints widened by person_margin_m; inside it the semi-global
    # paths start at the window's edges instead of the image's, so the disparities on the
    # person stay (all but) the same, and every stereo point near the person is still found.
    from voodoo_cli.frontends.stereo import DisparityMatcher, grey, person_window, rectify, stereo_view

    rendered = next(generate.synthetic_frames("wave", 0, times_s=[2.0]))
    frame = rendered.frame
    config = FrontendConfig().stereo
    joints = np.array(list(frame.ground_truth.values()))
    pose = frame.world_from_camera[frame.left.frame_id]
    window = person_window(joints, frame.left.camera, pose, (240, 320), config)
    assert window is not None
    row0, row1, col0, col1 = window
    person = rendered.left_labels > 0
    assert person[row0:row1, col0:col1].sum() == person.sum()  # the whole body lies inside
    assert (col1 - max(0, col0 - config.num_disparities)) * (row1 - row0) < 0.9 * 320 * 240
    matcher = DisparityMatcher(config)
    left, right = grey(rectify(frame.left)), grey(rectify(frame.right))
    full = matcher.disparity(left, right)
    windowed = matcher.disparity(left, right, window)
    outside = np.ones(full.shape, dtype=bool)
    outside[row0:row1, col0:col1] = False
    assert np.isnan(windowed[outside]).all()
    same_validity = np.isfinite(full[person]) == np.isfinite(windowed[person])
    both = np.isfinite(full) & np.isfinite(windowed) & person
    assert np.mean(same_validity) > 0.99
    assert np.mean(full[both] == windowed[both]) > 0.98
    assert np.quantile(np.abs(full[both] - windowed[both]), 0.999) <= 0.5
    # the points a tracker would use (its body box: the joints' box and 0.2 m) are kept
    whole = stereo_view(frame.left, frame.right, pose, matcher).points
    near = stereo_view(frame.left, frame.right, pose, matcher, joints).points
    lo, hi = joints.min(axis=0) - 0.2, joints.max(axis=0) + 0.2
    in_box = [np.all((p >= lo) & (p <= hi), axis=1).sum() for p in (whole, near)]
    assert abs(in_box[1] - in_box[0]) < 0.01 * in_box[0]
    assert len(near) < len(whole)


def test_person_window_falls_back_to_the_whole_image():
    from voodoo_cli.frontends.config import StereoConfig
    from voodoo_cli.frontends.stereo import person_window

    rendered = next(generate.synthetic_frames("wave", 0, times_s=[2.0]))
    frame = rendered.frame
    camera, pose = frame.left.camera, frame.world_from_camera[frame.left.frame_id]
    joints = np.array(list(frame.ground_truth.values()))
    assert person_window(joints, camera, pose, (240, 320), StereoConfig(person_margin_m=0.0)) is None
    assert person_window(np.empty((0, 3)), camera, pose, (240, 320), StereoConfig()) is None
    behind = pose.apply(np.array([[0.0, 0.0, -1.0]]))  # a point behind the camera
    assert person_window(np.vstack([joints, behind]), camera, pose, (240, 320), StereoConfig()) is None
    # a person at the left edge of the image: a window no wider than the search range
    left_edge = pose.apply(np.array([[-1.4, 0.0, 2.5], [-1.3, 0.2, 2.5]]))
    assert person_window(left_edge, camera, pose, (240, 320), StereoConfig(person_margin_m=0.05)) is None
    # a margin so wide that the window is nearly the image: the whole image is cheaper to match
    assert person_window(joints, camera, pose, (240, 320), StereoConfig(person_margin_m=3.0)) is None

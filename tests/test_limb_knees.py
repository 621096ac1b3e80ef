"""Known answers for the hip's rotation range (``Tracker._knees_forward``): an unseen leg
whose knee points behind or beside the line from hip to ankle is turned about that line to the
nearest knee direction the hip allows; both ends stay, and a leg within the range, or one on
its data, is left exactly as it is."""

from __future__ import annotations

import numpy as np
import pytest

from test_tracker_recovery import _tracker
from test_tracker_scene import posed, true_points
from voodoo_cli.tracker.loop import LoopResult
from voodoo_cli.tracker.model import rotation_from_vector

#: A squat: thighs raised forward, knees bent back, the torso upright.
SQUAT = {"l_upper_leg": (0.0, 1.2, 0.0), "l_lower_leg": (0.0, -1.6, 0.0),
         "r_upper_leg": (0.0, 1.2, 0.0), "r_lower_leg": (0.0, -1.6, 0.0)}


def _result(rot, trans) -> LoopResult:
    return LoopResult(rot, trans, 0, True, None, None, None, None)


def _unseen_legs(tracker):
    """The tracker with both lower legs not held by their data in the last frame."""
    for name in ("l_lower_leg", "r_lower_leg"):
        tracker._bad_frames[tracker.model.index[name]] = 1
    return tracker


def _turned_leg(model, rot, trans, side, angle):
    """The poses with one leg turned by ``angle`` rad about its hip-ankle line."""
    points = true_points(model, rot, trans)
    hip, ankle = points[f"{side}_hip"], points[f"{side}_ankle"]
    u = (ankle - hip) / np.linalg.norm(ankle - hip)
    turn = rotation_from_vector(angle * u)
    rot, trans = rot.copy(), trans.copy()
    for name in (f"{side}_upper_leg", f"{side}_lower_leg"):
        i = model.index[name]
        rot[i] = turn @ rot[i]
        trans[i] = turn @ (trans[i] - hip) + hip
    return rot, trans


def _knee_angle(model, rot, trans, side):
    """Degrees about the hip-ankle line from the torso's forward direction to the knee."""
    points = true_points(model, rot, trans)
    hip, knee, ankle = points[f"{side}_hip"], points[f"{side}_knee"], points[f"{side}_ankle"]
    u = (ankle - hip) / np.linalg.norm(ankle - hip)
    bend = knee - hip - ((knee - hip) @ u) * u
    ahead = rot[0][:, 0] - (rot[0][:, 0] @ u) * u
    return float(np.degrees(np.arctan2(u @ np.cross(ahead, bend), ahead @ bend)))


@pytest.mark.parametrize("turn_deg, expected_deg", [(180.0, 45.0), (-100.0, -45.0),
                                                    (30.0, 30.0), (0.0, 0.0)])
def test_a_knee_behind_the_leg_is_turned_forward_to_the_hips_range(turn_deg, expected_deg):
    tracker = _unseen_legs(_tracker())
    model = tracker.model
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, SQUAT)
    assert abs(_knee_angle(model, rot, trans, "l")) < 1e-6  # a squat's knees point forward
    # 180 degrees: a little more than half a turn, so the nearest end of the range is +45
    turned = _turned_leg(model, rot, trans, "l", np.radians(turn_deg - 1e-3 * np.sign(turn_deg)))
    assert _knee_angle(model, *turned, "l") == pytest.approx(turn_deg, abs=0.01)
    kept = tracker._knees_forward(_result(*turned))
    assert _knee_angle(model, kept.rotation, kept.translation, "l") == pytest.approx(
        expected_deg, abs=0.01)
    before, after = true_points(model, *turned), true_points(model, kept.rotation, kept.translation)
    for joint in ("l_hip", "l_ankle", "r_knee", "r_ankle", "l_wrist"):
        np.testing.assert_allclose(after[joint], before[joint], atol=1e-9)
    if abs(turn_deg) <= 45.0:
        np.testing.assert_array_equal(kept.rotation, turned[0])


def test_a_straight_leg_is_left_alone_and_the_right_leg_is_turned_too():
    tracker = _unseen_legs(_tracker())
    model = tracker.model
    standing = posed(model, (0.0, 3.0), -np.pi / 2, {})
    kept = tracker._knees_forward(_result(*standing))
    np.testing.assert_allclose(kept.rotation, standing[0], atol=1e-9)
    np.testing.assert_allclose(kept.translation, standing[1], atol=1e-9)
    flipped = _turned_leg(model, *posed(model, (0.0, 3.0), -np.pi / 2, SQUAT), "r", -0.99 * np.pi)
    turned = tracker._knees_forward(_result(*flipped))
    assert _knee_angle(model, turned.rotation, turned.translation, "r") == pytest.approx(
        -45.0, abs=0.01)
    assert _knee_angle(model, turned.rotation, turned.translation, "l") == pytest.approx(
        0.0, abs=1e-6)


def test_a_leg_on_its_data_is_left_to_them():
    """The same flipped knee with the lower leg held by its data in the last frame: unchanged."""
    tracker = _tracker()
    model = tracker.model
    flipped = _turned_leg(model, *posed(model, (0.0, 3.0), -np.pi / 2, SQUAT), "l", 0.99 * np.pi)
    kept = tracker._knees_forward(_result(*flipped))
    np.testing.assert_array_equal(kept.rotation, flipped[0])
    np.testing.assert_array_equal(kept.translation, flipped[1])

"""Known answers for limbs that the sensors cannot see (``Tracker._rest_out_of_view``): a leg
whose rest lies below the view is held by the floor contact while it stays out of view, but a
leg folded up into the view onto the torso's data, explaining nothing of its own, is put back at
rest (its truth here)."""

from __future__ import annotations

import numpy as np
import pytest

from test_tracker_recovery import _assert_at_rest_or_kept, _kept_at_rest, _tracker
from test_tracker_scene import posed, true_points
from voodoo_cli.tracker.evidence import limb_in_view

#: The right leg folded up in front of the torso: the thigh raised 140 degrees forward, the
#: knee bent 45 degrees (the ankle forward above hip height), as fits left it on wide3 007 (wave).
FOLDED = {"r_upper_leg": (0.0, 2.45, 0.0), "r_lower_leg": (0.0, -0.8, 0.0)}
#: The same leg lifted a little forward, still below the view: the floor contact's to hold.
LIFTED = {"r_upper_leg": (0.0, 0.3, 0.0)}


@pytest.mark.parametrize("bends, camera, at_rest", [
    (FOLDED, (0.0, 2.0, 1.45), True),   # close and high: the legs' rest below the view
    (LIFTED, (0.0, 2.0, 1.45), False),  # out of view where it is: the floor contact holds it
    (FOLDED, (0.0, 0.0, 1.2), False),   # the whole person in view: the data decide
])
def test_a_leg_folded_into_the_view_goes_back_to_rest(bends, camera, at_rest):
    camera = np.array(camera)
    tracker = _tracker()
    model = tracker.model
    truth_poses = posed(model, (0.0, 3.0), -np.pi / 2, {})
    fitted = posed(model, (0.0, 3.0), -np.pi / 2, bends)
    kept = _kept_at_rest(tracker, truth_poses, fitted, camera)
    leg = [model.index["r_upper_leg"], model.index["r_lower_leg"]]
    # the premises: at rest both legs lie below the close view; folded, the leg is in it
    inside, beyond, facing = limb_in_view(model, *truth_poses, tracker._views, 0.05)
    assert (beyond[leg].sum() >= 0.5 * facing[leg].sum()) == (camera[1] > 1.0)
    inside, _, facing = limb_in_view(model, *fitted, tracker._views, 0.05)
    assert (inside[leg].sum() >= 0.5 * facing[leg].sum()) == (bends is FOLDED or camera[1] < 1.0)
    _assert_at_rest_or_kept(kept, leg, truth_poses, fitted, at_rest)
    if at_rest:
        truth, out = true_points(model, *truth_poses), true_points(model, kept.rotation,
                                                                   kept.translation)
        assert np.linalg.norm(out["r_ankle"] - truth["r_ankle"]) < 1e-6

"""Known answers for the limb chains' recovery trigger (``recovery.check_chain``): what lies
within a chain's reach counts by the truncated cost the model leaves on it, so data near
another limb's surface (a hanging arm beside the torso) count for what they still cost."""

from __future__ import annotations

import numpy as np
import pytest

from test_tracker_recovery import _frames, _track, _tracker
from test_tracker_scene import posed
from voodoo_cli.tracker.recovery import (check_chain, chains, needed_gain, person_points,
                                         surface_distances)

#: The left arm swung back and its forearm folded forward (the hand beside the hip): the
#: person's arm hangs beside the torso, where the torso's surface is within the explained
#: distance of much of it.
SWUNG_BACK = {"l_upper_arm": (0.0, -0.6, 0.0), "l_lower_arm": (0.0, 2.2, 0.0)}


def test_unexplained_is_the_cost_left_within_reach():
    """Against brute force: the weighted truncated cost of the points within the chain's reach
    (its joint to its far end, plus the explained distance), and their cost-weighted centroid."""
    tracker = _tracker()
    model = tracker.model
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, SWUNG_BACK)
    measurements = next(_frames(model, {}, 1))
    points, weights = person_points(measurements, model, rot, trans, tracker.config)
    chain, tau = chains(model)[0], 0.1
    d = surface_distances(model, rot, trans, points)
    check = check_chain(model, rot, trans, d, points, weights, chain, tau)
    joint = trans[model.index["l_upper_arm"]]
    reach = model.length[chain].sum() + tau
    cost = [w * min(dk, tau) ** 2 / tau ** 2 if np.linalg.norm(p - joint) <= reach else 0.0
            for p, w, dk in zip(points, weights, d.min(axis=0))]
    assert check.unexplained == pytest.approx(sum(cost), rel=1e-9)
    np.testing.assert_allclose(check.toward, np.average(points, axis=0, weights=cost), atol=1e-9)
    # the hanging arm's data cost more than the swung-back arm explains: the chain is tried
    needed = needed_gain(tracker.config.limb_recovery_min_gain, float(weights.sum()),
                         tracker.config)
    assert check.unexplained > max(check.explains, needed)
    # counted as points no limb explains at all, they would not be: most lie within tau
    near = (np.linalg.norm(points - joint, axis=1) <= reach) & (d.min(axis=0) >= tau)
    assert float(weights[near].sum()) < needed


def test_an_arm_swung_back_off_a_hanging_arm_is_reseated():
    """The person's arms hang; the model's left arm is swung back with the forearm folded
    forward (0.33 m from the wrist). Recovery puts it back on the hanging arm's data within
    two frames; without recovery it stays off (the negative control)."""
    errors, _ = _track({}, SWUNG_BACK, 6, limb_recovery=True)
    assert errors[0]["l_wrist"] > 0.3
    assert max(e["l_wrist"] for e in errors[2:]) < 0.05
    assert errors[-1]["r_wrist"] < 0.05 and errors[-1]["vc7"] < 0.05
    errors, _ = _track({}, SWUNG_BACK, 6, limb_recovery=False)
    assert min(e["l_wrist"] for e in errors) > 0.3

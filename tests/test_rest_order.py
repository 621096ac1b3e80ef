"""The parts-out-of-view rule one joint further out (``Tracker._rest_out_of_view_on_parent``)
tests the view first, on all of its parts put at rest at once, and gathers the person's points
only for a part whose rest lies out of view. That order gives each part the rule's former
answer because resting a part leaves every other part's poses as they were and a limb's counts
in view (``limb_in_view``) are its own samples': checked here on random postures and cameras,
to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from test_tracker_recovery import _kept_at_rest, _tracker
from test_tracker_scene import posed
from voodoo_cli.tracker.evidence import limb_in_view


def _second_joint_parts(model):
    parts = []
    for root in np.nonzero(model.parent_index > 0)[0]:
        if model.parent_index[model.parent_index[root]] == 0:
            parts.append(model.subtree(root))
    return parts


@pytest.mark.parametrize("seed", range(4))
def test_parts_rested_together_count_as_each_rested_alone(seed):
    rng = np.random.default_rng(seed)
    tracker = _tracker()
    model = tracker.model
    camera = np.array([rng.uniform(-0.5, 0.5), rng.uniform(0.0, 2.2), rng.uniform(0.3, 1.6)])
    truth = posed(model, (0.0, 3.0), -np.pi / 2, {})
    _kept_at_rest(tracker, truth, truth, camera)  # the frame's range images in tracker._views
    assert tracker._views
    bends = {name: tuple(rng.normal(0.0, 0.8, 3)) for name in model.names[1:]}
    rot, trans = posed(model, (0.0, 3.0), rng.uniform(-np.pi, np.pi), bends)
    parts = _second_joint_parts(model)
    assert len(parts) >= 4  # two forearms, two lower legs
    together = model.rested(rot, trans, np.any(parts, axis=0))
    counts = limb_in_view(model, *together, tracker._views, tracker.config.kdtree_spacing)
    assert counts[2].sum() > 0  # some samples face the sensor
    for part in parts:
        alone = model.rested(rot, trans, part)
        np.testing.assert_array_equal(alone[0][part], together[0][part])
        np.testing.assert_array_equal(alone[1][part], together[1][part])
        own = limb_in_view(model, *alone, tracker._views, tracker.config.kdtree_spacing)
        for mine, theirs in zip(own, counts):
            np.testing.assert_array_equal(mine[part], theirs[part])

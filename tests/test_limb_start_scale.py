"""Known answer for the start's scale of a person whose arm reaches the image border: the
crown is seen with data beyond it on both sides, so the scale comes from its height, as for a
person wholly in view (the arm held out to the border does not make the top a shoulder)."""

from __future__ import annotations

import numpy as np

from test_tracker_scene import CAMERA, background, ellipsoid_body, tof_cloud
from test_tracker_start import measured, person
from voodoo_cli.config import Config
from voodoo_cli.tracker.tracker import Tracker

ARMS_OUT = {"l_upper_arm": (1.47, 0.0, 0.0), "r_upper_arm": (-1.47, 0.0, 0.0)}


def test_a_short_person_with_an_arm_out_to_the_border_is_scaled_to_their_crown():
    """A person 0.9 times the model's size (1.54 m) at 2.2 m with the arms held out sideways,
    0.45 m to the side: the left hand leaves the view (premise checked), the crown does not.
    The started model's standing height is the crown's within 2 cm."""
    model, rot, trans = person(ARMS_OUT, xy=(0.45, 2.2), scale=0.9)
    body = ellipsoid_body(model, rot, trans)
    crown = float(np.asarray(body.vertices)[:, 2].max())
    cloud = tof_cloud(body + background(), np.random.default_rng(0), noise=0.005, resolution=2.0)
    person_cloud = cloud[(np.abs(cloud[:, 1] - 2.2) < 0.4) & (cloud[:, 2] > 0.05)]
    hand = np.asarray(body.vertices)[:, 0].max()
    view_edge = person_cloud[:, 0].max()
    assert hand > view_edge + 0.05  # the hand held out is cut by the view's border
    config = Config()
    config.tracker.body_size.enabled = False  # the start's scale alone
    tracker = Tracker(config)
    assert tracker.step(measured(cloud, camera=CAMERA)).initialised
    print(f"model height {tracker.model.height():.3f} m, crown {crown:.3f} m, "
          f"scale {tracker.model.scale:.3f}")
    assert abs(tracker.model.height() - crown) < 0.02

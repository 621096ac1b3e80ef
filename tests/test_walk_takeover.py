"""A track given up for a walker nearer the sensor (``nearer_person``), known answers on
ray-cast scenes: the frames in which it explained none of what moved come out empty, or
tracked back from the walker where the walker was in view, never as the track of the room."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree
from test_tracker_scene import ellipsoid_body, posed, tof_cloud, true_points
from test_tracker_walk import HALF_VIEW, RATE_HZ, Step, box, floor, measured

from voodoo_cli.config import Config
from voodoo_cli.tracker.batch import backward_filled
from voodoo_cli.tracker.initialise import Start
from voodoo_cli.tracker.measurements import BodyPoints
from voodoo_cli.tracker.model import BodyModel
from voodoo_cli.tracker.tracker import Tracker

CABINET = box((0.5, 0.6, 1.8), (0.9, 4.2, 0.0))  # person-sized, 4.2 m away


def walker_frames(model: BodyModel, frames: int, start_x: float = -2.4, speed: float = 1.0):
    """A person walking in from the left 3 m in front of the camera, beside the cabinet: per
    frame the measurements with the walker's points as body points (a perfect background
    model: what moved), the true points and the true root x."""
    rng = np.random.default_rng(0)
    out = []
    for k in range(frames):
        x = start_x + speed * k / RATE_HZ
        rot, trans = posed(model, (x, 3.0), 0.0, {})
        mesh = ellipsoid_body(model, rot, trans)
        cloud = tof_cloud(mesh + floor() + CABINET, rng, outliers=0.01)
        surface = np.asarray(mesh.sample_points_uniformly(20000).points)
        m = measured(cloud, k / RATE_HZ)
        moved = cloud[cKDTree(surface).query(cloud)[0] < 0.05]
        if len(moved):
            m.body.append(BodyPoints.make(moved, source="tof"))
        out.append((m, true_points(model, rot, trans), x, (rot, trans)))
    return out


def filled_steps(flagged: bool, frames: int = 30):
    """The steps of a track started on the cabinet (as a start made before the walker came
    into view is), which the nearer-person rule gives up for the walker once they are in
    view, through the backward pass; ``flagged`` False: with the takeover's flag cleared (a
    track the tracker never gave up). Also the frame of the takeover."""
    config = Config()
    model = BodyModel.from_config(config.model)
    frames_ = walker_frames(model, frames)
    tracker = Tracker(config)
    tracker.start(Start(model, *posed(model, (1.15, 4.2 - 0.12), -np.pi / 2, {})))
    steps = [Step(m, tracker.step(m), model) for m, *_ in frames_]
    assert all(s.posture.initialised for s in steps)
    takeovers = [k for k, s in enumerate(steps) if s.posture.took_over]
    assert len(takeovers) == 1, takeovers
    if not flagged:
        steps = [dataclasses.replace(s, posture=dataclasses.replace(s.posture, took_over=False))
                 for s in steps]
    filled = list(backward_filled(iter(steps), lambda: Tracker(config), config.tracker))
    assert [s.measurements.stamp for s in filled] == [m.stamp for m, *_ in frames_]
    return filled, frames_, takeovers[0]


def on_cabinet(posture) -> bool:
    root = posture.joints.get("humanoid_root")
    return root is not None and np.linalg.norm(root[:2] - np.array([1.15, 4.08])) < 0.3


def test_a_track_given_up_for_a_nearer_walker_leaves_no_track_of_the_room():
    """Before the takeover the cabinet's track explains none of what moved: no frame comes
    out on the cabinet; the frames where the walker is wholly out of view are empty, and
    from where the walker is wholly in view the frames are on the walker (tracked back)."""
    filled, frames, takeover = filled_steps(flagged=True)
    print("takeover at frame", takeover, "x", frames[takeover][2])
    for step, (_, truth, x, _) in zip(filled, frames):
        assert not on_cabinet(step.posture), step.measurements.stamp
        if x < -3.0 * HALF_VIEW - 0.4:  # wholly out of view at the side
            assert not step.posture.initialised, (step.measurements.stamp, x)
        elif x > -3.0 * HALF_VIEW + 0.3:  # wholly in view
            root = step.posture.joints.get("humanoid_root")
            assert root is not None and np.linalg.norm(root[:2] - truth["humanoid_root"][:2]) < 0.25, x


def test_without_a_takeover_the_track_of_the_cabinet_is_passed_on_as_tracked():
    """The known answer the test above rests on: the same steps with the takeover's flag
    cleared come out as tracked, on the cabinet until the takeover."""
    filled, frames, takeover = filled_steps(flagged=False)
    assert takeover > 10
    assert all(on_cabinet(s.posture) for s in filled[:takeover])

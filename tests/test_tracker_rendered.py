"""The tracker on frames of the session renderer (``voodoo_cli.synth``): a person of another
body model (the renderer's skinned mesh, another subject's proportions), seen by the simulated
ToF camera with its faults, initialised automatically and tracked against the ground truth."""

import numpy as np

from voodoo_cli.config import Config
from voodoo_cli.tracker.measurements import FreePoints, Measurements
from voodoo_cli.tracker.tracker import Tracker

from voodoo_cli.synth import generate  # the project's own module: an import error must fail


def world_points(frame) -> np.ndarray:
    """(N, 3) world points of the frame's depth image by the pinhole model (NaN: no return)."""
    depth = frame.depth
    k = depth.camera.k
    v, u = np.nonzero(np.isfinite(depth.depth))
    z = depth.depth[v, u].astype(np.float64)
    camera = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=1)
    return frame.world_from_camera[depth.frame_id].apply(camera)


def test_tracks_a_standing_person_in_rendered_tof_frames():
    tracker = Tracker(Config())
    errors = []
    for rendered in generate.synthetic_frames("wave", 0, seed=0, times_s=np.arange(10) / 20):
        frame = rendered.frame
        origin = frame.world_from_camera[frame.depth.frame_id].translation
        posture = tracker.step(Measurements(frame.stamp, [FreePoints.make(world_points(frame), source="tof")],
                                            viewpoints={"tof": origin}))
        assert posture.initialised  # found in the very first frame
        errors.append([np.linalg.norm(posture.joints[j] - frame.ground_truth[j])
                       for j in posture.joints])
    errors = np.array(errors)
    print("mean per joint (m):", np.round(errors.mean(axis=0), 3))
    assert errors.shape[1] == 16
    assert errors.mean() < 0.05
    assert errors.max() < 0.12

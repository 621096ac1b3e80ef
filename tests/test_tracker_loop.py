"""The loop of section IV-B step by step: known answers for each step and for a single limb."""

import numpy as np
import pytest

from voodoo_cli.config import Config
from voodoo_cli.recording.frames import Transform
from voodoo_cli.tracker import loop
from voodoo_cli.tracker.config import BodyModelConfig, LimbConfig, TrackerConfig
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.measurements import (HAND_POINTS, BodyPoints, FreePoints, LimbPoints,
                                             LineRelations, Measurements, PointRelations)
from voodoo_cli.tracker.model import BodyModel, rotation_from_vector
from voodoo_cli.tracker.tracker import Tracker

TORSO = LimbConfig("torso", None, (0.10, 0.15), (0.11, 0.17), 0.55,
                   points={"humanoid_root": (0.0, 0.0, 0.0), "vc7": (0.0, 0.0, 0.55),
                           "l_shoulder": (0.0, 0.20, 0.50), "r_shoulder": (0.0, -0.20, 0.50),
                           "l_hip": (0.0, 0.09, 0.0), "r_hip": (0.0, -0.09, 0.0)})


def one_limb_model() -> BodyModel:
    return BodyModel.from_config(BodyModelConfig(limbs=[TORSO], joints=[]))


def frustum_surface(model: BodyModel, i: int, n: int, rng) -> np.ndarray:
    """(n, 3) points spread over limb i's whole closed surface, in its own frame."""
    s = rng.random(n)
    theta = rng.uniform(0, 2 * np.pi, n)
    a = model.a0[i] + s * (model.a1[i] - model.a0[i])
    b = model.b0[i] + s * (model.b1[i] - model.b0[i])
    side = np.stack([a * np.cos(theta), b * np.sin(theta), s * model.length[i]], 1)
    caps = rng.random(n) < 0.15  # some on the two caps, filling them
    r = np.sqrt(rng.random(n))
    side[caps, 0] *= r[caps]
    side[caps, 1] *= r[caps]
    side[caps, 2] = np.where(rng.random(caps.sum()) < 0.5, 0.0, model.length[i])
    return side


def frame_input(model, **arrays) -> loop.FrameInput:
    empty3, empty = np.zeros((0, 3)), np.zeros(0)
    fields = dict(free_points=empty3, free_weights=empty, body_points=empty3, body_weights=empty,
                  limb_points=empty3, limb_weights=empty, limb_limb=np.zeros(0, int),
                  relation_points=empty3, relation_weights=empty, relation_limb=np.zeros(0, int),
                  relation_local=empty3, ray_origins=empty3, ray_directions=empty3,
                  ray_weights=empty, ray_limb=np.zeros(0, int), ray_local=empty3)
    fields.update(arrays)
    return loop.FrameInput(**fields)


def test_single_limb_recovers_a_known_rigid_motion_from_its_own_noisy_surface():
    rng = np.random.default_rng(1)
    model = one_limb_model()
    true_r = rotation_from_vector((0.12, -0.08, 0.15))
    true_t = np.array([0.04, -0.05, 1.03])
    points = frustum_surface(model, 0, 1500, rng) @ true_r.T + true_t
    points += rng.normal(0, 0.003, points.shape)
    config = TrackerConfig(max_iterations=40, epsilon=1e-12, sampling_factor=1.0,
                           max_points_per_limb=5000, kdtree_prune=False)
    result = loop.fit_frame(model, Bands.of(model), np.eye(3)[None], np.array([[0.0, 0.0, 1.0]]),
                            frame_input(model, free_points=points, free_weights=np.ones(len(points))),
                            config)
    angle = np.degrees(np.arccos(np.clip((np.trace(result.rotation[0].T @ true_r) - 1) / 2, -1, 1)))
    assert angle < 0.5
    assert np.linalg.norm(result.translation[0] - true_t) < 0.003
    assert result.residual[0] < 0.005  # about the noise
    assert result.n_points[0] == 1500


def test_one_iteration_equals_the_weighted_svd_solution_of_its_correspondences():
    """Point relations on the six named torso points, no prior: step 7 must be Kabsch/Horn."""
    rng = np.random.default_rng(2)
    model = one_limb_model()
    names = list(TORSO.points)
    local = np.array([TORSO.points[n] for n in names])
    true_r, true_t = rotation_from_vector((0.3, 0.2, -0.4)), np.array([0.5, 2.0, 1.0])
    data = local @ true_r.T + true_t + rng.normal(0, 0.02, local.shape)
    weights = rng.uniform(0.5, 5.0, len(names))
    config = TrackerConfig(max_iterations=1, prior_weight=0.0)
    frame = loop.FrameInput.gather(Measurements(point_relations=[PointRelations.make(names, data, weights)]),
                                   model)
    result = loop.fit_frame(model, Bands.of(model), np.eye(3)[None], np.zeros((1, 3)), frame, config)
    # weighted Kabsch by SVD
    w = weights / weights.sum()
    mc, dc = w @ local, w @ data
    h = ((local - mc) * w[:, None]).T @ (data - dc)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1, 1, d]) @ u.T
    np.testing.assert_allclose(result.rotation[0], r, atol=1e-9)
    np.testing.assert_allclose(result.translation[0], dc - r @ mc, atol=1e-9)
    assert set(result.correspondences.kind) == {loop.POINT}


def overlap_model() -> BodyModel:
    """Three parallel vertical limbs: A (root) at the origin, B (child of A) at x = 0.15, C (child
    of B, so not adjacent to A) at y = 0.15; radius 0.1, boxes overlapping."""
    def limb(name, parent, offset):
        return LimbConfig(name, parent, (0.1, 0.1), (0.1, 0.1), 1.0, offset)
    return BodyModel.from_config(BodyModelConfig(
        limbs=[limb("A", None, (0, 0, 0)), limb("B", "A", (0.15, 0, 0)), limb("C", "B", (-0.15, 0.15, 0))],
        joints=[]))


@pytest.mark.parametrize("policy, expected", [
    ("shared", [{"A", "C"}, {"A", "B"}, set()]),
    ("exclusive", [{"A"}, {"A"}, set()]),
    ("adjacent", [{"A"}, {"A", "B"}, set()]),
])
def test_overlap_policies(policy, expected):
    model = overlap_model()
    rot, trans = model.rest_poses(Transform(np.eye(3), np.zeros(3)))
    points = np.array([[-0.02, 0.07, 0.5],   # in A's and C's boxes, nearer A; C not adjacent to A
                       [0.07, 0.0, 0.5],     # in A's and B's boxes, nearer A; B adjacent to A
                       [1.0, 1.0, 0.5]])     # in no box
    point, limb = loop.assign_to_limbs(loop.to_limb_frames(points, rot, trans), model, 0.02, policy)
    got = [{model.names[l] for p, l in zip(point, limb) if p == k} for k in range(len(points))]
    assert got == expected


def test_limb_frames_match_the_inverse_poses():
    model = BodyModel.from_config(BodyModelConfig())
    rot, trans = model.standing_poses((0.3, 2.0), 1.1)
    points = np.random.default_rng(0).normal(size=(7, 3))
    local = loop.to_limb_frames(points, rot, trans)
    for i in range(len(rot)):
        np.testing.assert_allclose(local[:, i].T, Transform(rot[i], trans[i]).inverse().apply(points),
                                   atol=1e-12)


def test_downsampling_keeps_within_the_bounds_evenly():
    limb = np.repeat([0, 1, 2, 3], [5, 30, 100, 1000])
    keep = loop.downsample(limb, 5, factor=0.5, min_points=20, max_points=200)
    assert np.bincount(limb[keep], minlength=5).tolist() == [5, 20, 50, 200, 0]
    kept = np.nonzero(keep & (limb == 3))[0] - 135  # ranks within limb 3: evenly spread
    assert np.all(np.diff(kept) == 5)
    shuffled = np.random.default_rng(0).permutation(limb)
    keep = loop.downsample(shuffled, 5, 0.5, 20, 200)
    assert np.bincount(shuffled[keep], minlength=5).tolist() == [5, 20, 50, 200, 0]


def test_body_box_and_kdtree_pruning_keep_only_points_near_the_model():
    model = BodyModel.from_config(BodyModelConfig())
    rot, trans = model.standing_poses((0.0, 3.0), 0.0)
    lo, hi = loop.body_box(model, rot, trans, 0.1)
    corners = model.box_corners_world(rot, trans, 0.0).reshape(-1, 3)
    assert np.all(loop.in_box(corners, lo, hi))
    assert not loop.in_box(np.array([[0.0, 3.0, hi[2] + 0.01]]), lo, hi)[0]
    local, limb = model.surface_samples(0.05)
    surface = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    rng = np.random.default_rng(0)
    cloud = rng.uniform(lo, hi, (3000, 3))
    near = loop.near_model_surface(cloud, surface, 0.1)
    brute = np.min(np.linalg.norm(cloud[:, None] - surface[None], axis=2), axis=1) <= 0.1
    np.testing.assert_array_equal(near, brute)


def test_kdtree_pruning_keeps_a_point_above_the_top_of_the_head():
    """6 cm above the top of the head and under max_distance: a valid point, kept by the
    pruning (which once searched only side samples, 11.7 cm from it) and used by the fit."""
    model = BodyModel.from_config(BodyModelConfig())
    rot, trans = model.standing_poses((0.0, 3.0), 0.0)
    h = model.index["head"]
    above = rot[h] @ np.array([0.0, 0.0, model.length[h] + 0.06]) + trans[h]
    local, limb = model.surface_samples(0.05)
    surface = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    assert loop.near_model_surface(above[None], surface, 0.1)[0]
    config = TrackerConfig(max_iterations=1, limb_box_margin=0.08)  # the box must hold it too
    frame = loop.FrameInput.gather(Measurements(free=[FreePoints.make(above[None])]), model)
    result = loop.fit_frame(model, Bands.of(model), rot, trans, frame, config)
    assert result.n_points[h] == 1 and result.n_points.sum() == 1


def resting_tracker(**settings) -> Tracker:
    config = Config()
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    config.tracker.start_yaw = -np.pi / 2
    for k, v in settings.items():
        setattr(config.tracker, k, v)
    tracker = Tracker(config)
    tracker.step(Measurements())
    return tracker


def hand_world(tracker: Tracker, side="l") -> np.ndarray:
    i, local = tracker.model.point_locations[HAND_POINTS[side]][0]
    return tracker.rotation[i] @ local + tracker.translation[i]


def test_a_ray_alone_pulls_the_hand_onto_it():
    tracker = resting_tracker()
    hand = hand_world(tracker)
    torso_before = tracker.translation[0].copy()
    origin = np.array([0.0, 0.0, 1.2])  # camera of the robot
    target = hand + np.array([0.0, -0.08, 0.10])  # the hand seen a little higher
    ray = LineRelations.make([HAND_POINTS["l"]], [origin], [target - origin], weights=20.0)

    def distance_to_ray():
        p = hand_world(tracker)
        d = ray.directions[0]
        return np.linalg.norm((p - origin) - np.dot(p - origin, d) * d)

    before = distance_to_ray()
    for _ in range(10):
        posture = tracker.step(Measurements(line_relations=[ray]))
    assert before > 0.08  # starts well off the ray
    assert distance_to_ray() < 0.015  # the elbow's limit (no hyperextension) holds it a little
    # nothing else holds the body: it may follow a little, through the bands
    assert np.linalg.norm(tracker.translation[0] - torso_before) < 0.05
    assert set(posture.correspondences.kind) == {"line", "band"}


@pytest.mark.parametrize("heavy", [0, 1])
def test_the_heavier_weight_wins(heavy):
    """Two point relations disagree about the hand by 20 cm: the hand ends near the heavier."""
    tracker = resting_tracker()
    hand = hand_world(tracker)
    places = np.array([hand + [0.0, 0.0, 0.10], hand + [0.0, 0.0, -0.10]])
    weights = np.where(np.arange(2) == heavy, 30.0, 1.0)
    relation = PointRelations.make([HAND_POINTS["l"]] * 2, places, weights)
    for _ in range(10):
        tracker.step(Measurements(point_relations=[relation]))
    d = np.linalg.norm(places - hand_world(tracker), axis=1)
    assert d[heavy] < 0.03 < d[1 - heavy]


def test_body_points_join_after_the_box_filter_and_limb_points_after_assignment():
    tracker = resting_tracker(kdtree_prune=False, sampling_factor=1.0, max_points_per_limb=1000)
    model = tracker.model
    i = model.index["l_lower_arm"]
    surface = frustum_surface(model, i, 200, np.random.default_rng(3))
    on_arm = surface @ tracker.rotation[i].T + tracker.translation[i]
    far = np.array([[0.0, 9.0, 1.0]])  # far outside the body box: a free point is dropped
    posture = tracker.step(Measurements(free=[FreePoints.make(far)],
                                        body=[BodyPoints.make(on_arm[:100])],
                                        limb=[LimbPoints.make("l_lower_arm", on_arm[100:])]))
    kinds = posture.correspondences.kind
    limbs = posture.correspondences.limb
    assert "free" not in kinds
    # limb points skip the box assignment: all on their limb; body points go by the boxes
    assert np.sum(kinds == "limb") == 100 and np.all(limbs[kinds == "limb"] == i)
    assert np.sum(kinds == "body") == 100
    assert np.mean(limbs[kinds == "body"] == i) > 0.8


def test_the_lower_legs_data_end_at_the_ankles():
    model = BodyModel.from_config(Config().model)
    ends = loop.data_ends(model, ("l_ankle", "r_ankle"))
    for i, name in enumerate(model.names):
        if name.endswith("lower_leg"):
            assert ends[i] == pytest.approx(model.limbs[i].points[f"{name[0]}_ankle"][2])
        else:
            assert ends[i] == np.inf
    assert np.all(loop.data_ends(model, ()) == np.inf)


@pytest.mark.parametrize("kernels", ["numba", "numpy"])
def test_a_foot_does_not_pull_the_lower_leg_forward(kernels):
    """A standing model seen from the front with a foot in front of each ankle (a box 18 cm
    forward, as a shoe): with the lower legs' data ending at the ankles the ankles stay within
    3 mm of where the legs' own surface puts them; with no end the feet pull them forward."""
    rng = np.random.default_rng(3)
    model = BodyModel.from_config(Config().model)
    rot, trans = model.standing_poses((0.0, 0.0), 0.0)  # facing +x
    parts = []
    for i in range(len(model.names)):
        local = frustum_surface(model, i, 800, rng)
        parts.append(local[local[:, 0] > 0] @ rot[i].T + trans[i])  # the front half
    points = np.concatenate(parts)
    foot = []
    for side in ("l", "r"):
        i = model.index[f"{side}_lower_leg"]
        ankle = rot[i] @ model.limbs[i].points[f"{side}_ankle"] + trans[i]
        box = rng.uniform([0.0, -0.045, 0.0], [0.18, 0.045, ankle[2]], (400, 3))
        box[:, :2] += ankle[:2]
        foot.append(box)
    points = np.concatenate([points, *foot])
    points = points[points[:, 2] > 0.02]  # above the floor cut
    frame = frame_input(model, free_points=points, free_weights=np.ones(len(points)))

    def ankle_forward(ends):
        config = TrackerConfig(kernels=kernels, data_end_points=ends, floor_height=0.0,
                               kdtree_prune=False, max_iterations=20)
        result = loop.fit_frame(model, Bands.of(model), rot, trans, frame, config)
        i = model.index["l_lower_leg"]
        p = model.limbs[i].points["l_ankle"]
        return float((result.rotation[i] @ p + result.translation[i])[0]
                     - (rot[i] @ p + trans[i])[0])

    assert abs(ankle_forward(("l_ankle", "r_ankle"))) < 0.003
    assert ankle_forward(()) > 0.01

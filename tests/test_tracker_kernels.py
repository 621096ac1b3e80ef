"""The compiled kernels against their numpy reference (geometry, loop) on random inputs and edges.

The kernels compile on first use (numba keeps them on disk afterwards); every test here uses
small inputs so that nothing but that one compilation costs time.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from voodoo_cli.tracker import evidence, geometry, kernels, loop
from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.model import BodyModel
from voodoo_cli.tracker.config import BodyModelConfig

from test_tracker_geometry import SHAPES, _test_points


def _random_frustums(rng, n: int, lean: bool) -> np.ndarray:
    """(n, 5) a0, b0, a1, b1, length: semi-axes 1-20 cm, some tapering across (x to y)."""
    a0, b0 = rng.uniform(0.01, 0.2, (2, n))
    if lean:
        a1, b1 = rng.uniform(0.01, 0.2, (2, n))
    else:
        a1, b1 = a0 * rng.uniform(0.7, 1.1, n), b0 * rng.uniform(0.7, 1.1, n)
    return np.stack([a0, b0, a1, b1, rng.uniform(0.05, 0.6, n)], 1)


def _compare_closest(points, shapes, limb):
    ref_closest, ref_distance = geometry.closest_points_on_frustum(points, *shapes[limb].T)
    closest, distance = kernels.closest_points_on_frustums(
        np.ascontiguousarray(points), limb, *(np.ascontiguousarray(c) for c in shapes.T))
    np.testing.assert_allclose(distance, ref_distance, rtol=0, atol=1e-12)
    np.testing.assert_allclose(closest, ref_closest, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_closest_points_equal_the_reference_on_every_kind_of_point(name):
    """Inside, outside, rims, on the axis, beyond the caps, far away, in the symmetry planes."""
    rng = np.random.default_rng(3)
    points = _test_points(SHAPES[name], rng)
    _compare_closest(points, np.array([SHAPES[name]]), np.zeros(len(points), dtype=np.int64))


@pytest.mark.parametrize("lean", [False, True])
def test_closest_points_equal_the_reference_on_random_frustums(lean):
    rng = np.random.default_rng(11 + lean)
    shapes = _random_frustums(rng, 40, lean)
    limb = rng.integers(0, len(shapes), 3000)
    size = shapes[limb, :4].max(axis=1)
    points = rng.normal(size=(3000, 3)) * size[:, None] * rng.choice([0.3, 1.0, 3.0], (3000, 1))
    points[:, 2] += rng.uniform(-0.2, 1.2, 3000) * shapes[limb, 4]
    points[:300, :2] = 0.0  # on the axis
    points[300:400, 1] = 0.0  # in the planes of symmetry
    points[400:500, 0] = -0.0
    _compare_closest(points, shapes, limb)


def test_closest_points_of_degenerate_ellipses_equal_the_reference():
    """Nearly flat ellipses (b a thousandth of a), a cone almost to a point, a thin disc."""
    shapes = np.array([[0.1, 1e-4, 0.08, 1e-4, 0.3], [0.1, 0.1, 1e-4, 1e-4, 0.3],
                       [0.1, 0.06, 0.1, 0.06, 1e-4], [1e-4, 0.1, 0.1, 1e-4, 0.2]])
    rng = np.random.default_rng(5)
    limb = np.repeat(np.arange(len(shapes)), 200)
    points = rng.uniform(-0.15, 0.15, (len(limb), 3)) + [0.0, 0.0, 0.1]
    _compare_closest(points, shapes, limb)


def test_closest_points_of_no_points_are_empty():
    closest, distance = kernels.closest_points_on_frustums(
        np.zeros((0, 3)), np.zeros(0, dtype=np.int64), *np.ones((5, 1)))
    assert closest.shape == (0, 3) and distance.shape == (0,)


def _model() -> BodyModel:
    return BodyModel.from_config(BodyModelConfig())


def _posed(model: BodyModel, rng) -> tuple[np.ndarray, np.ndarray]:
    """The standing model, every limb turned a little and moved at random."""
    rot, trans = model.standing_poses((0.2, 2.5), -1.2)
    turn = Rotation.from_rotvec(rng.normal(scale=0.2, size=(len(rot), 3))).as_matrix()
    return np.ascontiguousarray(turn @ rot), trans + rng.normal(scale=0.03, size=trans.shape)


def _cloud_around(model, rot, trans, rng, n=1500) -> np.ndarray:
    """Points on and around the posed model's limbs, and some further off."""
    limb = rng.integers(0, len(rot), n)
    local = rng.normal(size=(n, 3)) * 0.12
    local[:, 2] = rng.uniform(-0.1, 1.1, n) * model.length[limb]
    return np.einsum("nij,nj->ni", rot[limb], local) + trans[limb]


@pytest.mark.parametrize("policy", loop.OVERLAP_POLICIES)
def test_assignment_equals_the_reference_for_each_overlap_policy(policy):
    rng = np.random.default_rng(7)
    model = _model()
    rot, trans = _posed(model, rng)
    points = _cloud_around(model, rot, trans, rng)
    ref_point, ref_limb = loop.assign_to_limbs(loop.to_limb_frames(points, rot, trans), model,
                                               0.05, policy)
    point, limb, local = kernels.assign_to_limbs(
        points, rot, trans, model.a0, model.b0, model.a1, model.b1, model.length, model.adjacent,
        0.05, loop.OVERLAP_POLICIES.index(policy))
    np.testing.assert_array_equal(point, ref_point)
    np.testing.assert_array_equal(limb, ref_limb)
    expected = np.einsum("mji,mj->mi", rot[limb], points[point] - trans[limb])
    np.testing.assert_allclose(local, expected, atol=1e-12)
    assert len(set(point)) < len(point) or policy == "exclusive"  # some points overlap boxes


def test_assignment_of_no_points_is_empty():
    model = _model()
    rot, trans = model.standing_poses((0.0, 2.0), 0.0)
    point, limb, local = kernels.assign_to_limbs(
        np.zeros((0, 3)), np.ascontiguousarray(rot), trans, model.a0, model.b0, model.a1,
        model.b1, model.length, model.adjacent, 0.05, kernels.EXCLUSIVE)
    assert len(point) == len(limb) == len(local) == 0


@pytest.mark.parametrize("factor, low, high", [(0.5, 30, 150), (1.0, 0, 10**6), (0.1, 5, 8),
                                               (0.37, 0, 40)])
def test_downsampling_equals_the_reference_with_empty_and_small_limbs(factor, low, high):
    rng = np.random.default_rng(2)
    sizes = [0, 3, 29, 31, 200, 1000, 0, 61]  # limbs without points, below and above the bounds
    limb = rng.permutation(np.repeat(np.arange(len(sizes)), sizes))
    expected = loop.downsample(limb, len(sizes), factor, low, high)
    np.testing.assert_array_equal(kernels.downsample(limb, len(sizes), factor, low, high), expected)


def test_horn_equals_the_reference_and_flags_the_same_degenerate_groups():
    rng = np.random.default_rng(4)
    groups = []
    for g in range(8):
        n = [0, 1, 2, 40, 40, 40, 5, 40][g]  # empty, too few, collinear, one place, zero weight
        model = rng.normal(size=(n, 3)) * 0.2
        if g == 4:
            model = np.outer(rng.normal(size=n), [0.3, -0.2, 0.5])
        if g == 5:
            model = np.tile([0.1, 0.2, 0.3], (n, 1))
        turn = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        data = model @ turn.T + rng.normal(size=3) + rng.normal(scale=0.005, size=(n, 3))
        weight = rng.uniform(0.1, 2.0, n) * (g != 6)
        groups.append((model, data, weight, np.full(n, g)))
    model, data, weight, group = (np.concatenate(parts) for parts in zip(*groups))
    group = group.astype(np.int64)
    ref_r, ref_t, ref_valid = geometry.horn_batch(model, data, weight, group, 9)
    r, t, valid = kernels.horn_batch(model, data, weight, group, 9)
    np.testing.assert_array_equal(valid, ref_valid)
    assert list(valid) == [False, False, False, True, False, False, False, True, False]
    np.testing.assert_allclose(r, ref_r, atol=1e-12)
    np.testing.assert_allclose(t, ref_t, atol=1e-12)


def _surface_and_points(rng):
    """The posed model's surface samples (S, 3) and points (N, 3) around it and in the room."""
    model = _model()
    rot, trans = _posed(model, rng)
    local, limb = model.surface_samples(0.05)
    surface = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    points = np.concatenate([_cloud_around(model, rot, trans, rng),
                             rng.uniform([-1, 1, -0.5], [1.5, 4, 2.5], (500, 3))])
    return surface, points


def test_surface_pruning_equals_the_kdtree_search():
    rng = np.random.default_rng(8)
    surface, points = _surface_and_points(rng)
    expected = loop.near_model_surface(points, surface, 0.1)
    assert 0 < expected.sum() < len(points)
    np.testing.assert_array_equal(kernels.near_surface(points, surface, 0.1), expected)
    assert not kernels.near_surface(points, surface[:0], 0.1).any()


def test_surface_nearness_with_a_radius_per_point_equals_the_kdtree_search():
    """The whole-body evidence's test: each point's own radius (its depth error widens it)."""
    rng = np.random.default_rng(9)
    surface, points = _surface_and_points(rng)
    radii = rng.uniform(0.02, 0.3, len(points))
    expected = np.array([loop.near_model_surface(p[None], surface, r)[0]
                         for p, r in zip(points, radii)])
    assert 0 < expected.sum() < len(points)
    np.testing.assert_array_equal(kernels.near_surface_within(points, surface, radii), expected)
    assert not kernels.near_surface_within(points[:0], surface, radii[:0]).any()


def assert_numpys(got: np.ndarray, expected: np.ndarray) -> None:
    """``got`` is numpy's ``expected``: to the bit on this kind of machine (the kernels sum three
    products in the order numpy's einsum does with AVX2 or AVX-512), within 4 units in the last
    place on one whose numpy sums them in another order (the tracks then differ by rounding)."""
    assert got.shape == expected.shape and got.dtype == expected.dtype
    np.testing.assert_array_max_ulp(got, expected, maxulp=4)


def test_the_evidence_binning_is_the_numpy_reference_to_the_bit():
    """``evidence._bins`` (its arithmetic compiled, its trigonometry numpy's): the bins and
    ranges of the numpy function it replaced, for points near and far, on the sensor's
    origin (range 0) and straight above or below it, in any bin size."""
    rng = np.random.default_rng(13)
    for trial in range(40):
        n = int(rng.integers(1, 3000))
        points = rng.normal(0.0, 3.0, (n, 3)) * rng.choice([1e-3, 1.0, 10.0], (n, 1))
        origin = rng.normal(0.0, 1.0, 3)
        points[:3] = origin
        points[3:5] = origin + [[0.0, 0.0, 2.0], [0.0, 0.0, -0.5]]
        bin_rad = float(rng.choice([0.01, 0.03, 0.0173]))
        cell, distance = evidence._bins(points, origin, bin_rad)
        expected_cell, expected_distance = evidence.bins_reference(points, origin, bin_rad)
        np.testing.assert_array_equal(cell, expected_cell)
        assert_numpys(distance, expected_distance)
    assert evidence._bins(np.zeros((0, 3)), origin, 0.01)[0].shape == (0, 2)


def test_the_posed_model_surface_is_the_numpy_reference_to_the_bit():
    """``evidence._posed_surface`` (one compiled pass): the world samples and normals of the
    two einsums it replaced, at random poses."""
    rng = np.random.default_rng(14)
    model = BodyModel.from_config(BodyModelConfig())
    for trial in range(5):
        rot = Rotation.random(len(model.names), random_state=trial).as_matrix()
        trans = rng.normal(0.0, 2.0, (len(model.names), 3))
        for spacing in (0.05, 0.03):
            got = evidence._posed_surface(model, rot, trans, spacing)
            expected = evidence.posed_surface_reference(model, rot, trans, spacing)
            for a, b in zip(got, expected):
                assert_numpys(a, b)
            assert_numpys(evidence.posed_surface(model, rot, trans, spacing), expected[0])
            # which of them face a sensor: squarely, or at all (the model's front)
            world, normal, _ = expected
            for origin in rng.normal(0.0, 3.0, (3, 3)):
                for cos in (evidence.FACING_COS, 0.0):
                    facing = evidence._facing(world, normal, origin, cos)
                    assert 0 < facing.sum() < len(facing)
                    np.testing.assert_array_equal(facing, evidence.facing_reference(world, normal, origin, cos))


def test_the_box_test_a_coordinate_at_a_time_is_numpys_reduction():
    """``evidence.within_box`` answers as ``np.all((p >= lo) & (p <= hi), axis=1)``: on the
    box's faces (inside), beyond them, and for NaN coordinates (outside)."""
    rng = np.random.default_rng(15)
    lo, hi = np.array([-0.5, 0.0, 0.2]), np.array([0.5, 1.0, 1.8])
    points = rng.uniform(-1.0, 2.0, (5000, 3))
    points[:6] = [lo, hi, [lo[0], 0.5, 1.0], [np.nextafter(lo[0], -1), 0.5, 1.0],
                  [np.nan, 0.5, 1.0], [0.0, 0.5, np.inf]]
    expected = np.all((points >= lo) & (points <= hi), axis=1)
    assert 0 < expected.sum() < len(points) and expected[:4].tolist() == [True, True, True, False]
    np.testing.assert_array_equal(evidence.within_box(points, lo, hi), expected)
    np.testing.assert_array_equal(evidence.within_box(points[::3], lo, hi), expected[::3])


def test_the_limbs_in_view_are_the_numpy_references_counts():
    """``evidence.limb_in_view`` (its marks and counts compiled) counts per limb the samples
    in view, above or below it and facing a sensor as the numpy function it replaced, for
    two sensors whose views cut the model at different heights, and for none."""
    rng = np.random.default_rng(16)
    model = BodyModel.from_config(BodyModelConfig())
    rot, trans = model.standing_poses((0.0, 3.0), -np.pi / 2)
    views = []
    for origin, low, high in (((0.0, 0.0, 1.2), 0.6, 1.5), ((0.8, 0.5, 0.9), -0.1, 2.5)):
        origin = np.array(origin)
        # a wall 5 m away, seen between two elevations (the sensor's vertical field of view)
        wall = np.column_stack([rng.uniform(-3.0, 3.0, 8000), np.full(8000, 5.0),
                                rng.uniform(low, high, 8000)])
        views.append(evidence.RangeImage.of(wall, origin, 0.01))
    for trial in range(4):
        moved = trans + rng.normal(0.0, 0.3, trans.shape) * (trial > 0)
        for chosen in (views, views[:1], []):
            got = evidence.limb_in_view(model, rot, moved, chosen, 0.05)
            expected = evidence.limb_in_view_reference(model, rot, moved, chosen, 0.05)
            for a, b in zip(got, expected):
                assert a.dtype == b.dtype
                np.testing.assert_array_equal(a, b)
        assert all(part.sum() > 0 for part in evidence.limb_in_view(model, rot, moved, views, 0.05))


def test_the_backward_passs_foreground_equals_the_kdtree_search():
    """``batch.foreground`` (the body points a posture explains) by the grid kernel: the
    weight of the points that Open3D's KD-tree (``loop.near_model_surface``, the function it
    replaced) finds within each point's fit distance of the posed model surface."""
    from voodoo_cli.recording.frames import Transform
    from voodoo_cli.tracker import batch
    from voodoo_cli.tracker.measurements import BodyPoints, Measurements
    from voodoo_cli.tracker.tracker import Posture

    rng = np.random.default_rng(12)
    model = BodyModel.from_config(BodyModelConfig())
    config = TrackerConfig()
    rot, trans = model.standing_poses((0.3, 2.5), 0.4)
    posture = Posture(0.0, limb_poses={n: Transform(rot[i], trans[i])
                                       for i, n in enumerate(model.names)})
    local, limb = model.surface_samples(0.05)
    surface = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    points = surface[rng.integers(0, len(surface), 3000)] + rng.normal(0.0, 0.08, (3000, 3))
    # the weights of ToF and stereo points: the fit distance of each point its own
    measurements = Measurements(0.0, body=[
        BodyPoints.make(points[:2000], rng.uniform(0.5, 1.5, 2000), source="tof"),
        BodyPoints.make(points[2000:], rng.uniform(0.01, 0.2, 1000), source="stereo")])
    thinned, weights, posed, radii = batch._foreground_inputs(posture, model, measurements, config)
    expected = loop.near_model_surface(thinned, posed, radii)
    assert 0 < expected.sum() < len(thinned)
    assert batch.foreground(posture, model, measurements, config) == float(weights[expected].sum())
    assert batch.foreground(Posture(0.0), model, measurements, config) == 0.0


@pytest.mark.parametrize("with_sigma", [False, True])
def test_range_images_equal_the_reference(with_sigma):
    """Bins shared by many points, one point, none; lookups inside, outside and on empty bins."""
    rng = np.random.default_rng(10)
    cell = np.concatenate([rng.integers(-30, 40, (3000, 2)), [[-31, 41], [55, -60]]])
    ranges = rng.uniform(0.5, 6.0, len(cell))
    sigma = rng.uniform(0.0, 0.2, len(cell)) if with_sigma else None
    offset, grid, mean = kernels.range_grid(cell, ranges, sigma if with_sigma else np.zeros(0),
                                            with_sigma)
    ref_offset, ref_grid, ref_mean = evidence.range_grid_reference(cell, ranges, sigma)
    np.testing.assert_array_equal(offset, ref_offset)
    np.testing.assert_array_equal(grid, ref_grid)
    assert np.isinf(grid).any()
    if with_sigma:
        np.testing.assert_array_equal(mean, ref_mean)
    image = evidence.RangeImage(np.zeros(3), 0.01, offset, grid, ref_mean)
    asked = rng.integers(-90, 90, (4000, 2))
    data, got_sigma = kernels.range_lookup(asked, offset, grid,
                                           ref_mean if with_sigma else np.zeros((1, 1)), with_sigma)
    ref_data, ref_sigma = evidence.range_lookup_reference(image, asked)
    np.testing.assert_array_equal(data, ref_data)
    np.testing.assert_array_equal(got_sigma, ref_sigma)
    assert np.isnan(data).any() and np.isfinite(data).any()


def _scene_input(model, rot, trans, rng, with_relations: bool) -> loop.FrameInput:
    """Free points around the model with outliers and floor, plus (optionally) body and limb
    points, point relations and rays on named model points."""
    free = np.concatenate([_cloud_around(model, rot, trans, rng),
                           rng.uniform([-1, 1, 0.0], [1.5, 4, 2.5], (300, 3))])
    empty3, empty = np.zeros((0, 3)), np.zeros(0)
    fields = dict(free_points=free, free_weights=rng.uniform(0.5, 1.5, len(free)),
                  body_points=empty3, body_weights=empty, limb_points=empty3,
                  limb_weights=empty, limb_limb=np.zeros(0, dtype=np.int64),
                  relation_points=empty3, relation_weights=empty,
                  relation_limb=np.zeros(0, dtype=np.int64), relation_local=empty3,
                  ray_origins=empty3, ray_directions=empty3, ray_weights=empty,
                  ray_limb=np.zeros(0, dtype=np.int64), ray_local=empty3)
    if with_relations:
        head, hand = model.index["head"], model.index["l_lower_arm"]
        near_head = np.einsum("ij,nj->ni", rot[head], rng.normal(size=(40, 3)) * 0.05
                              + [0, 0, 0.15]) + trans[head]
        direction = rng.normal(size=(3, 3))
        fields.update(
            body_points=near_head[:20], body_weights=np.ones(20),
            limb_points=near_head[20:], limb_weights=np.full(20, 2.0),
            limb_limb=np.full(20, head, dtype=np.int64),
            relation_points=trans[[hand, head]] + 0.02, relation_weights=np.array([3.0, 1.0]),
            relation_limb=np.array([hand, head], dtype=np.int64),
            relation_local=np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.1]]),
            ray_origins=np.zeros((3, 3)) + [0, 0, 1.4],
            ray_directions=direction / np.linalg.norm(direction, axis=1, keepdims=True),
            ray_weights=np.full(3, 5.0), ray_limb=np.array([hand, head, head], dtype=np.int64),
            ray_local=np.array([[0.0, 0.0, 0.34], [0.09, 0.0, 0.17], [0.0, 0.0, 0.26]]))
    return loop.FrameInput(**fields)


@pytest.mark.parametrize("policy", loop.OVERLAP_POLICIES)
@pytest.mark.parametrize("with_relations", [False, True])
def test_a_whole_frame_fits_as_the_reference_does(policy, with_relations):
    rng = np.random.default_rng(9)
    model = _model()
    rot, trans = _posed(model, rng)
    true_rot, true_trans = _posed(model, rng)  # the data come from another posture
    frame = _scene_input(model, true_rot, true_trans, rng, with_relations)
    results = {}
    for compiled in ("numpy", "numba"):
        config = TrackerConfig(overlap=policy, kernels=compiled, max_iterations=6, epsilon=-1.0)
        results[compiled] = loop.fit_frame(model, Bands.of(model), rot, trans, frame, config)
    ref, new = results["numpy"], results["numba"]
    assert new.iterations == ref.iterations == 6
    np.testing.assert_allclose(new.rotation, ref.rotation, atol=1e-9)
    np.testing.assert_allclose(new.translation, ref.translation, atol=1e-9)
    np.testing.assert_array_equal(new.n_points, ref.n_points)
    np.testing.assert_allclose(new.residual, ref.residual, atol=1e-9)
    for name in ("data", "model", "limb", "kind", "weight"):
        a, b = getattr(new.correspondences, name), getattr(ref.correspondences, name)
        np.testing.assert_allclose(a, b, atol=1e-9, err_msg=name)
    assert np.abs(ref.translation - trans).max() > 0.01  # the fit did move the model


def test_band_targets_equal_the_reference_with_limits_passed_and_not():
    """Random limb poses pass most joint limits (a hinge bent backwards, an arm in the torso);
    the rest posture passes none: targets and weights as Bands.targets gives them."""
    model = BodyModel.from_config(BodyModelConfig())
    bands = Bands.of(model)
    rng = np.random.default_rng(5)
    rest_rot, rest_trans = model.standing_poses((0.0, 0.0), 0.0)
    cases = [(rest_rot, rest_trans)]
    for seed in range(20):
        rot = Rotation.random(len(model.names), random_state=seed).as_matrix()
        cases.append((rot, rng.normal(size=(len(model.names), 3))))
    active = 0
    for rot, trans in cases:
        rot, trans = np.ascontiguousarray(rot), np.ascontiguousarray(trans)
        ref_data, ref_weight = bands.targets(rot, trans)
        data, weight = bands.targets_compiled(rot, trans)
        np.testing.assert_allclose(data, ref_data, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(weight, ref_weight)
        active += int(np.count_nonzero(ref_weight[2 * len(bands.parent):]))
    assert active > 0
    assert not np.any(bands.targets(np.ascontiguousarray(rest_rot), rest_trans)[1][2 * len(bands.parent):])

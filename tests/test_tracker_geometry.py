"""The tracker's geometry against brute force: frustum closest points, weighted Horn, lines."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from voodoo_cli.tracker.geometry import (
    closest_points_on_frustum,
    closest_points_on_lines,
    horn,
    horn_batch,
    horn_sums_reference,
)

#: (a0, b0, a1, b1, length) in metres: the shapes the tracker's limbs and their extremes take.
SHAPES = {
    "forearm": (0.045, 0.038, 0.032, 0.028, 0.27),
    "circular": (0.05, 0.05, 0.03, 0.03, 0.25),
    "elongated": (0.20, 0.01, 0.15, 0.008, 0.20),
    "cone_like": (0.10, 0.08, 0.005, 0.004, 0.30),
    "cross_tapered": (0.10, 0.03, 0.03, 0.10, 0.20),
    "torso": (0.18, 0.10, 0.20, 0.12, 0.50),
    "flat_disc": (0.10, 0.06, 0.09, 0.05, 0.01),
    "widening": (0.02, 0.015, 0.08, 0.07, 0.15),
}


def _lateral_points(shape, theta: np.ndarray, s: np.ndarray) -> np.ndarray:
    a0, b0, a1, b1, length = shape
    return np.stack(
        [(a0 + s * (a1 - a0)) * np.cos(theta), (b0 + s * (b1 - b0)) * np.sin(theta), s * length],
        axis=-1,
    )


def _brute_force_distance(points: np.ndarray, shape) -> np.ndarray:
    """Distance to the closed frustum surface by dense sampling, then zooming in.

    Lateral surface: a 400 x 400 (theta, s) grid, then forty levels of a local 11 x 11 grid
    around the best sample, each twice as fine, then a quasi-Newton polish. Caps: a dense polar grid on each filled
    ellipse, plus the exact projection where a point lies over the ellipse.
    """
    a0, b0, a1, b1, length = shape
    theta = np.linspace(-np.pi, np.pi, 400, endpoint=False)
    s = np.linspace(0.0, 1.0, 400)
    grid = _lateral_points(shape, *np.meshgrid(theta, s, indexing="ij")).reshape(-1, 3)
    params = np.stack(np.meshgrid(theta, s, indexing="ij"), -1).reshape(-1, 2)
    best = np.empty((len(points), 2))
    best_d2 = np.empty(len(points))
    for i in range(0, len(points), 16):  # chunks keep the (16, 160000) distance table small
        d2 = ((points[i : i + 16, None, :] - grid[None]) ** 2).sum(-1)
        k = d2.argmin(1)
        best[i : i + 16] = params[k]
        best_d2[i : i + 16] = d2[np.arange(len(k)), k]
    step = np.array([2 * np.pi / 400, 1.0 / 399])
    offsets = np.stack(np.meshgrid(np.linspace(-1, 1, 11), np.linspace(-1, 1, 11), indexing="ij"), -1)
    offsets = offsets.reshape(-1, 2)
    for _ in range(40):
        cand = best[:, None, :] + offsets[None] * step
        cand[..., 1] = np.clip(cand[..., 1], 0.0, 1.0)
        d2 = ((_lateral_points(shape, cand[..., 0], cand[..., 1]) - points[:, None, :]) ** 2).sum(-1)
        k = d2.argmin(1)
        improved = d2[np.arange(len(k)), k] < best_d2
        best[improved] = cand[np.arange(len(k)), k][improved]
        best_d2 = np.minimum(best_d2, d2[np.arange(len(k)), k])
        step = step / 2.0
    for i in range(len(points)):  # a last local polish, since grids can stall in thin valleys
        squared = lambda ts, p=points[i]: float(np.sum((_lateral_points(shape, ts[0], ts[1]) - p) ** 2))
        polished = minimize(squared, best[i], method="L-BFGS-B", bounds=[(None, None), (0.0, 1.0)],
                            options={"ftol": 1e-30, "gtol": 1e-30})
        best_d2[i] = min(best_d2[i], polished.fun)
    rho, phi = np.meshgrid(np.linspace(0.0, 1.0, 60), np.linspace(-np.pi, np.pi, 240), indexing="ij")
    for a, b, z in ((a0, b0, 0.0), (a1, b1, length)):
        disc = np.stack([a * rho * np.cos(phi), b * rho * np.sin(phi), np.full_like(rho, z)], -1)
        d2 = ((points[:, None, :] - disc.reshape(1, -1, 3)) ** 2).sum(-1).min(1)
        over = (points[:, 0] / a) ** 2 + (points[:, 1] / b) ** 2 <= 1.0
        d2 = np.where(over, (points[:, 2] - z) ** 2, d2)
        best_d2 = np.minimum(best_d2, d2)
    return np.sqrt(best_d2)


def _test_points(shape, rng: np.random.Generator) -> np.ndarray:
    """Points inside, outside, near the rims, on the axis, beyond the caps, far away and in the
    symmetry planes."""
    a0, b0, a1, b1, length = shape
    m = max(a0, b0, a1, b1)
    box = rng.uniform([-1.5 * m, -1.5 * m, -0.3 * length], [1.5 * m, 1.5 * m, 1.3 * length], (60, 3))
    inside = rng.uniform(-1, 1, (25, 3)) * [0.7 * min(a0, a1), 0.7 * min(b0, b1), 0.0]
    inside[:, 2] = rng.uniform(0.0, length, 25)
    rim_theta = rng.uniform(-np.pi, np.pi, 20)
    rims = _lateral_points(shape, rim_theta, rng.integers(0, 2, 20).astype(float))
    rims += rng.normal(scale=0.003, size=rims.shape)
    axis = np.zeros((10, 3))
    axis[:, 2] = np.linspace(-0.5 * length, 1.5 * length, 10)
    beyond = rng.uniform(-0.8, 0.8, (10, 3)) * [a1, b1, 0.0] + [0.0, 0.0, length]
    beyond[:, 2] += rng.uniform(0.001, 0.2, 10) * np.where(np.arange(10) % 2, 1, -1)
    beyond[1::2, 2] -= length  # every other one below the bottom cap
    far = rng.normal(size=(10, 3)) * 5.0
    # In the planes y = 0 and x = 0, inside and out: an end of the quadrant is stationary there.
    planes = rng.uniform([-1.5 * m, -1.5 * m, 0.0], [1.5 * m, 1.5 * m, length], (20, 3))
    planes[:10, 1] = 0.0
    planes[10:, 0] = 0.0
    return np.concatenate([box, inside, rims, axis, beyond, far, planes])


def _on_surface_residual(closest: np.ndarray, shape) -> np.ndarray:
    """How far (metres, roughly) each point is off the closed frustum surface: lateral points
    satisfy (x / a(z))^2 + (y / b(z))^2 = 1, cap points lie in z = 0 or z = length inside."""
    a0, b0, a1, b1, length = shape
    x, y, z = closest.T
    s = np.clip(z / length, 0.0, 1.0)
    a, b = a0 + s * (a1 - a0), b0 + s * (b1 - b0)
    level = (x / a) ** 2 + (y / b) ** 2
    lateral = np.abs(np.sqrt(level) - 1.0) * max(a0, b0, a1, b1) + np.abs(z - s * length)
    on_cap = (np.isclose(z, 0.0, atol=1e-15) | np.isclose(z, length, atol=1e-15)) & (level <= 1 + 1e-12)
    return np.where(on_cap, 0.0, lateral)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_frustum_matches_refined_brute_force(name):
    shape = SHAPES[name]
    points = _test_points(shape, np.random.default_rng(sorted(SHAPES).index(name)))
    closest, distance = closest_points_on_frustum(points, *shape)
    reference = _brute_force_distance(points, shape)
    # The answer is a surface point at the stated distance ...
    assert _on_surface_residual(closest, shape).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(points - closest, axis=1), distance, rtol=0, atol=1e-14)
    # ... so it can be no nearer than the true minimum; and no sampled surface point is nearer.
    assert (distance - reference).max() < 1e-12
    # And the polished brute force finds the same minimum.
    assert (reference - distance).max() < 1e-12


#: Points whose search once met a second local minimum: (shape, point): far points of
#: frustums whose ends differ in aspect, and points of steep frustums whose rulings lean
#: differently (see the module docstring of voodoo_cli.tracker.geometry).
SECOND_MINIMUM_CASES = [
    ((0.1193, 0.0249, 0.209, 0.1208, 0.1686), (-6.69099591, 8.74370933, -5.07129088)),
    ((0.1613, 0.0213, 0.325, 0.1719, 0.2235), (-0.6533339, -3.04255335, -1.78011098)),
    ((0.177, 0.0543, 0.7987, 0.6345, 0.4542), (-1.95202553, -6.12811142, -7.56222576)),
    ((0.1356, 0.1315, 0.045, 0.0097, 0.5391), (3.83256775, 3.74176922, 1.35188527)),
    ((0.1492, 0.0901, 0.1373, 0.9688, 0.4873), (0.0, -0.27083881, 0.234578)),
    ((0.10, 0.03, 0.03, 0.10, 0.20), (1.18713179, -0.97457124, 0.17037507)),
    ((0.045098302, 0.191233617, 0.067259551, 0.093747597, 0.015201128), (5.14912093, -1.8620835, 1.39259222)),
    ((0.0752, 0.0801, 0.003, 0.4039, 0.3321), (-0.00101368, 0.03264052, 0.06059617)),
    ((0.0191, 0.0599, 0.1821, 0.003, 0.2869), (-0.00713064221, 0.0000964066237, 0.0799519932)),
    ((0.019079818, 0.147786099, 0.054657496, 0.024900677, 0.109898502), (0.00048539, 0.0121931, 0.05197685)),
    ((0.037724606, 0.180911189, 0.003, 0.003, 0.576547362), (7.88468188, 9.81633712, 3.31527374)),
]


@pytest.mark.parametrize("shape, point", SECOND_MINIMUM_CASES)
def test_points_with_a_second_local_minimum(shape, point):
    points = np.array([point])
    _, distance = closest_points_on_frustum(points, *shape)
    assert abs(distance[0] - _brute_force_distance(points, shape)[0]) < 1e-12


@pytest.mark.parametrize("lean", ["gentle", "steep"])
def test_random_frustums_match_refined_brute_force(lean):
    """Random shapes, steeply tapered and crossed ones too (the major axis turning from x to y).
    Far more of these (hundreds of shapes) ran while developing; a few stay here as a guard."""
    rng = np.random.default_rng(100 if lean == "gentle" else 101)
    shapes = []
    while len(shapes) < 3:
        length = rng.uniform(0.02, 0.6)
        a0, b0 = rng.uniform(0.01, 0.2, 2)
        rate_a = rng.uniform(-1.5, 1.5)
        rate_b = rate_a + rng.choice([-1, 1]) * (rng.uniform(0.0, 0.1) if lean == "gentle" else rng.uniform(0.1, 2.0))
        a1, b1 = a0 + rate_a * length, b0 + rate_b * length
        if min(a1, b1) > 0.003:
            shapes.append((a0, b0, a1, b1, length))
    for shape in shapes:
        points = _test_points(shape, rng)
        closest, distance = closest_points_on_frustum(points, *shape)
        assert _on_surface_residual(closest, shape).max() < 1e-12
        assert np.abs(distance - _brute_force_distance(points, shape)).max() < 1e-12, shape


def _segment_distance_2d(q: np.ndarray, start, end) -> np.ndarray:
    """Distance of 2D points q (M, 2) to the segment from start to end."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    t = np.clip((q - start) @ (end - start) / np.sum((end - start) ** 2), 0.0, 1.0)
    return np.linalg.norm(q - (start + t[:, None] * (end - start)), axis=1)


def _trapezoid_distance(points: np.ndarray, r0: float, r1: float, length: float) -> np.ndarray:
    """Closed form for circular frustums: distance in the (r, z) half plane to the bottom,
    slanted and top edges of the trapezoid (0, 0), (r0, 0), (r1, length), (0, length)."""
    q = np.stack([np.hypot(points[:, 0], points[:, 1]), points[:, 2]], 1)
    return np.minimum.reduce([_segment_distance_2d(q, (0.0, 0.0), (r0, 0.0)),
                              _segment_distance_2d(q, (r0, 0.0), (r1, length)),
                              _segment_distance_2d(q, (r1, length), (0.0, length))])


@pytest.mark.parametrize("r0, r1, length", [(0.05, 0.03, 0.25), (0.02, 0.09, 0.1), (0.1, 0.001, 0.4), (0.06, 0.06, 0.3)])
def test_circular_frustum_equals_trapezoid_distance(r0, r1, length):
    rng = np.random.default_rng(7)
    points = rng.uniform(-2 * max(r0, r1), 2 * max(r0, r1), (4000, 3))
    points[:, 2] = rng.uniform(-0.5 * length, 1.5 * length, 4000)
    _, distance = closest_points_on_frustum(points, r0, r0, r1, r1, length)
    np.testing.assert_allclose(distance, _trapezoid_distance(points, r0, r1, length), rtol=0, atol=1e-12)


def test_surface_points_are_their_own_closest_points():
    shape = SHAPES["torso"]
    rng = np.random.default_rng(3)
    surface = _lateral_points(shape, rng.uniform(-np.pi, np.pi, 500), rng.uniform(0.0, 1.0, 500))
    closest, distance = closest_points_on_frustum(surface, *shape)
    assert distance.max() < 1e-12
    np.testing.assert_allclose(closest, surface, rtol=0, atol=1e-12)


def test_closest_point_moves_with_mirrored_points():
    shape = SHAPES["cross_tapered"]
    points = np.random.default_rng(4).normal(scale=0.1, size=(300, 3))
    closest, distance = closest_points_on_frustum(points, *shape)
    for flip in ([-1, 1, 1], [1, -1, 1], [-1, -1, 1]):
        mirrored, mirrored_distance = closest_points_on_frustum(points * flip, *shape)
        np.testing.assert_allclose(mirrored, closest * flip, rtol=0, atol=1e-14)
        np.testing.assert_allclose(mirrored_distance, distance, rtol=0, atol=1e-14)


def test_one_call_for_all_limbs_equals_one_call_per_limb():
    rng = np.random.default_rng(5)
    shapes = np.array(list(SHAPES.values()))
    limb = rng.integers(0, len(shapes), 10000)  # more than one block of points
    points = rng.normal(scale=0.15, size=(10000, 3))
    closest, distance = closest_points_on_frustum(points, *shapes[limb].T)
    for k, shape in enumerate(shapes):
        mine = limb == k
        c_k, d_k = closest_points_on_frustum(points[mine], *shape)
        # Each point's answer is its own: the same to the last bit whoever shares the call.
        np.testing.assert_array_equal(closest[mine], c_k)
        np.testing.assert_array_equal(distance[mine], d_k)


@pytest.mark.parametrize("steps", [0, 1, 3])
def test_fewer_newton_steps_stay_on_the_surface_and_only_overestimate(steps):
    shape = SHAPES["forearm"]
    points = np.random.default_rng(6).normal(scale=0.1, size=(2000, 3)) + [0, 0, 0.13]
    exact = closest_points_on_frustum(points, *shape)[1]
    closest, distance = closest_points_on_frustum(points, *shape, newton_steps=steps)
    assert _on_surface_residual(closest, shape).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(points - closest, axis=1), distance, rtol=0, atol=1e-14)
    assert (distance - exact).min() > -1e-14


def test_five_newton_steps_are_exact_for_limb_like_frustums():
    shape = SHAPES["forearm"]
    points = np.random.default_rng(8).normal(scale=0.1, size=(2000, 3)) + [0, 0, 0.13]
    exact = closest_points_on_frustum(points, *shape)[1]
    assert np.abs(closest_points_on_frustum(points, *shape, newton_steps=5)[1] - exact).max() < 1e-9


@pytest.mark.parametrize("name", ["elongated", "cross_tapered", "cone_like"])
def test_points_on_the_axis_are_exact_without_any_newton_step(name):
    a0, b0, a1, b1, length = SHAPES[name]
    z = np.linspace(-0.5 * length, 1.5 * length, 101)
    points = np.stack([np.zeros_like(z), np.zeros_like(z), z], 1)
    _, distance = closest_points_on_frustum(points, a0, b0, a1, b1, length, newton_steps=0)
    # The nearest point lies in the plane y = 0 or x = 0: an edge of one of the two sections.
    q = np.stack([np.zeros_like(z), z], 1)
    caps = np.minimum(np.abs(z), np.abs(length - z))
    expected = np.minimum.reduce([_segment_distance_2d(q, (a0, 0.0), (a1, length)),
                                  _segment_distance_2d(q, (b0, 0.0), (b1, length)), caps])
    np.testing.assert_allclose(distance, expected, rtol=0, atol=1e-15)


def test_empty_inputs_give_empty_answers():
    closest, distance = closest_points_on_frustum(np.zeros((0, 3)), 0.1, 0.1, 0.1, 0.1, 0.3)
    assert closest.shape == (0, 3) and distance.shape == (0,)
    r, t, valid = horn_batch(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), 2)
    np.testing.assert_array_equal(r, np.broadcast_to(np.eye(3), (2, 3, 3)))
    np.testing.assert_array_equal(t, 0.0)
    assert not valid.any()


def test_frustum_rejects_parameters_of_the_wrong_length():
    with pytest.raises(ValueError):
        closest_points_on_frustum(np.zeros((4, 3)), np.ones(3), 1.0, 1.0, 1.0, 1.0)


def _kabsch(model, data, weights):
    """Weighted SVD solution (Kabsch/Umeyama without scale), the reference for horn()."""
    w = weights / weights.sum()
    mm, dm = w @ model, w @ data
    u, _, vt = np.linalg.svd(((model - mm) * w[:, None]).T @ (data - dm))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    rotation = vt.T @ d @ u.T
    return rotation, dm - rotation @ mm


def _objective(rotation, translation, model, data, weights):
    return float(weights @ np.sum((model @ rotation.T + translation - data) ** 2, axis=1))


def test_horn_recovers_an_exact_motion():
    rng = np.random.default_rng(10)
    model = rng.normal(size=(30, 3))
    rotation = Rotation.random(random_state=11).as_matrix()
    translation = rng.normal(size=3)
    r, t = horn(model, model @ rotation.T + translation, rng.uniform(0.1, 1.0, 30))
    np.testing.assert_allclose(r, rotation, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t, translation, rtol=0, atol=1e-12)


HORN_CASES = ["noise", "dominant_weight", "zero_weights", "reflection", "planar"]


@pytest.mark.parametrize("case", HORN_CASES)
def test_horn_agrees_with_weighted_svd(case):
    rng = np.random.default_rng(HORN_CASES.index(case))
    model = rng.normal(size=(40, 3))
    if case == "planar":
        model[:, 2] = 0.0
    data = model @ Rotation.random(random_state=12).as_matrix().T + rng.normal(size=3)
    data += rng.normal(scale=0.05, size=data.shape)
    weights = rng.uniform(0.0, 1.0, 40)
    if case == "dominant_weight":
        weights[5] = 1e4
    if case == "zero_weights":
        weights[::2] = 0.0
    if case == "reflection":
        data = model * [1.0, 1.0, -1.0] + rng.normal(scale=0.01, size=model.shape)  # a mirror image
    r, t = horn(model, data, weights)
    r_svd, t_svd = _kabsch(model, data, weights)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(r, r_svd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(t, t_svd, rtol=0, atol=1e-9)
    # Optimal: no nearby motion fits better.
    best = _objective(r, t, model, data, weights)
    for k in range(20):
        nudge = Rotation.from_rotvec(np.random.default_rng(k).normal(scale=1e-3, size=3)).as_matrix()
        assert _objective(nudge @ r, t + 1e-3 * np.random.default_rng(k).normal(size=3), model, data, weights) >= best


def testhorn_sums_kernel_equals_the_sparse_products_to_the_bit():
    # many groups, unsorted, weights of any size (zeros too), points far from the origin
    from voodoo_cli.tracker.geometry import horn_sums

    rng = np.random.default_rng(21)
    for trial in range(6):
        n, groups = int(rng.integers(0, 3000)), int(rng.integers(1, 14))
        group = rng.integers(0, groups, n).astype(np.intp)
        model = rng.normal(size=(n, 3)) * rng.uniform(0.01, 3.0) + rng.normal(size=3) * 5
        data = model @ Rotation.random(random_state=trial).as_matrix().T + rng.normal(0, 0.01, (n, 3))
        weights = rng.uniform(0.0, 2.0, n) ** 3
        weights[rng.random(n) < 0.1] = 0.0
        got = horn_sums(model, data, weights, group, groups)
        expected = horn_sums_reference(model, data, weights, group, groups)
        for a, b in zip(got, expected):
            assert a.shape == b.shape
            np.testing.assert_array_equal(a, b)


def test_horn_batch_rejects_groups_out_of_range():
    with pytest.raises(ValueError):
        horn_batch(np.zeros((3, 3)), np.zeros((3, 3)), np.ones(3), np.array([0, 1, 2]), 2)


def test_horn_batch_equals_horn_per_group_and_flags_degenerate_groups():
    rng = np.random.default_rng(20)
    sizes = [50, 7, 2, 20, 15, 12, 3]
    group = np.repeat(np.arange(len(sizes)), sizes)
    model = rng.normal(size=(len(group), 3))
    weights = rng.uniform(0.1, 1.0, len(group))
    weights[group == 4] = 0.0  # group 4: no weight
    collinear = np.nonzero(group == 5)[0]  # group 5: all model points on one line
    model[collinear] = np.outer(rng.normal(size=len(collinear)), [1.0, 2.0, 3.0]) + [0.5, 0.0, 1.0]
    data = np.empty_like(model)
    for g in range(len(sizes)):
        mine = group == g
        data[mine] = model[mine] @ Rotation.random(random_state=g).as_matrix().T + rng.normal(size=3)
    data[group == 3] = [1.0, 2.0, 3.0]  # group 3: the data all at one place
    order = rng.permutation(len(group))  # correspondences need not be sorted by group
    r, t, valid = horn_batch(model[order], data[order], weights[order], group[order], len(sizes) + 1)
    assert valid.tolist() == [True, True, False, False, False, False, True, False]
    for g in np.nonzero(valid)[0]:
        mine = group == g
        r_g, t_g = horn(model[mine], data[mine], weights[mine])
        np.testing.assert_allclose(r[g], r_g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(t[g], t_g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r[g], _kabsch(model[mine], data[mine], weights[mine])[0], rtol=0, atol=1e-9)
    for g in np.nonzero(~valid)[0]:
        np.testing.assert_array_equal(r[g], np.eye(3))
    for g in (2, 3, 5):  # invalid with weight: the best pure translation
        mine = group == g
        w = weights[mine] / weights[mine].sum()
        np.testing.assert_allclose(t[g], w @ data[mine] - w @ model[mine], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(t[4], 0.0)
    np.testing.assert_array_equal(t[7], 0.0)  # a group without correspondences


def test_closest_points_on_lines_are_feet_of_perpendiculars():
    rng = np.random.default_rng(30)
    points, origins = rng.normal(size=(100, 3)), rng.normal(size=(100, 3))
    directions = rng.normal(size=(100, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    foot = closest_points_on_lines(points, origins, directions)
    np.testing.assert_allclose(np.einsum("ij,ij->i", points - foot, directions), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(foot - origins, directions), 0.0, atol=1e-12)
    # Brute force along each line: no sampled line point is nearer.
    t = np.linspace(-10, 10, 20001)
    samples = origins[:, None, :] + t[None, :, None] * directions[:, None, :]
    brute = np.linalg.norm(samples - points[:, None, :], axis=2).min(1)
    assert (np.linalg.norm(points - foot, axis=1) - brute).max() < 1e-12


def test_segment_plane_finds_a_known_plane_and_gives_it_every_time():
    """RANSAC with one seeded generator: the noisy plane z = 0.5 among outliers, found to the
    millimetre, the same plane and inliers on every call (Open3D's threaded RANSAC was not)."""
    from voodoo_cli.tracker.geometry import segment_plane

    rng = np.random.default_rng(3)
    plane = np.c_[rng.uniform(-2, 2, (5000, 2)), 0.5 + rng.normal(0, 0.003, 5000)]
    clutter = rng.uniform(-2, 2, (2000, 3))
    points = np.concatenate([plane, clutter])
    model, inliers = segment_plane(points, 0.01, 200)
    normal, d = model[:3] * np.sign(model[2]), model[3] * np.sign(model[2])
    assert abs(normal[2]) > 0.999 and abs(-d - 0.5) < 0.003
    assert np.isin(np.arange(5000), inliers).mean() > 0.99
    assert (inliers >= 5000).sum() < 0.05 * 2000  # few of the clutter points lie that near it
    again_model, again_inliers = segment_plane(points, 0.01, 200)
    np.testing.assert_array_equal(again_model, model)
    np.testing.assert_array_equal(again_inliers, inliers)

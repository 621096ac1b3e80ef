"""The body model and its elastic bands: structure, rest posture, scale, changes between frames."""

import dataclasses

import numpy as np
import pytest
import yaml

from voodoo_cli.config import load_config, to_dict
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import Transform
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.tracker.config import BodyModelConfig, JointConfig, LimbConfig
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS
from voodoo_cli.tracker.model import (BodyModel, Limb, band_points, make_joint, rotation_from_vector,
                                      rotation_vectors, rotations_from_vectors)

LIMBS = ("torso head l_upper_arm l_lower_arm r_upper_arm r_lower_arm l_upper_leg l_lower_leg "
         "r_upper_leg r_lower_leg").split()


@pytest.fixture
def model():
    return BodyModel.from_config(BodyModelConfig())


def test_ten_limbs_carry_every_contract_joint_and_feature_point(model):
    assert model.names == tuple(LIMBS)
    for name in (*JOINT_NAMES, FACE_POINT, *HAND_POINTS.values()):
        assert name in model.point_locations, name
    assert {j.name for j in model.joints} == {"vc7", "l_shoulder", "r_shoulder", "l_elbow",
                                               "r_elbow", "l_hip", "r_hip", "l_knee", "r_knee"}


def test_rest_posture_closes_every_band_and_stands_on_the_floor(model):
    rot, trans = model.standing_poses((1.0, 2.0), 0.7)
    assert np.max(Bands.of(model).gaps(rot, trans)) < 1e-12
    corners = model.box_corners_world(rot, trans, 0.0)
    assert corners[..., 2].min() == pytest.approx(0.0, abs=1e-12)
    assert model.height() == pytest.approx(1.72, abs=0.01)
    np.testing.assert_allclose(rot @ np.transpose(rot, (0, 2, 1)), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-12)
    # facing (cos yaw, sin yaw): the face point is in front of the head's axis
    face = rot[1] @ model.limbs[1].points[FACE_POINT] + trans[1]
    forward = (face - trans[1])[:2]
    assert np.dot(forward, [np.cos(0.7), np.sin(0.7)]) > 0.08


def test_joint_types_place_bands_as_in_fig_2():
    centre = np.array([0.0, 0.0, 0.1])
    universal = band_points(JointConfig("j", "a", "b", "universal"), centre, 1.0)
    np.testing.assert_allclose(universal, [centre])
    hinge = band_points(JointConfig("j", "a", "b", "hinge", (0.0, 2.0, 0.0), (0.05, 0.0), 3), centre, 2.0)
    np.testing.assert_allclose(hinge, [[0, -0.1, 0.1], [0, 0, 0.1], [0, 0.1, 0.1]], atol=1e-12)
    elliptic = band_points(JointConfig("j", "a", "b", "elliptic", (0.0, 0.0, 1.0), (0.06, 0.03), 8),
                           centre, 1.0)
    d = elliptic - centre
    assert len(d) == 8
    np.testing.assert_allclose(d[:, 2], 0.0, atol=1e-12)  # in the plane normal to the axis
    np.testing.assert_allclose((d[:, 0] / 0.06) ** 2 + (d[:, 1] / 0.03) ** 2, 1.0, atol=1e-12)


def test_global_scale_scales_everything_and_keeps_bands_closed(model):
    big = model.scaled(1.2)
    assert big.height() == pytest.approx(1.2 * model.height(), rel=1e-9)
    np.testing.assert_allclose(big.length, 1.2 * model.length)
    rot, trans = big.standing_poses((0.0, 0.0), 0.0)
    assert np.max(Bands.of(big).gaps(rot, trans)) < 1e-12
    assert big.scaled(1.0).height() == pytest.approx(model.height(), rel=1e-9)
    same = BodyModel.from_config(dataclasses.replace(BodyModelConfig(), scale=1.2))
    np.testing.assert_allclose(same.a0, big.a0)


def test_resized_limb_stretches_its_points_and_keeps_its_children_attached(model):
    longer = model.with_limb_size("l_upper_arm", (0.06, 0.06), (0.05, 0.05), 0.36)
    i = longer.index["l_upper_arm"]
    assert longer.length[i] == 0.36 and longer.a0[i] == 0.06
    np.testing.assert_allclose(longer.limbs[i].points["l_elbow"], [0, 0, 0.36])
    rot, trans = longer.standing_poses((0.0, 0.0), 0.0)
    assert np.max(Bands.of(longer).gaps(rot, trans)) < 1e-12
    elbow = rot[i] @ [0, 0, 0.36] + trans[i]
    lower = longer.index["l_lower_arm"]
    np.testing.assert_allclose(trans[lower], elbow, atol=1e-12)


def test_limbs_can_be_added_and_removed(model):
    parent = model.limbs[model.index["l_lower_arm"]]
    box = Limb("held_box", "l_lower_arm", (0.1, 0.1), (0.1, 0.1), 0.2,
               Transform(np.eye(3), np.array([0.0, 0.0, 0.36])), {"box_centre": np.array([0, 0, 0.1])})
    grip = make_joint(JointConfig("l_metacarpal_phalanx_3", "l_lower_arm", "held_box", "universal"),
                      parent, dataclasses.replace(box, points={**box.points,
                                                               "l_metacarpal_phalanx_3": np.array([0, 0, -0.02])}))
    with_box = model.with_limb(dataclasses.replace(
        box, points={**box.points, "l_metacarpal_phalanx_3": np.array([0, 0, -0.02])}), grip)
    assert with_box.names[-1] == "held_box" and len(with_box.joints) == len(model.joints) + 1
    assert with_box.adjacent[with_box.index["held_box"], with_box.index["l_lower_arm"]]
    without = model.without_limb("l_upper_arm")
    assert "l_upper_arm" not in without.names and "l_lower_arm" not in without.names
    assert {j.name for j in without.joints}.isdisjoint({"l_shoulder", "l_elbow"})
    assert "l_wrist" not in without.point_locations
    with pytest.raises(VoodooError, match="no limb"):
        model.without_limb("tail")
    with pytest.raises(VoodooError, match="already"):
        model.with_limb(model.limbs[1])


def test_surface_samples_lie_on_the_side_and_cover_the_end_caps(model):
    local, limb = model.surface_samples(0.05)
    s = local[:, 2] / model.length[limb]
    a = model.a0[limb] + s * (model.a1[limb] - model.a0[limb])
    b = model.b0[limb] + s * (model.b1[limb] - model.b0[limb])
    ellipse = (local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2
    on_cap = (s == 0.0) | (s == 1.0)
    np.testing.assert_allclose(ellipse[~on_cap], 1.0, atol=1e-12)  # side: on the ellipse
    assert np.all(ellipse[on_cap] <= 1.0 + 1e-12)  # caps: inside the end ellipses
    assert set(np.unique(limb)) == set(range(10)) and np.all(np.diff(limb) >= 0)
    # every point of the head's top cap is within one spacing of a sample (brute force)
    h = model.index["head"]
    rng = np.random.default_rng(0)
    r, t = np.sqrt(rng.random(2000)), rng.uniform(0, 2 * np.pi, 2000)
    cap = np.stack([r * model.a1[h] * np.cos(t), r * model.b1[h] * np.sin(t),
                    np.full(2000, model.length[h])], axis=1)
    mine = local[limb == h]
    nearest = np.min(np.linalg.norm(cap[:, None] - mine[None], axis=2), axis=1)
    assert nearest.max() < 0.05


def test_limb_surface_mesh_is_closed_and_on_the_frustum(model):
    vertices, triangles = model.limb_surface("torso", n_around=12, n_rings=3)
    assert vertices.shape == (3 * 12 + 2, 3) and triangles.max() == len(vertices) - 1
    # a closed triangle mesh: every edge is shared by exactly two triangles
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    ring = vertices[:-2]
    s = ring[:, 2] / model.length[0]
    a = model.a0[0] + s * (model.a1[0] - model.a0[0])
    b = model.b0[0] + s * (model.b1[0] - model.b0[0])
    np.testing.assert_allclose((ring[:, 0] / a) ** 2 + (ring[:, 1] / b) ** 2, 1.0, atol=1e-12)


def test_rotation_vector_is_rodrigues():
    r = rotation_from_vector((0.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rotation_from_vector((np.pi, 0, 0)), np.diag([1, -1, -1]), atol=1e-12)


@pytest.mark.parametrize("change, message", [
    (lambda c: c.joints.append(JointConfig("l_elbow", "l_upper_arm", "l_lower_arm", "ball")), "type"),
    (lambda c: c.joints.append(JointConfig("l_knee", "torso", "l_lower_leg")), "not the parent"),
    (lambda c: c.joints.append(JointConfig("l_wrist", "torso", "tail")), "not in the model"),
    (lambda c: c.limbs.insert(1, LimbConfig("hand", "forearm")), "parent"),
    (lambda c: c.limbs.__setitem__(0, LimbConfig("torso", None, length=0.0)), "positive"),
])
def test_bad_model_settings_are_one_clear_error(change, message):
    config = BodyModelConfig()
    change(config)
    with pytest.raises(VoodooError, match=message):
        BodyModel.from_config(config)


def test_rotation_vectors_round_trip():
    v = np.random.default_rng(4).uniform(-1.5, 1.5, (20, 3))
    r = rotations_from_vectors(v)
    np.testing.assert_allclose(r[3], rotation_from_vector(v[3]), atol=1e-12)
    np.testing.assert_allclose(rotation_vectors(r), v, atol=1e-9)
    np.testing.assert_allclose(rotation_vectors(np.eye(3)[None]), [[0.0, 0.0, 0.0]])


def test_a_yaml_file_can_change_the_scale_and_give_a_limb_more(tmp_path):
    model = to_dict(BodyModelConfig())
    model["scale"] = 1.1
    model["limbs"].append({"name": "held_box", "parent": "r_lower_arm", "bottom": [0.1, 0.1],
                           "top": [0.1, 0.1], "length": 0.2, "offset": [0.0, 0.0, 0.36],
                           "points": {"box_handle": [0.0, 0.0, 0.0]}})
    model["joints"].append({"name": "box_handle", "parent": "r_lower_arm", "child": "held_box"})
    path = tmp_path / "box.yaml"
    path.write_text(yaml.safe_dump({"model": model}))
    body = BodyModel.from_config(load_config(path).model)
    assert body.names[-1] == "held_box" and len(body.names) == 11
    assert body.scale == 1.1 and body.length[-1] == pytest.approx(0.22)
    assert body.joints[-1].type == "universal" and body.joints[-1].stiffness == JointConfig("", "", "").stiffness
    rot, trans = body.standing_poses((0.0, 0.0), 0.0)
    assert np.max(Bands.of(body).gaps(rot, trans)) < 1e-12


def test_changes_built_at_once_equal_the_calls_one_after_another():
    """with_changes (the body-size estimate's resize) gives the model that with_limb_size and
    with_child_offset give one after another, to the bit: sizes, placements, points, bands."""
    model = BodyModel.from_config(BodyModelConfig()).scaled(1.07)
    sizes = {"torso": ((0.15, 0.1), (0.17, 0.11), 0.55), "l_upper_arm": ((0.05, 0.05), (0.04, 0.04), 0.33),
             "l_lower_arm": ((0.04, 0.04), (0.03, 0.03), 0.41), "head": ((0.08, 0.09), (0.08, 0.09), 0.27)}
    offsets = {"l_upper_arm": np.array([0.01, 0.2, 0.5]), "r_upper_leg": np.array([0.0, -0.1, 0.01])}
    across = {"r_upper_arm": -0.21}
    chained = model
    for name, (bottom, top, length) in sizes.items():
        chained = chained.with_limb_size(name, bottom, top, length)
    for child, offset in offsets.items():
        chained = chained.with_child_offset(child, offset)
    for child, y in across.items():
        now = chained.placement_translation[chained.index[child]]
        chained = chained.with_child_offset(child, np.array([now[0], y, now[2]]))
    once = model.with_changes(sizes=sizes, offsets=offsets, across=across)
    for attr in ("a0", "b0", "a1", "b1", "length", "placement_rotation", "placement_translation"):
        np.testing.assert_array_equal(getattr(once, attr), getattr(chained, attr))
    assert once.point_locations.keys() == chained.point_locations.keys()
    for name, where in once.point_locations.items():
        for (i, p), (k, q) in zip(where, chained.point_locations[name]):
            assert i == k
            np.testing.assert_array_equal(p, q)
    for a, b in zip(once.joints, chained.joints):
        np.testing.assert_array_equal(a.parent_points, b.parent_points)
        np.testing.assert_array_equal(a.child_points, b.child_points)
    assert not np.array_equal(once.length, model.length)


def test_rested_puts_the_masked_limbs_at_rest_on_their_parents_and_leaves_the_rest(model):
    """From scattered poses: the left arm's limbs put at rest hang from the torso as the rest
    posture has them (relative to the torso); every other limb keeps its pose; the root, even
    masked, never moves; the input arrays are not changed."""
    rng = np.random.default_rng(0)
    n = len(model.names)
    rot = np.stack([rotation_from_vector(rng.normal(size=3)) for _ in range(n)])
    trans = rng.normal(size=(n, 3))
    before = rot.copy(), trans.copy()
    arm = np.isin(model.names, ["torso", "l_upper_arm", "l_lower_arm"])
    r, t = model.rested(rot, trans, arm)
    rest_r, rest_t = model.rest_poses(Transform(rot[0], trans[0]))
    np.testing.assert_allclose(r[arm], rest_r[arm], atol=1e-12)
    np.testing.assert_allclose(t[arm], rest_t[arm], atol=1e-12)
    np.testing.assert_array_equal(r[~arm], rot[~arm])
    np.testing.assert_array_equal(t[~arm], trans[~arm])
    np.testing.assert_array_equal(rot, before[0])
    np.testing.assert_array_equal(trans, before[1])

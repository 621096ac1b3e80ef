"""Body surface, room textures and sensor head geometry."""

import numpy as np
import pytest

from voodoo_cli.motion.motion import forward_kinematics, rot_y, rot_z
from voodoo_cli.motion.subjects import make_subjects
from voodoo_cli.skeleton import BONES, JOINT_INDEX
from voodoo_cli.synth.body import HAIR, PARTS, SKIN, build_body, segment_frames
from voodoo_cli.synth.cameras import sensor_head
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.room import build_room
from voodoo_cli.synth.surface import albedo, merge, value_noise

SUBJECTS = make_subjects(10, seed=0)


def pose(subject, yaw=0.0):
    orient = np.repeat(rot_z(yaw)[None], 16, axis=0)
    joints = forward_kinematics(np.zeros((1, 3)), orient[None], subject.bone_lengths())[0]
    joints[:, 2] += subject.ankle_height_m - joints[JOINT_INDEX["l_ankle"], 2]
    return joints, orient


def part_vertices(template, mesh, name):
    return mesh.vertices[template.part == [p.name for p in PARTS].index(name)]


def test_every_bone_is_inside_the_body_surface():
    subject = SUBJECTS[7]
    template = build_body(subject)
    joints, orient = pose(subject)
    mesh = template.pose(joints, orient)
    for parent, child in BONES:
        a, b = joints[JOINT_INDEX[parent]], joints[JOINT_INDEX[child]]
        for f in (0.0, 0.5, 1.0):
            p = a + f * (b - a)
            # The nearest surface point is no further than the thickest part there.
            d = np.linalg.norm(mesh.vertices - p, axis=1).min()
            assert d < 0.2, (parent, child, f, d)


def test_normals_point_outwards():
    subject = SUBJECTS[2]
    template = build_body(subject)
    mesh = template.pose(*pose(subject, yaw=0.7))
    for k, part in enumerate(PARTS):
        sel = template.part == k
        centre = mesh.vertices[sel].mean(axis=0)
        outward = np.sum((mesh.vertices[sel] - centre) * mesh.normals[sel], axis=1)
        assert np.mean(outward > 0) > 0.9, part.name
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)


def test_torso_is_wider_than_deep_and_waisted_not_a_cylinder():
    subject = SUBJECTS[0]
    template = build_body(subject)
    joints, orient = pose(subject)
    torso = part_vertices(template, template.pose(joints, orient), "torso")
    root, vc7 = joints[JOINT_INDEX["humanoid_root"]], joints[JOINT_INDEX["vc7"]]

    def half_sizes(fraction):
        z = root[2] + fraction * (vc7[2] - root[2])
        ring = torso[np.abs(torso[:, 2] - z) < 0.03]
        return np.ptp(ring[:, 0]) / 2, np.ptp(ring[:, 1]) / 2

    waist, chest = half_sizes(0.3), half_sizes(0.68)
    assert chest[1] > 1.4 * chest[0]  # wider than deep
    assert waist[1] < 0.92 * chest[1]  # a waist


def test_posed_limbs_follow_their_bones_and_keep_the_twist():
    subject = SUBJECTS[5]
    template = build_body(subject)
    joints, orient = pose(subject)
    # Raise the left arm forward by 90 degrees: the upper arm and forearm now point along +x.
    raised = orient.copy()
    for joint in ("l_shoulder", "l_elbow", "l_wrist"):
        raised[JOINT_INDEX[joint]] = rot_y(-np.pi / 2)  # segment -z onto world +x
    moved = joints.copy()
    sh = joints[JOINT_INDEX["l_shoulder"]]
    moved[JOINT_INDEX["l_elbow"]] = sh + [subject.bone_lengths()["l_elbow"], 0, 0]
    moved[JOINT_INDEX["l_wrist"]] = moved[JOINT_INDEX["l_elbow"]] + [subject.bone_lengths()["l_wrist"], 0, 0]
    rot, origin, length = segment_frames(template, moved, raised)
    k = [p.name for p in PARTS].index("l_upper_arm")
    np.testing.assert_allclose(rot[k][:, 2], [-1.0, 0.0, 0.0], atol=1e-9)  # limb along -z
    np.testing.assert_allclose(length[k], subject.bone_lengths()["l_elbow"])
    arm = part_vertices(template, template.pose(moved, raised), "l_forearm")
    assert arm[:, 0].min() > sh[0] + 0.5 * subject.bone_lengths()["l_elbow"]


def test_head_has_hair_at_the_back_and_skin_in_front():
    subject = SUBJECTS[1]
    template = build_body(subject)
    joints, orient = pose(subject)  # facing +x
    mesh = template.pose(joints, orient)
    head = [p.name for p in PARTS].index("head")
    tri = template.triangles[np.isin(template.triangles[:, 0], np.nonzero(template.part == head)[0])]
    mats = template.material[np.isin(template.triangles[:, 0], np.nonzero(template.part == head)[0])]
    centres = mesh.vertices[tri].mean(axis=1)
    head_centre = centres.mean(axis=0)
    back = centres[:, 0] < head_centre[0] - 0.05
    front_low = (centres[:, 0] > head_centre[0] + 0.05) & (centres[:, 2] < head_centre[2])
    assert np.mean(mats[back] == HAIR) > 0.8
    assert np.mean(mats[front_low] == SKIN) > 0.95


def test_clothing_texture_moves_with_the_body():
    subject = SUBJECTS[3]
    template = build_body(subject)
    a = template.pose(*pose(subject, yaw=0.0))
    b = template.pose(*pose(subject, yaw=1.2))
    np.testing.assert_array_equal(a.texcoords, b.texcoords)
    assert not np.allclose(a.vertices, b.vertices)


def test_value_noise_is_smooth_and_within_unit_range():
    uv = np.random.default_rng(0).uniform(-50, 50, (5000, 2))
    n = value_noise(uv, 3)
    assert n.min() >= 0.0 and n.max() <= 1.0
    step = np.abs(value_noise(uv + 1e-3, 3) - n)
    assert step.max() < 0.01
    assert not np.allclose(value_noise(uv, 4), n)


def test_room_textures_vary_and_are_in_range():
    room = build_room(0)
    assert set(np.unique(room.label)) == {0}
    colours = albedo(room.materials, room.material[:2].repeat(500), np.random.default_rng(1).uniform(0, 5, (1000, 2)))
    assert colours.min() >= 0.0 and colours.max() <= 1.0
    assert colours[:500].std(axis=0).max() > 0.01  # textured, not flat
    merged = merge([room, room])
    assert len(merged.materials) == 2 * len(room.materials)
    np.testing.assert_array_equal(merged.material[len(room.material):], room.material + len(room.materials))
    assert merged.triangles.max() == 2 * len(room.vertices) - 1


def test_sensor_head_geometry():
    cfg = SynthConfig()
    head = sensor_head(cfg.head, cfg.tof, cfg.stereo)
    left, right, tof = head.left.world_from_camera, head.right.world_from_camera, head.tof.world_from_camera
    assert left.translation[2] == pytest.approx(1.4)
    # The optical axis looks forward and 10 degrees down.
    axis = left.rotation[:, 2]
    assert axis[0] > 0.98 and axis[2] == pytest.approx(-np.sin(np.radians(10.0)))
    # The right camera sits one baseline along the left camera's x axis.
    np.testing.assert_allclose(left.inverse().apply(right.translation), [0.09, 0.0, 0.0], atol=1e-12)
    assert head.right.model.p[0, 3] == pytest.approx(-head.right.model.p[0, 0] * 0.09)
    assert head.right.model.baseline == pytest.approx(0.09)
    assert head.tof.model.width == 160 and head.tof.model.height == 124
    fov_y = 2 * np.degrees(np.arctan(62.0 / head.tof.model.k[1, 1]))
    assert 36.0 < fov_y < 40.0
    assert np.linalg.norm(tof.translation - left.translation) < 0.1
    # Rays through pixel centres project back onto those pixels.
    origin, dirs = head.tof.rays()
    pts = origin + 3.0 * dirs[::17, ::23].reshape(-1, 3)
    uv, z = head.tof.project(pts)
    v, u = np.mgrid[0:124:17, 0:160:23]
    np.testing.assert_allclose(uv, np.stack([u.ravel(), v.ravel()], 1), atol=1e-4)  # float32 rays
    np.testing.assert_allclose(z, 3.0, atol=1e-5)

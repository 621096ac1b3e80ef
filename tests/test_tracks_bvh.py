"""BVH export: the file parses, and its own forward kinematics reproduces the tracked joints."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from tracks_postures import LIMB_JOINTS, SHAPES, make_postures
from voodoo_cli.errors import VoodooError
from voodoo_cli.paths import shared_data_dir
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES, JOINT_PARENT
from voodoo_cli.tracks.bvh import limb_joints_of, export_bvh
from voodoo_cli.tracks.reader import read_track
from voodoo_cli.tracks.writer import TrackWriter

TO_BVH = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # BVH (x, y, z) = world (y, z, x)


# --- a small BVH reader and forward kinematics, written from the format, not from the exporter --


def parse_bvh(text: str):
    """(joints [(name, parent, offset, channels)], frames, frame_time, motion (F, C))."""
    tokens = text.split()
    assert tokens[0] == "HIERARCHY"
    joints, stack, i = [], [], 1
    last = None
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            last = [tokens[i + 1], stack[-1] if stack else None, None, []]
            joints.append(last)
            i += 2
        elif t == "End":
            assert tokens[i + 1] == "Site" and tokens[i + 2] == "{" and tokens[i + 3] == "OFFSET"
            assert tokens[i + 7] == "}"
            i += 8
        elif t == "{":
            stack.append(last[0])
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            last[2] = np.array([float(v) for v in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            last[3] = tokens[i + 2:i + 2 + n]
            i += 2 + n
        else:
            raise AssertionError(f"unexpected token {t}")
    assert stack == []
    m = re.search(r"MOTION\s+Frames:\s*(\d+)\s+Frame Time:\s*([0-9.eE+-]+)\s*\n(.*)", text, re.S)
    frames, frame_time = int(m.group(1)), float(m.group(2))
    motion = np.array([[float(v) for v in line.split()] for line in m.group(3).strip().splitlines()])
    return joints, frames, frame_time, motion


def _axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    rows = {
        "X": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
        "Y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
        "Z": [[c, -s, zero], [s, c, zero], [zero, zero, one]],
    }[axis]
    return np.moveaxis(np.array(rows), [0, 1], [-2, -1])


def forward_kinematics(joints, motion):
    """{name: (F, 3) global position}, {name: (F, 3, 3) global rotation}: channels in the order
    listed, position channels replacing the offset, rotations multiplied in channel order."""
    positions, rotations, col = {}, {}, 0
    for name, parent, offset, channels in joints:
        f = motion.shape[0]
        t = np.broadcast_to(offset, (f, 3)).copy()
        r = np.broadcast_to(np.eye(3), (f, 3, 3)).copy()
        for ch in channels:
            values = motion[:, col]
            col += 1
            if ch.endswith("position"):
                t[:, "XYZ".index(ch[0])] = values
            else:
                r = r @ _axis_rotation(ch[0], values)
        if parent is None:
            positions[name], rotations[name] = t, r
        else:
            rp = rotations[parent]
            positions[name] = positions[parent] + np.einsum("fij,fj->fi", rp, t)
            rotations[name] = rp @ r
    assert col == motion.shape[1]
    return positions, rotations


# --- tests ------------------------------------------------------------------------------------


def _export(tmp_path: Path, postures, source="tracks.mcap", limb_joints=LIMB_JOINTS):
    with TrackWriter(tmp_path, SHAPES) as writer:
        for posture in postures:
            writer.write(posture)
    export_bvh(tmp_path / source, tmp_path / "out.bvh", limb_joints)
    return parse_bvh((tmp_path / "out.bvh").read_text())


@pytest.mark.parametrize("source", ["tracks.mcap", "tracks.csv"])
def test_bvh_forward_kinematics_reproduces_the_tracked_joints(tmp_path, source):
    lost = {4: ("l_lower_arm", "l_wrist"), 5: ("l_wrist", "r_knee"), 0: ("skull_vertex",)}
    postures = make_postures(n=40, period=0.05, lost=lost)
    joints, frames, frame_time, motion = _export(tmp_path, postures, source)
    assert frames == len(postures) == motion.shape[0]
    assert frame_time == pytest.approx(0.05, abs=1e-6)
    assert [j[0] for j in joints][0] == "humanoid_root"
    assert sorted(j[0] for j in joints) == sorted(JOINT_NAMES)
    assert {j[0]: j[1] for j in joints} == JOINT_PARENT
    assert all(j[3] == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"] for j in joints)
    positions, _ = forward_kinematics(joints, motion)
    track = read_track(tmp_path / "tracks.mcap")
    worst = 0.0
    for name in JOINT_NAMES:
        truth = track.joints[:, JOINT_INDEX[name]] @ TO_BVH.T
        ok = np.all(np.isfinite(truth), axis=1)
        worst = max(worst, float(np.max(np.linalg.norm(positions[name][ok] - truth[ok], axis=1))))
    assert worst < 1e-3
    assert np.all(np.isfinite(motion))


def test_an_independent_bvh_reader_gives_the_joints_and_angles_in_range(tmp_path):
    """The ``bvh`` package from PyPI parses the file; its values through the forward kinematics
    give the tracked joints, and every angle lies in (-180, 180]."""
    bvh = pytest.importorskip("bvh")
    postures = make_postures(n=60, period=0.25)  # the torso turns 250 degrees about z
    _export(tmp_path, postures)
    mocap = bvh.Bvh((tmp_path / "out.bvh").read_text())
    names = mocap.get_joints_names()
    assert sorted(names) == sorted(JOINT_NAMES) and mocap.nframes == len(postures)
    assert mocap.frame_time == pytest.approx(0.25, abs=1e-6)
    joints = []
    for name in names:
        parent = mocap.joint_parent(name)
        joints.append((name, None if parent is None else parent.name, np.array(mocap.joint_offset(name)),
                       mocap.joint_channels(name)))
    motion = np.hstack([np.array(mocap.frames_joint_channels(name, mocap.joint_channels(name)), dtype=float)
                        for name in names])
    rotations = np.hstack([np.array(mocap.frames_joint_channels(n, ["Zrotation", "Xrotation", "Yrotation"]), dtype=float)
                           for n in names])
    assert rotations.min() > -180.0 and rotations.max() <= 180.0
    positions, _ = forward_kinematics(joints, motion)
    track = read_track(tmp_path / "tracks.mcap")
    for name in JOINT_NAMES:
        truth = track.joints[:, JOINT_INDEX[name]] @ TO_BVH.T
        assert np.max(np.linalg.norm(positions[name] - truth, axis=1)) < 1e-3


def test_the_projects_bvh_reader_gives_the_world_joints_back(tmp_path):
    from voodoo_cli.motion.bvh import read_bvh, to_world

    postures = make_postures(n=15, period=0.05, lost={2: ("r_elbow",)})
    _export(tmp_path, postures)
    clip = read_bvh(tmp_path / "out.bvh")
    assert clip.frame_time == pytest.approx(0.05, abs=1e-6)
    positions, rotations, _ = clip.forward_kinematics()
    world, _ = to_world(positions, rotations, 1.0)
    track = read_track(tmp_path / "tracks.mcap")
    order = [clip.index(name) for name in JOINT_NAMES]
    ok = np.isfinite(track.joints)
    assert np.max(np.abs(world[:, order][ok] - track.joints[ok])) < 1e-3
    assert not ok.all()  # the lost elbow was really left out of the comparison


def test_bones_turn_with_their_limbs(tmp_path):
    """Without noise the bones are rigid in their limbs: the rest offset turned by the parent's
    rotation points at the child (the bones look right in Blender). vc7 turns with the torso, so
    its third bone, up the head to skullbase, is the one that cannot follow its own limb."""
    postures = make_postures(n=20, period=0.05, noise=0.0)
    joints, _, _, motion = _export(tmp_path, postures)
    positions, rotations = forward_kinematics(joints, motion)
    offsets = {name: offset for name, _, offset, _ in joints}
    for name, parent, offset, _ in joints:
        if parent is None:
            continue
        rest_turned = np.einsum("fij,j->fi", rotations[parent], offset)
        actual = positions[name] - positions[parent]
        if name == "skullbase":
            assert np.max(np.linalg.norm(rest_turned - actual, axis=1)) > 1e-3
        else:
            np.testing.assert_allclose(rest_turned, actual, atol=1e-9)
    assert np.linalg.norm(offsets["l_elbow"]) == pytest.approx(0.30, abs=1e-6)
    # Y is up: the head is above the root in every frame
    assert np.all(positions["skull_vertex"][:, 1] > positions["humanoid_root"][:, 1])


def test_bvh_from_csv_turns_joints_with_their_bones(tmp_path):
    """Without limb poses (a tracks.csv) a joint of several bones turns by their rigid fit: on
    a rigid skeleton every bone then points right, twist included (the torso yaws by ~90 degrees);
    a joint of one bone turns it by the shortest arc. vc7's bones lie on two limbs (head and
    torso), so its fit is a compromise: close, not exact."""
    postures = make_postures(n=100, period=0.05, noise=0.0)
    joints, _, _, motion = _export(tmp_path, postures, "tracks.csv")
    positions, rotations = forward_kinematics(joints, motion)
    for name, parent, offset, _ in joints:
        if parent is None:
            continue
        turned = np.einsum("fij,j->fi", rotations[parent], offset)
        miss = np.linalg.norm(turned - (positions[name] - positions[parent]), axis=1)
        assert np.max(miss) < (0.03 if parent == "vc7" else 1e-6), name


def test_single_frame_and_empty_tracks(tmp_path):
    joints, frames, frame_time, motion = _export(tmp_path, make_postures(n=1))
    assert frames == 1 and motion.shape == (1, 16 * 6) and frame_time > 0
    empty = tmp_path / "empty"
    with TrackWriter(empty, SHAPES):
        pass
    with pytest.raises(VoodooError):
        export_bvh(empty / "tracks.mcap", empty / "out.bvh")
    assert not (empty / "out.bvh").exists()


def test_limb_joints_of_follow_the_body_model():
    mapping = limb_joints_of()
    assert mapping["l_upper_arm"] == ["l_shoulder", "l_elbow"]
    assert "skullbase" in mapping["head"]
    assert set(JOINT_NAMES) <= {j for joints in mapping.values() for j in joints}


def test_the_tests_forward_kinematics_agrees_with_real_motion_capture():
    """The reader and FK above are right about the six-channel convention: on Bandai-Namco
    walks the feet stay on the floor and the head above the hips in every frame (with the
    rotations multiplied in the reverse order the feet would swing up to a metre high)."""
    data = shared_data_dir()
    if data is None:
        pytest.skip("shared data (../shared/data) is not available")
    files = sorted((data / "mocap" / "bandai-namco-1").glob("*walk*normal*.bvh"))
    if not files:
        pytest.skip("no Bandai-Namco walk in the shared data")
    joints, frames, frame_time, motion = parse_bvh(files[0].read_text())
    assert frames == motion.shape[0] and frame_time == pytest.approx(1 / 30, abs=1e-4)
    positions, _ = forward_kinematics(joints, motion)  # centimetres, Y up
    feet = np.stack([positions[name][:, 1] for name, *_ in joints if "Foot" in name or "Toes" in name], axis=1)
    lowest = feet.min(axis=1)
    assert np.all((lowest > 0.0) & (lowest < 15.0))
    assert np.all(positions["Head"][:, 1] - positions["Hips"][:, 1] > 30.0)

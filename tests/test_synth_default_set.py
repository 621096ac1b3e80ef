"""The default set stays what it was: its plans and images as at commit f5f444f.

The reference values below were computed by running ``_fingerprint`` on the code of commit
f5f444f (before the wide set existed), not on the code under test: the metadata record of each
sequence (movement, subject, distance, yaw, motion source, ...), a hash of the placed motion's
joints, of the room's vertices and of the first ToF camera's pose, the ToF intrinsics, and
hashes of the depth, left and right images of the frame 1.5 s into the sequence.
"""

import hashlib

import numpy as np
import pytest

from voodoo_cli.motion.movements import default_mocap_dir
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import dataset_jobs, prepare_sequence, synthetic_frames

_META = {"duration_s": "12", "tof_rate_hz": "20", "stereo_rate_hz": "20", "generator": "voodoo synth"}

REFERENCE = {
    ("point", 0, 0): dict(
        meta={"movement": "point", "subject": "subject00", "subject_index": "0", "seed": "0", "height_m": "1.550",
              "build": "1.050", "skin_rgb": "0.859,0.664,0.538", "distance_m": "2.543", "yaw_deg": "184.1",
              "motion_source": "procedural"},
        joints="0265957e0c728b76", room="fa53d1a1c041cae2", depth="3f5f9c0052f03ebe",
        left="2dfd14197b6e0bf1", right="57323886604481d0"),
    ("walk", 2, 2): dict(
        meta={"movement": "walk", "subject": "subject02", "subject_index": "2", "seed": "2", "height_m": "1.639",
              "build": "0.950", "skin_rgb": "0.807,0.607,0.473", "distance_m": "2.941", "yaw_deg": "175.3",
              "motion_source": "procedural"},
        joints="67b248a5ceebe2fc", room="ba10fd914ac7fe44", depth="ce4e11d0983b4316",
        left="b98bc4ee0d8e9b37", right="44c35eec0bbe9b76"),
    ("sit_down", 4, 4): dict(
        meta={"movement": "sit_down", "subject": "subject04", "subject_index": "4", "seed": "4",
              "height_m": "1.728", "build": "1.000", "skin_rgb": "0.930,0.780,0.680", "distance_m": "2.915",
              "yaw_deg": "194.2", "motion_source": "procedural"},
        joints="96653ccb825c7370", room="cb973e8d147193ff", depth="e71997e9fe977a9f",
        left="3cf5967708321fc3", right="c7afea70c8901031"),
    ("turn", 6, 6): dict(
        meta={"movement": "turn", "subject": "subject06", "subject_index": "6", "seed": "6", "height_m": "1.817",
              "build": "1.300", "skin_rgb": "0.444,0.292,0.194", "distance_m": "3.019", "yaw_deg": "167.6",
              "motion_source": "procedural"},
        joints="f5d4660d5bf07fcb", room="c5acba69f2c59ca5", depth="5223780658058fb1",
        left="1ca02b74b83589e2", right="2d84f6be404469cc"),
    ("bow", 1, 1): dict(
        meta={"movement": "bow", "subject": "subject01", "subject_index": "1", "seed": "1", "height_m": "1.594",
              "build": "1.150", "skin_rgb": "0.360,0.230,0.150", "distance_m": "2.811", "yaw_deg": "190.0",
              "motion_source": "mocap"},
        joints="0da5b53060125d9b", room="297c017ef146c8c3", depth="70f1fc8c2e1d45bc",
        left="325f8314f0eef2dd", right="50b9bfc7ae79cde1"),
}
#: The same for every sequence: the ToF intrinsics and the camera pose hash.
TOF_K = [[181.81383, 0.0, 79.5], [0.0, 181.81383, 61.5], [0.0, 0.0, 1.0]]
TOF_POSE = "203562fc8adf3723"
#: Key order of the record (the bytes of a session depend on it).
META_KEYS = ["movement", "subject", "subject_index", "seed", "height_m", "build", "skin_rgb", "duration_s",
             "tof_rate_hz", "stereo_rate_hz", "distance_m", "yaw_deg", "motion_source", "generator"]


def _hash(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def _fingerprint(movement: str, subject: int, seed: int) -> dict:
    cfg = SynthConfig()
    seq = prepare_sequence(movement, subject, seed, cfg)
    frame = next(synthetic_frames(movement, subject, seed=seed, times_s=[1.5], config=cfg)).frame
    return dict(
        meta=seq.metadata(cfg, cfg.tof.rate_hz),
        joints=_hash(np.round(seq.motion.joints, 6)),
        room=_hash(np.round(seq.renderer.static.mesh.vertices.astype(np.float64), 5)),
        tof_k=seq.head.tof.model.k.round(6).tolist(),
        tof_pose=_hash(np.round(seq.head.tof.world_from_camera.translation, 9)),
        depth=_hash(frame.depth.depth), left=_hash(frame.left.rgb), right=_hash(frame.right.rgb),
    )


@pytest.mark.parametrize("key", list(REFERENCE), ids=lambda k: f"{k[0]}_s{k[1]:02d}_seed{k[2]}")
def test_default_set_sequences_are_those_of_f5f444f(key):
    movement, subject, seed = key
    expected = REFERENCE[key]
    if expected["meta"]["motion_source"] == "mocap" and default_mocap_dir() is None:
        pytest.skip("the shared motion capture data is absent")
    got = _fingerprint(movement, subject, seed)
    assert list(got["meta"]) == META_KEYS
    assert got["meta"] == {**expected["meta"], **_META}
    assert got["tof_k"] == TOF_K and got["tof_pose"] == TOF_POSE
    for name in ("joints", "room", "depth", "left", "right"):
        assert got[name] == expected[name], name


def test_default_set_is_still_the_hundred_sequences():
    jobs = dataset_jobs("out", SynthConfig())
    assert len(jobs) == 100
    assert [(j[1], j[2], j[3]) for j in jobs[:3]] == [("point", 0, 0), ("point", 1, 1), ("point", 2, 2)]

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

#: Per sequence (movement, subject, seed): its record's height_m, build, skin_rgb, distance_m,
#: yaw_deg, motion_source, and the hashes of joints, room, depth, left and right image.
REFERENCE = {
    ("point", 0, 0): ("1.550", "1.050", "0.859,0.664,0.538", "2.543", "184.1", "procedural",
                      "0265957e0c728b76", "fa53d1a1c041cae2", "3f5f9c0052f03ebe", "2dfd14197b6e0bf1", "57323886604481d0"),
    ("walk", 2, 2): ("1.639", "0.950", "0.807,0.607,0.473", "2.941", "175.3", "procedural",
                     "67b248a5ceebe2fc", "ba10fd914ac7fe44", "ce4e11d0983b4316", "b98bc4ee0d8e9b37", "44c35eec0bbe9b76"),
    ("sit_down", 4, 4): ("1.728", "1.000", "0.930,0.780,0.680", "2.915", "194.2", "procedural",
                         "96653ccb825c7370", "cb973e8d147193ff", "e71997e9fe977a9f", "3cf5967708321fc3",
                         "c7afea70c8901031"),
    ("turn", 6, 6): ("1.817", "1.300", "0.444,0.292,0.194", "3.019", "167.6", "procedural",
                     "f5d4660d5bf07fcb", "c5acba69f2c59ca5", "5223780658058fb1", "1ca02b74b83589e2", "2d84f6be404469cc"),
    ("bow", 1, 1): ("1.594", "1.150", "0.360,0.230,0.150", "2.811", "190.0", "mocap",
                    "0da5b53060125d9b", "297c017ef146c8c3", "70f1fc8c2e1d45bc", "325f8314f0eef2dd", "50b9bfc7ae79cde1"),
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
    height, build, skin, distance, yaw, source, *hashes = REFERENCE[key]
    if source == "mocap" and default_mocap_dir() is None:
        pytest.skip("the shared motion capture data is absent")
    got = _fingerprint(movement, subject, seed)
    assert list(got["meta"]) == META_KEYS
    assert got["meta"] == {
        "movement": movement, "subject": f"subject{subject:02d}", "subject_index": str(subject), "seed": str(seed),
        "height_m": height, "build": build, "skin_rgb": skin, "duration_s": "12", "tof_rate_hz": "20",
        "stereo_rate_hz": "20", "distance_m": distance, "yaw_deg": yaw, "motion_source": source,
        "generator": "voodoo synth",
    }
    assert got["tof_k"] == TOF_K and got["tof_pose"] == TOF_POSE
    assert [got[name] for name in ("joints", "room", "depth", "left", "right")] == hashes


def test_default_set_is_still_the_hundred_sequences():
    jobs = dataset_jobs("out", SynthConfig())
    assert len(jobs) == 100
    assert [(j[1], j[2], j[3]) for j in jobs[:3]] == [("point", 0, 0), ("point", 1, 1), ("point", 2, 2)]

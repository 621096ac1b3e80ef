"""The catalogue of the ten movements of the test set and :func:`make_motion`.

Every movement has a procedural version (:mod:`library`). Where the motion capture folder holds
clips of a movement (Bandai-Namco ``bow``, ``byebye`` = wave, ``guide`` = point, ``walk``; CMU
``16_15`` walk), odd seeds use one of them instead, retargeted to the subject (:mod:`retarget`).
The seed also draws tempo, amplitude, the acting side and the idle sway.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.bvh import read_bvh
from voodoo_cli.motion.hanim import HanimClip, to_hanim
from voodoo_cli.motion.library import PLANS, procedural_motion
from voodoo_cli.motion.motion import Motion, mirrored
from voodoo_cli.motion.retarget import retarget
from voodoo_cli.motion.subjects import Subject
from voodoo_cli.paths import shared_data_dir

#: The ten movements, in the order of the test set.
MOVEMENTS: tuple[str, ...] = (
    "point", "walk", "wave", "shake_hands", "bow", "clap", "sit_down", "raise_arms", "squat",
    "turn",
)

#: File name patterns (relative to the mocap folder) of the clips that show each movement.
#: Clips shorter than :data:`MIN_CLIP_S` are left out.
CLIP_PATTERNS: dict[str, tuple[str, ...]] = {
    "point": ("bandai-namco-1/dataset-1_guide_*.bvh",),
    "walk": ("bandai-namco-1/dataset-1_walk_*.bvh", "cmu/16_15.bvh"),
    "wave": ("bandai-namco-1/dataset-1_byebye_*.bvh",),
    "bow": ("bandai-namco-1/dataset-1_bow_*.bvh",),
}
MIN_CLIP_S = 2.0


def default_mocap_dir() -> Path | None:
    """``<shared data>/mocap`` where it exists."""
    data = shared_data_dir()
    if data is None or not (data / "mocap").is_dir():
        return None
    return data / "mocap"


def mocap_clips(movement: str, mocap_dir: Path | None) -> list[Path]:
    """The clip files of ``movement`` in ``mocap_dir`` (sorted; empty where there are none)."""
    if mocap_dir is None:
        return []
    paths = sorted({p for pattern in CLIP_PATTERNS.get(movement, ())
                    for p in Path(mocap_dir).glob(pattern)})
    return [p for p in paths if _load(p).joints.shape[0] / _load(p).fps >= MIN_CLIP_S]


@lru_cache(maxsize=64)
def _load(path: Path) -> HanimClip:
    return to_hanim(read_bvh(path)).plausible()


def make_motion(movement: str, subject: Subject, *, seed: int = 0, duration_s: float = 12.0,
                fps: float = 20.0, mocap_dir: Path | None = None, start_pose: str = "arms_down",
                start_hold_s: float = 1.0) -> Motion:
    """``movement`` performed by ``subject``, deterministic by ``seed``.

    Odd seeds use a motion capture clip of the movement from ``mocap_dir`` (default: the shared
    data's ``mocap`` folder) where one exists; otherwise the procedural version. Joints (T, 16, 3)
    metres with T = round(duration_s * fps); the person starts above the origin facing +x.
    A ``start_pose`` other than arms down (:func:`library.with_start_pose`, held
    ``start_hold_s``) is procedural only: a clip's arms are what was captured.
    """
    if movement not in PLANS:
        raise VoodooError(f"unknown movement {movement!r}: choose one of {', '.join(MOVEMENTS)}")
    if fps <= 0 or round(duration_s * fps) < 2:
        raise VoodooError("a motion needs a positive frame rate and at least two frames")
    rng = np.random.default_rng([seed, MOVEMENTS.index(movement)])
    clips = mocap_clips(movement, mocap_dir if mocap_dir is not None else default_mocap_dir())
    if seed % 2 == 1 and clips and start_pose == "arms_down":
        clip = _load(clips[int(rng.integers(len(clips)))])
        tempo = float(rng.uniform(0.9, 1.1))
        motion = retarget(clip, subject, movement, fps=fps, duration_s=duration_s, tempo=tempo)
        return mirrored(motion) if rng.random() < 0.5 else motion
    return procedural_motion(movement, subject, rng, duration_s, fps, start_pose=start_pose,
                             start_hold_s=start_hold_s)

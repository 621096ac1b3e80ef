"""Postures to draw from a tracks.mcap instead of a tracker run: limb poses and joints by
stamp, and limb shapes at the scale the tracker used.

A track keeps no correspondences and no body model. The shapes come from the configured body
model, rescaled to the track: the tracker scales its model to the person (section IV, a model
change between frames), and the rescaling factor is read off the limb poses, where each child
limb sits at its rest offset (scaled) in its parent's frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from voodoo_cli.recording.frames import Transform
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.tracker.config import BodyModelConfig
from voodoo_cli.tracker.model import BodyModel, LimbShape, limb_shapes
from voodoo_cli.tracker.tracker import Posture
from voodoo_cli.tracks.reader import TrackPoses, read_track_poses


def scale_of_poses(model: BodyModel, rotations: dict[str, np.ndarray], translations: dict[str, np.ndarray]) -> float:
    """How much larger than ``model`` the posture's model is: the summed lengths of the child
    limbs' offsets in their parents' frames over the same of the model's rest placements
    (1.0 where the poses show no parent-child pair). Arrays (3, 3) and (3,) world <- limb."""
    observed, rest = [], []
    for i, name in enumerate(model.names):
        p = model.parent_index[i]
        parent = model.names[p] if p >= 0 else None
        if parent is None or name not in translations or parent not in translations:
            continue
        offset = rotations[parent].T @ (translations[name] - translations[parent])
        if np.all(np.isfinite(offset)) and np.linalg.norm(model.placement_translation[i]) > 0:
            observed.append(np.linalg.norm(offset))
            rest.append(np.linalg.norm(model.placement_translation[i]))
    return float(np.sum(observed) / np.sum(rest)) if rest else 1.0


class TrackPostures:
    """The postures of a track frame by frame, looked up by stamp."""

    def __init__(self, poses: TrackPoses, model: BodyModel):
        self.poses = poses
        self.model = model

    @classmethod
    def read(cls, path: Path, model_config: BodyModelConfig) -> "TrackPostures":
        """The postures of a tracks.mcap; shapes from ``model_config`` (``config.model``)."""
        return cls(read_track_poses(Path(path)), BodyModel.from_config(model_config))

    def index_at(self, stamp: float, tolerance: float = 1e-3) -> int | None:
        """The track frame whose stamp is nearest ``stamp`` (s), None beyond ``tolerance`` s."""
        stamps = self.poses.stamps
        if len(stamps) == 0:
            return None
        i = int(np.argmin(np.abs(stamps - stamp)))
        return i if abs(stamps[i] - stamp) <= tolerance else None

    def at(self, stamp: float, tolerance: float = 1e-3) -> tuple[Posture | None, dict[str, LimbShape]]:
        """The posture of the frame at ``stamp`` (None where the track has none) and the limb
        shapes at that posture's scale."""
        i = self.index_at(stamp, tolerance)
        if i is None:
            return None, limb_shapes(self.model)
        rotations = {n: r[i] for n, r in self.poses.limb_rotations.items() if np.all(np.isfinite(r[i]))}
        translations = {n: t[i] for n, t in self.poses.limb_translations.items() if n in rotations
                        and np.all(np.isfinite(t[i]))}
        joints = {n: self.poses.joints[i, k] for k, n in enumerate(JOINT_NAMES)
                  if np.all(np.isfinite(self.poses.joints[i, k]))}
        posture = Posture(
            stamp=float(self.poses.stamps[i]),
            limb_poses={n: Transform(rotations[n], translations[n]) for n in translations},
            joints=joints,
            points=dict(joints),
        )
        ratio = scale_of_poses(self.model, rotations, translations)
        return posture, limb_shapes(self.model.scaled(self.model.scale * ratio))

"""The joint model of section III-D: elastic bands between adjacent limbs.

Each band is a pair of corresponding points, one fixed on the parent limb and one on the child,
that coincide in the rest posture. In the loop (step IV-B.6) a band becomes two artificial
correspondences: each end is pulled towards the band's midpoint. Pulling both ends to the
midpoint, rather than each end to the other end, lets the two limbs meet instead of swapping
places when the per-limb fits (step 7) are solved independently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.tracker.model import BodyModel


@dataclass(frozen=True)
class Bands:
    """All bands of a model as arrays (B bands).

    ``parent`` and ``child`` (B,) limb indices, ``parent_points`` and ``child_points`` (B, 3)
    band ends in those limbs' frames (metres), ``weight`` (B,) the joint stiffness,
    ``joint`` (B,) index into ``names`` (the joint point each band belongs to).
    """

    parent: np.ndarray
    child: np.ndarray
    parent_points: np.ndarray
    child_points: np.ndarray
    weight: np.ndarray
    joint: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def of(cls, model: BodyModel) -> "Bands":
        joints = model.joints
        counts = [len(j.child_points) for j in joints]
        if not joints:
            empty = np.zeros((0, 3))
            return cls(np.zeros(0, int), np.zeros(0, int), empty, empty, np.zeros(0),
                       np.zeros(0, int), ())
        return cls(
            parent=np.repeat([model.index[j.parent] for j in joints], counts),
            child=np.repeat([model.index[j.child] for j in joints], counts),
            parent_points=np.concatenate([j.parent_points for j in joints]),
            child_points=np.concatenate([j.child_points for j in joints]),
            weight=np.repeat([j.stiffness for j in joints], counts).astype(np.float64),
            joint=np.repeat(np.arange(len(joints)), counts),
            names=tuple(j.name for j in joints),
        )

    def ends_world(self, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (B, 3) of the parent ends and the child ends at limb poses
        ``rot`` (L, 3, 3), ``trans`` (L, 3)."""
        p = np.einsum("bij,bj->bi", rot[self.parent], self.parent_points) + trans[self.parent]
        c = np.einsum("bij,bj->bi", rot[self.child], self.child_points) + trans[self.child]
        return p, c

    def correspondences(self, rot: np.ndarray, trans: np.ndarray):
        """Artificial correspondences of step IV-B.6: both ends pulled to the band midpoint.

        Returns data (2B, 3) world targets, model (2B, 3) band ends in their own limb's frame,
        limb (2B,) indices and weight (2B,): parents' ends first, then children's.
        """
        p, c = self.ends_world(rot, trans)
        mid = 0.5 * (p + c)
        return (np.concatenate([mid, mid]),
                np.concatenate([self.parent_points, self.child_points]),
                np.concatenate([self.parent, self.child]),
                np.concatenate([self.weight, self.weight]))

    def midpoints(self, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """(2B, 3) the data side of :meth:`correspondences` alone (the band midpoints twice)."""
        p, c = self.ends_world(rot, trans)
        mid = 0.5 * (p + c)
        return np.concatenate([mid, mid])

    def gaps(self, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """(B,) distance in metres between the two ends of each band."""
        p, c = self.ends_world(rot, trans)
        return np.linalg.norm(p - c, axis=1)

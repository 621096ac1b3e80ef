"""The joint model of section III-D: elastic bands between adjacent limbs.

Each band is a pair of corresponding points, one fixed on the parent limb and one on the child,
that coincide in the rest posture. In the loop (step IV-B.6) a band becomes two artificial
correspondences: each end is pulled towards the band's midpoint. Pulling both ends to the
midpoint, rather than each end to the other end, lets the two limbs meet instead of swapping
places when the per-limb fits (step 7) are solved independently.

Joint limits are artificial correspondences too (the paper's proposal, section VII): where a
child limb has turned past its joint's range (an elbow or knee bent backwards, an arm swung
behind the back or into the torso), points on the child's axis are pulled towards where they
would be at the nearest pose within the range (the child turned about the joint point), with the
joint's stiffness; within the range they weigh nothing. A limb's turn about its own axis (the
upper arm's, which sets where a bent elbow's forearm points) moves no point on that axis: two
points either side of it, half the limb's length out, are pulled round it into the range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.tracker import kernels
from voodoo_cli.tracker.model import BodyModel, rotations_from_vectors

#: Points on the child's axis, as fractions of its length, that a joint limit pulls.
LIMIT_POINTS = (0.5, 1.0)
#: A twist is the child's turn about its own z apart from the swing that takes its z where it
#: points; the split is singular where the swing nears 180 degrees (an arm raised straight up
#: from hanging), so beyond this swing (radians) a twist limit pulls nothing.
TWIST_MAX_SWING = 0.75 * np.pi


@dataclass(frozen=True)
class Bands:
    """All bands of a model as arrays (B bands), and its joint limits (J limited joints).

    ``parent`` and ``child`` (B,) limb indices, ``parent_points`` and ``child_points`` (B, 3)
    band ends in those limbs' frames (metres), ``weight`` (B,) the joint stiffness,
    ``joint`` (B,) index into ``names`` (the joint point each band belongs to).

    Limits: ``limit_joint`` (J,) index into ``names``, ``limit_parent``/``limit_child`` (J,)
    limbs, ``limit_rest`` (J, 3, 3) parent <- child rotation at rest, ``limit_centre`` (J, 3)
    the joint point in the child frame, ``limit_axis`` (J, 3) unit hinge axis (child frame),
    ``limit_lo``/``limit_hi`` (J,) radians about it (-inf/inf: none), ``cone_axis`` (J, 3) unit
    (parent frame at rest), ``cone_angle`` (J,) radians (pi: none), ``limit_weight`` (J,),
    ``limit_points`` (J, P, 3) the pulled points in the child frame.

    Twist limits (T twist-limited joints): ``twist_parent``/``twist_child`` (T,) limbs,
    ``twist_rest`` (T, 3, 3) parent <- child rotation at rest, ``twist_centre`` (T, 3) the joint
    point in the child frame, ``twist_lo``/``twist_hi`` (T,) radians, ``twist_weight`` (T,),
    ``twist_points`` (T, 2, 3) the pulled points in the child frame (either side of its axis).
    """

    parent: np.ndarray
    child: np.ndarray
    parent_points: np.ndarray
    child_points: np.ndarray
    weight: np.ndarray
    joint: np.ndarray
    names: tuple[str, ...]
    limit_joint: np.ndarray
    limit_parent: np.ndarray
    limit_child: np.ndarray
    limit_rest: np.ndarray
    limit_centre: np.ndarray
    limit_axis: np.ndarray
    limit_lo: np.ndarray
    limit_hi: np.ndarray
    cone_axis: np.ndarray
    cone_angle: np.ndarray
    limit_weight: np.ndarray
    limit_points: np.ndarray
    twist_parent: np.ndarray
    twist_child: np.ndarray
    twist_rest: np.ndarray
    twist_centre: np.ndarray
    twist_lo: np.ndarray
    twist_hi: np.ndarray
    twist_weight: np.ndarray
    twist_points: np.ndarray

    @classmethod
    def of(cls, model: BodyModel) -> "Bands":
        joints = model.joints
        counts = [len(j.child_points) for j in joints]
        limited = [k for k, j in enumerate(joints)
                   if j.flexion is not None or j.cone_angle is not None]
        lim = [joints[k] for k in limited]
        child_length = np.array([model.length[model.index[j.child]] for j in lim]).reshape(-1)
        along = np.array(LIMIT_POINTS)
        limit_points = np.zeros((len(lim), len(along), 3))
        limit_points[:, :, 2] = child_length[:, None] * along[None, :]
        limits = dict(
            limit_joint=np.array(limited, dtype=int),
            limit_parent=np.array([model.index[j.parent] for j in lim], dtype=int),
            limit_child=np.array([model.index[j.child] for j in lim], dtype=int),
            limit_rest=np.array([model.placement_rotation[model.index[j.child]]
                                 for j in lim]).reshape(-1, 3, 3),
            limit_centre=np.array([j.centre for j in lim]).reshape(-1, 3),
            limit_axis=np.array([j.axis for j in lim]).reshape(-1, 3),
            limit_lo=np.array([j.flexion[0] if j.flexion else -np.inf for j in lim]),
            limit_hi=np.array([j.flexion[1] if j.flexion else np.inf for j in lim]),
            cone_axis=np.array([j.cone_axis for j in lim]).reshape(-1, 3),
            cone_angle=np.array([np.pi if j.cone_angle is None else j.cone_angle for j in lim]),
            limit_weight=np.array([j.stiffness for j in lim], dtype=np.float64),
            limit_points=limit_points,
        )
        twisted = [j for j in joints if j.twist is not None]
        half = np.array([0.5 * model.length[model.index[j.child]] for j in twisted]).reshape(-1)
        twist_points = np.zeros((len(twisted), 2, 3))
        twist_points[:, 0, 0], twist_points[:, 1, 0], twist_points[:, :, 2] = half, -half, half[:, None]
        limits.update(
            twist_parent=np.array([model.index[j.parent] for j in twisted], dtype=int),
            twist_child=np.array([model.index[j.child] for j in twisted], dtype=int),
            twist_rest=np.array([model.placement_rotation[model.index[j.child]]
                                 for j in twisted]).reshape(-1, 3, 3),
            twist_centre=np.array([j.centre for j in twisted]).reshape(-1, 3),
            twist_lo=np.array([j.twist[0] for j in twisted], dtype=np.float64),
            twist_hi=np.array([j.twist[1] for j in twisted], dtype=np.float64),
            twist_weight=np.array([j.stiffness for j in twisted], dtype=np.float64),
            twist_points=twist_points,
        )
        if not joints:
            empty = np.zeros((0, 3))
            return cls(np.zeros(0, int), np.zeros(0, int), empty, empty, np.zeros(0),
                       np.zeros(0, int), (), **limits)
        return cls(
            parent=np.repeat([model.index[j.parent] for j in joints], counts),
            child=np.repeat([model.index[j.child] for j in joints], counts),
            parent_points=np.concatenate([j.parent_points for j in joints]),
            child_points=np.concatenate([j.child_points for j in joints]),
            weight=np.repeat([j.stiffness for j in joints], counts).astype(np.float64),
            joint=np.repeat(np.arange(len(joints)), counts),
            names=tuple(j.name for j in joints),
            **limits,
        )

    # --- joint limits ---------------------------------------------------------------------------
    def limit_turns(self, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """(J, 3) world rotation vectors that turn each limited child about its joint point back
        into its range (zero within it): the hinge's excess about its axis, then the cone's."""
        rp, rc = rot[self.limit_parent], rot[self.limit_child]
        # the child's z in its rest frame on the parent (identity at rest), and in the parent's
        relative = np.einsum("jki,jlk,jlm->jim", self.limit_rest, rp, rc)
        z_rest = relative[:, :, 2]
        a = self.limit_axis
        # angle about a from the rest z (0, 0, 1) to z_rest: atan2((e_z x z) . a, e_z . z)
        cross = np.stack([-z_rest[:, 1], z_rest[:, 0], np.zeros(len(a))], axis=1)
        theta = np.arctan2(np.sum(cross * a, axis=1), z_rest[:, 2])
        excess = np.clip(theta, self.limit_lo, self.limit_hi) - theta
        turn = np.einsum("jik,jk->ji", rc, a) * excess[:, None]  # a is fixed by the turn about it
        z_parent = np.einsum("jik,jk->ji", self.limit_rest, z_rest)
        cosine = np.clip(np.sum(z_parent * self.cone_axis, axis=1), -1.0, 1.0)
        outside = np.arccos(cosine) - self.cone_angle
        normal = np.cross(z_parent, self.cone_axis)
        norm = np.linalg.norm(normal, axis=1)
        over = (outside > 0) & (norm > 1e-9)
        normal = np.where(over[:, None], normal / np.maximum(norm, 1e-12)[:, None], 0.0)
        turn += np.einsum("jik,jk->ji", rp, normal) * np.maximum(outside, 0.0)[:, None]
        return turn

    def twist_excess(self, rot: np.ndarray) -> np.ndarray:
        """(T,) radians each twist-limited child must turn about its own z to be within its
        range (zero within it, and where its swing is past ``TWIST_MAX_SWING``).

        The swing S takes e_z to the child's z, c, in its rest frame on the parent (the
        smallest rotation, about e_z x c); the twist is the angle of S^T x' in the xy plane,
        x' the child's x in that frame, i.e. atan2(x' . S e_y, x' . S e_x)."""
        relative = np.einsum("tki,tlk,tlm->tim", self.twist_rest, rot[self.twist_parent],
                             rot[self.twist_child])
        c, x = relative[:, :, 2], relative[:, :, 0]
        swung = c[:, 2] > np.cos(TWIST_MAX_SWING)
        d = 1.0 + np.where(swung, c[:, 2], 1.0)
        sx = np.stack([1.0 - c[:, 0] ** 2 / d, -c[:, 0] * c[:, 1] / d, -c[:, 0]], axis=1)
        sy = np.stack([-c[:, 0] * c[:, 1] / d, 1.0 - c[:, 1] ** 2 / d, -c[:, 1]], axis=1)
        theta = np.arctan2(np.sum(x * sy, axis=1), np.sum(x * sx, axis=1))
        excess = np.clip(theta, self.twist_lo, self.twist_hi) - theta
        return np.where(swung, excess, 0.0)

    def _twist_targets(self, rot: np.ndarray, trans: np.ndarray):
        """Targets (T*2, 3) world of the twist points, turned about the child's axis through
        its joint point by the excess, and their weights (T*2,)."""
        excess = self.twist_excess(rot)
        rc, tc = rot[self.twist_child], trans[self.twist_child]
        local = self.twist_points - self.twist_centre[:, None, :]
        cos, sin = np.cos(excess)[:, None], np.sin(excess)[:, None]
        turned = np.stack([cos * local[:, :, 0] - sin * local[:, :, 1],
                           sin * local[:, :, 0] + cos * local[:, :, 1], local[:, :, 2]], axis=2)
        world = np.einsum("tik,tpk->tpi", rc, turned + self.twist_centre[:, None, :]) + tc[:, None, :]
        weight = np.where(excess != 0.0, self.twist_weight, 0.0)
        return world.reshape(-1, 3), np.repeat(weight, 2)

    def _limit_targets(self, rot: np.ndarray, trans: np.ndarray):
        """Targets (J*P, 3) world of the limit points and their weights (J*P,)."""
        turn = self.limit_turns(rot, trans)
        rc, tc = rot[self.limit_child], trans[self.limit_child]
        centre = np.einsum("jik,jk->ji", rc, self.limit_centre) + tc
        points = np.einsum("jik,jpk->jpi", rc, self.limit_points) + tc[:, None, :]
        turned = np.einsum("jik,jpk->jpi", rotations_from_vectors(turn),
                           points - centre[:, None, :]) + centre[:, None, :]
        active = np.linalg.norm(turn, axis=1) > 1e-9
        weight = np.where(active, self.limit_weight, 0.0)
        n_points = self.limit_points.shape[1]
        return turned.reshape(-1, 3), np.repeat(weight, n_points)

    def ends_world(self, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (B, 3) of the parent ends and the child ends at limb poses
        ``rot`` (L, 3, 3), ``trans`` (L, 3)."""
        p = np.einsum("bij,bj->bi", rot[self.parent], self.parent_points) + trans[self.parent]
        c = np.einsum("bij,bj->bi", rot[self.child], self.child_points) + trans[self.child]
        return p, c

    def correspondences(self, rot: np.ndarray, trans: np.ndarray):
        """Artificial correspondences of step IV-B.6: both ends pulled to the band midpoint,
        then the limit points pulled into their joint's range.

        Returns data (2B + J*P + 2T, 3) world targets, model (2B + J*P + 2T, 3) points in their
        own limb's frame, limb (2B + J*P + 2T,) indices and weight (2B + J*P + 2T,): parents'
        ends first, then children's, then the limit points, then the twist points (weight 0
        within the range).
        """
        data, weight = self.targets(rot, trans)
        return (data, *self.model_side(), weight)

    def model_side(self) -> tuple[np.ndarray, np.ndarray]:
        """The model side of :meth:`correspondences` alone: points (2B + J*P + 2T, 3) in
        their limb's frame and limbs (2B + J*P + 2T,), the same for every pose."""
        n_points = self.limit_points.shape[1]
        return (np.concatenate([self.parent_points, self.child_points,
                                self.limit_points.reshape(-1, 3), self.twist_points.reshape(-1, 3)]),
                np.concatenate([self.parent, self.child, np.repeat(self.limit_child, n_points),
                                np.repeat(self.twist_child, 2)]))

    def targets_compiled(self, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`targets` by the compiled kernel (``kernels.band_targets``; the same to
        rounding); ``rot``, ``trans`` C-contiguous float64."""
        data, weight = kernels.band_targets(
            rot, trans, self.parent, self.child, self.parent_points, self.child_points,
            self.weight, self.limit_parent, self.limit_child, self.limit_rest, self.limit_centre,
            self.limit_axis, self.limit_lo, self.limit_hi, self.cone_axis, self.cone_angle,
            self.limit_weight, self.limit_points)
        if not len(self.twist_child):
            return data, weight
        twist_data, twist_weight = kernels.twist_targets(
            rot, trans, self.twist_parent, self.twist_child, self.twist_rest, self.twist_centre,
            self.twist_lo, self.twist_hi, self.twist_weight, self.twist_points,
            float(np.cos(TWIST_MAX_SWING)))
        return np.concatenate([data, twist_data]), np.concatenate([weight, twist_weight])

    def targets(self, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The data side (2B + J*P + 2T, 3) and weights (2B + J*P + 2T,) of
        :meth:`correspondences` alone, for the poses of this iteration (a limit's weight changes
        as it is passed)."""
        p, c = self.ends_world(rot, trans)
        mid = 0.5 * (p + c)
        limit_data, limit_weight = self._limit_targets(rot, trans)
        twist_data, twist_weight = self._twist_targets(rot, trans)
        return (np.concatenate([mid, mid, limit_data, twist_data]),
                np.concatenate([self.weight, self.weight, limit_weight, twist_weight]))

    def gaps(self, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """(B,) distance in metres between the two ends of each band."""
        p, c = self.ends_world(rot, trans)
        return np.linalg.norm(p - c, axis=1)

"""The articulated body model of section III-C: a tree of degenerate cylinders.

Each limb is an elliptic frustum in its own frame (axis z, bottom ellipse ``(a0, b0)`` at z = 0,
top ellipse ``(a1, b1)`` at z = length), placed on its parent by a rigid transform in the rest
posture, and carries named joints and H-Anim feature points in its frame. The model is data: it
is rebuilt rather than mutated, so a scale change, a resized limb, or an added or removed limb
(a held object, section IV-B) is a new :class:`BodyModel` handed to the tracker between frames.
Every per-limb quantity is also kept as an array over limbs (index order = tree order, parents
first) so that the loop works on all limbs at once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import Transform
from voodoo_cli.tracker.config import BodyModelConfig, JointConfig, LimbConfig

JOINT_TYPES = ("universal", "hinge", "elliptic")

#: A limb's elliptic frustum in its own frame: ``(a0, b0, a1, b1, length)`` metres.
LimbShape = tuple[float, float, float, float, float]


def rotation_from_vector(rotvec) -> np.ndarray:
    """(3, 3) rotation of a rotation vector (axis times angle, radians), Rodrigues' formula."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * kx @ kx


def rotations_from_vectors(rotvecs: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations of (K, 3) rotation vectors (Rodrigues' formula, all at once)."""
    v = np.asarray(rotvecs, dtype=np.float64).reshape(-1, 3)
    angle = np.linalg.norm(v, axis=1)
    k = v / np.maximum(angle, 1e-300)[:, None]
    kx = np.zeros((len(v), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx -= np.transpose(kx, (0, 2, 1))
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * kx + (1.0 - c) * kx @ kx


def rotation_vectors(rotations: np.ndarray) -> np.ndarray:
    """(K, 3) rotation vectors of (K, 3, 3) rotations with angles below pi."""
    r = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    angle = np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    skew = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], 1)
    # angle / (2 sin angle) tends to 1/2 for small angles
    factor = np.where(angle > 1e-8, angle / (2.0 * np.sin(np.maximum(angle, 1e-8))), 0.5)
    return skew * factor[:, None]


def rotation_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Limb:
    """One degenerate cylinder: sizes in metres, ``placement`` = parent <- limb at rest."""

    name: str
    parent: str | None
    bottom: tuple[float, float]
    top: tuple[float, float]
    length: float
    placement: Transform
    points: dict[str, np.ndarray]  #: name -> (3,) metres in the limb frame


@dataclass(frozen=True)
class Joint:
    """The elastic bands of one junction: band ends in the child frame and in the parent frame."""

    name: str
    parent: str
    child: str
    type: str
    stiffness: float
    child_points: np.ndarray  #: (K, 3) band ends in the child frame
    parent_points: np.ndarray  #: (K, 3) the same band ends in the parent frame (rest posture)
    #: (3,) unit hinge axis in the child frame, and the range (lo, hi) radians of the child's turn
    #: about it from the rest posture (None: no limit)
    axis: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    flexion: tuple[float, float] | None = None
    #: (3,) unit direction in the parent frame the child's z stays within ``cone_angle`` of
    cone_axis: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    cone_angle: float | None = None
    #: the range (lo, hi) radians of the child's turn about its own z from rest (None: no limit)
    twist: tuple[float, float] | None = None

    @property
    def centre(self) -> np.ndarray:
        """(3,) the joint point in the child frame (the bands lie symmetric around it)."""
        return self.child_points.mean(axis=0)


def band_points(config: JointConfig, centre: np.ndarray, scale: float) -> np.ndarray:
    """(K, 3) band ends in the child frame around the joint point ``centre`` (fig. 2)."""
    if config.type not in JOINT_TYPES:
        raise VoodooError(f"joint {config.name}: type must be one of {', '.join(JOINT_TYPES)}, "
                          f"not {config.type!r}")
    if config.type == "universal":
        return centre[None, :].copy()
    if config.bands < 2:
        raise VoodooError(f"joint {config.name}: a {config.type} joint needs at least 2 bands")
    axis = np.asarray(config.axis, dtype=np.float64)
    norm = np.linalg.norm(axis)
    if norm == 0:
        raise VoodooError(f"joint {config.name}: axis must not be zero")
    axis = axis / norm
    if config.type == "hinge":
        s = np.linspace(-config.size[0], config.size[0], config.bands) * scale
        return centre + s[:, None] * axis
    # An ellipse in the plane normal to the axis, its first semi-axis along the direction of
    # the child frame's x (or y) that is most perpendicular to the axis.
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = helper - helper.dot(axis) * axis
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    theta = np.linspace(0.0, 2.0 * np.pi, config.bands, endpoint=False)
    a, b = config.size[0] * scale, config.size[1] * scale
    return centre + np.cos(theta)[:, None] * a * e1 + np.sin(theta)[:, None] * b * e2


class BodyModel:
    """Limbs in tree order, their joints, and the same as arrays over limbs.

    Array attributes (L = number of limbs): ``a0, b0, a1, b1, length`` (L,) metres,
    ``parent_index`` (L,) int (-1 for the root), ``placement_rotation`` (L, 3, 3) and
    ``placement_translation`` (L, 3) (parent <- limb at rest), ``adjacent`` (L, L) bool (a limb
    and its parent or children, and the limb itself).
    """

    def __init__(self, limbs: list[Limb], joints: list[Joint], scale: float = 1.0):
        names = [limb.name for limb in limbs]
        if len(set(names)) != len(names):
            raise VoodooError("body model: limb names must be unique")
        if not limbs or limbs[0].parent is not None:
            raise VoodooError("body model: the first limb must be the root (no parent)")
        for i, limb in enumerate(limbs[1:], start=1):
            if limb.parent not in names[:i]:
                raise VoodooError(f"body model: limb {limb.name} needs its parent "
                                  f"{limb.parent!r} listed before it")
        self.limbs: tuple[Limb, ...] = tuple(limbs)
        self.scale = float(scale)
        self.names: tuple[str, ...] = tuple(names)
        self.index: dict[str, int] = {n: i for i, n in enumerate(names)}
        for joint in joints:
            if joint.parent not in self.index or joint.child not in self.index:
                raise VoodooError(f"joint {joint.name}: limbs {joint.parent}/{joint.child} "
                                  "are not in the model")
        self.joints: tuple[Joint, ...] = tuple(joints)

        self.a0 = np.array([limb.bottom[0] for limb in limbs])
        self.b0 = np.array([limb.bottom[1] for limb in limbs])
        self.a1 = np.array([limb.top[0] for limb in limbs])
        self.b1 = np.array([limb.top[1] for limb in limbs])
        self.length = np.array([limb.length for limb in limbs])
        self.parent_index = np.array([self.index[l.parent] if l.parent else -1 for l in limbs])
        self.placement_rotation = np.stack([limb.placement.rotation for limb in limbs])
        self.placement_translation = np.stack([limb.placement.translation for limb in limbs])
        n = len(limbs)
        self.adjacent = np.eye(n, dtype=bool)
        children = np.nonzero(self.parent_index >= 0)[0]
        self.adjacent[children, self.parent_index[children]] = True
        self.adjacent[self.parent_index[children], children] = True

        self._surface_samples: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        #: every named point -> list of (limb index, (3,) position in that limb's frame)
        self.point_locations: dict[str, list[tuple[int, np.ndarray]]] = {}
        for i, limb in enumerate(limbs):
            for name, p in limb.points.items():
                self.point_locations.setdefault(name, []).append((i, p))

    # --- construction -------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config: BodyModelConfig) -> "BodyModel":
        """The model of the config, every size and offset multiplied by ``config.scale``."""
        s = float(config.scale)
        if s <= 0:
            raise VoodooError("model.scale must be positive")
        limbs = [_limb_from_config(lc, s) for lc in config.limbs]
        by_name = {limb.name: limb for limb in limbs}
        joints = []
        for jc in config.joints:
            if jc.child not in by_name or jc.parent not in by_name:
                raise VoodooError(f"joint {jc.name}: limbs {jc.parent}/{jc.child} are not in "
                                  "the model")
            joints.append(make_joint(jc, by_name[jc.parent], by_name[jc.child], s))
        return cls(limbs, joints, s)

    def scaled(self, scale: float) -> "BodyModel":
        """The same model at global scale ``scale`` (sizes, offsets, points, bands)."""
        if scale <= 0:
            raise VoodooError("model scale must be positive")
        f = scale / self.scale
        limbs = [dataclasses.replace(
            limb, bottom=(limb.bottom[0] * f, limb.bottom[1] * f),
            top=(limb.top[0] * f, limb.top[1] * f), length=limb.length * f,
            placement=Transform(limb.placement.rotation, limb.placement.translation * f),
            points={k: v * f for k, v in limb.points.items()}) for limb in self.limbs]
        joints = [dataclasses.replace(j, child_points=j.child_points * f,
                                      parent_points=j.parent_points * f) for j in self.joints]
        return BodyModel(limbs, joints, scale)

    def with_limb_size(self, name: str, bottom: tuple[float, float], top: tuple[float, float],
                       length: float) -> "BodyModel":
        """The model with one limb resized; its points, its children's placements and the band
        ends on it stretch with the length (along z), so the joints stay on the limb."""
        return self.with_changes(sizes={name: (bottom, top, length)})

    def with_child_offset(self, child: str, offset) -> "BodyModel":
        """The model with limb ``child`` placed at ``offset`` (3,) metres in its parent's frame
        at rest: the parent's point of the joint there and the bands' parent ends move with it
        (the shoulders wider apart, the hips closer together)."""
        return self.with_changes(offsets={child: offset})

    def with_changes(self, sizes: Mapping[str, tuple] | None = None,
                     offsets: Mapping[str, np.ndarray] | None = None,
                     across: Mapping[str, float] | None = None) -> "BodyModel":
        """The model with limbs resized (``sizes``: name -> (bottom, top, length), as
        :meth:`with_limb_size`, in order), then children placed (``offsets``: name -> (3,),
        as :meth:`with_child_offset`, in order), then children moved sideways (``across``:
        name -> y metres, the child placed where the resize left it but at that y), built once:
        the same model as those calls one after another give, without the models between."""
        limbs, joints = list(self.limbs), list(self.joints)
        for name, (bottom, top, length) in (sizes or {}).items():
            self._limb_index(name)
            limbs, joints = _resize(limbs, joints, self.index, name, bottom, top, length)
        placed = dict(offsets or {})
        for child, y in (across or {}).items():
            self._limb_index(child)
            now = limbs[self.index[child]].placement.translation
            placed[child] = np.array([now[0], y, now[2]])
        for child, offset in placed.items():
            self._limb_index(child)
            if limbs[self.index[child]].parent is None:
                raise VoodooError(f"limb {child} is the root: it has no parent to be placed on")
            limbs, joints = _place(limbs, joints, self.index, child, offset)
        return BodyModel(limbs, joints, self.scale)

    def with_limb(self, limb: Limb, joint: Joint | None = None) -> "BodyModel":
        """The model with a limb added (after its parent) and optionally the joint to it."""
        if limb.name in self.index:
            raise VoodooError(f"body model already has a limb {limb.name}")
        joints = list(self.joints) + ([joint] if joint is not None else [])
        return BodyModel([*self.limbs, limb], joints, self.scale)

    def without_limb(self, name: str) -> "BodyModel":
        """The model with a limb, its descendants and their joints removed."""
        self._limb_index(name)
        gone = {name}
        for limb in self.limbs:
            if limb.parent in gone:
                gone.add(limb.name)
        limbs = [limb for limb in self.limbs if limb.name not in gone]
        joints = [j for j in self.joints if j.parent not in gone and j.child not in gone]
        return BodyModel(limbs, joints, self.scale)

    def _limb_index(self, name: str) -> int:
        if name not in self.index:
            raise VoodooError(f"body model has no limb {name!r}")
        return self.index[name]

    def subtree(self, root: int) -> np.ndarray:
        """(L,) bool: the limb ``root`` and every limb below it."""
        below = np.zeros(len(self.names), dtype=bool)
        below[root] = True
        for i in range(root + 1, len(below)):  # children come after their parents
            p = self.parent_index[i]
            below[i] = p >= 0 and below[p]
        return below

    # --- poses --------------------------------------------------------------------------------
    def rest_poses(self, root: Transform) -> tuple[np.ndarray, np.ndarray]:
        """World <- limb rotations (L, 3, 3) and translations (L, 3) of the rest posture with
        the root limb at ``root``: each child placed on its parent by its placement."""
        n = len(self.limbs)
        rot = np.zeros((n, 3, 3))
        trans = np.zeros((n, 3))
        rot[0], trans[0] = root.rotation, root.translation
        return self.rested(rot, trans, np.ones(n, dtype=bool))

    def rested(self, rot: np.ndarray, trans: np.ndarray, limbs: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the world <- limb poses ``rot`` (L, 3, 3), ``trans`` (L, 3) with the limbs
        of the (L,) bool mask ``limbs`` placed at rest on their parents by their placements, in
        tree order (a parent put at rest carries its children); the root never moves."""
        rot, trans = rot.copy(), trans.copy()
        for i in np.nonzero(limbs)[0]:  # tree order: the parent is always done before the child
            p = self.parent_index[i]
            if p < 0:
                continue
            rot[i] = rot[p] @ self.placement_rotation[i]
            trans[i] = rot[p] @ self.placement_translation[i] + trans[p]
        return rot, trans

    def standing_poses(self, position_xy, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """The rest posture standing on the floor (z = 0) at ``position_xy`` (2,) metres,
        facing (cos yaw, sin yaw, 0)."""
        rot, trans = self.rest_poses(Transform(rotation_z(yaw), np.zeros(3)))
        lowest = self.lowest_point(rot, trans)
        root = Transform(rotation_z(yaw), np.array([position_xy[0], position_xy[1], -lowest]))
        return self.rest_poses(root)

    def lowest_point(self, rot: np.ndarray, trans: np.ndarray) -> float:
        """Lowest world z of the model's surface at the given poses (bounding-box corners)."""
        return float(self.box_corners_world(rot, trans, 0.0)[..., 2].min())

    def height(self) -> float:
        """Standing height of the model at rest: top of the surface above the floor."""
        rot, trans = self.standing_poses((0.0, 0.0), 0.0)
        return float(self.box_corners_world(rot, trans, 0.0)[..., 2].max())

    # --- geometry for the loop and for drawing ------------------------------------------------
    def box_corners_world(self, rot: np.ndarray, trans: np.ndarray, margin: float) -> np.ndarray:
        """(L, 8, 3) corners of each limb's bounding box (in its frame, enlarged by ``margin``
        metres on every side) mapped into world."""
        ax = np.maximum(self.a0, self.a1) + margin
        by = np.maximum(self.b0, self.b1) + margin
        z0 = np.full_like(ax, -margin)
        z1 = self.length + margin
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])
        local = np.stack([
            signs[:, 0][None, :] * ax[:, None],
            signs[:, 1][None, :] * by[:, None],
            np.where(signs[:, 2][None, :] == 0, z0[:, None], z1[:, None]),
        ], axis=-1)
        return np.einsum("lij,lkj->lki", rot, local) + trans[:, None, :]

    def surface_samples(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """Points on every limb's closed surface, lateral side and both end caps, about
        ``spacing`` metres apart.

        Returns (local (S, 3) in each limb's own frame, limb (S,) index), the samples of each
        limb together. Side rings are spaced along the axis, points around each ring by the
        larger ellipse's circumference; each cap is filled with concentric ellipses (and its
        centre), so that a point above the top of the head or below a foot is as near a sample
        as one beside the limb. Computed once per model and spacing.
        """
        key = float(spacing)
        if key not in self._surface_samples:
            self._surface_samples[key] = self._sample_surface(key)
        local, limb = self._surface_samples[key]
        return local.copy(), limb.copy()

    def _sample_surface(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        n_rings = np.maximum(2, np.ceil(self.length / spacing).astype(int) + 1)
        radius = np.maximum.reduce([self.a0, self.b0, self.a1, self.b1])
        n_around = np.maximum(6, np.ceil(2 * np.pi * radius / spacing).astype(int))
        counts = n_rings * n_around
        limb = np.repeat(np.arange(len(self.limbs)), counts)
        start = np.cumsum(counts) - counts
        k = np.arange(counts.sum()) - start[limb]
        ring = k // n_around[limb]
        s = ring / (n_rings[limb] - 1)  # 0 at the bottom ellipse, 1 at the top one
        theta = 2 * np.pi * (k % n_around[limb]) / n_around[limb]
        a = self.a0[limb] + s * (self.a1[limb] - self.a0[limb])
        b = self.b0[limb] + s * (self.b1[limb] - self.b0[limb])
        side = np.stack([a * np.cos(theta), b * np.sin(theta), s * self.length[limb]], axis=1)
        # caps: the centre and the ellipses at fractions j / n of the rim (j < n: the rim
        # itself is the side's end ring), each ring's points spaced by its own circumference
        caps, cap_limb = [], []
        for i in range(len(self.limbs)):
            for a_cap, b_cap, z in ((self.a0[i], self.b0[i], 0.0),
                                    (self.a1[i], self.b1[i], self.length[i])):
                n = max(1, int(np.ceil(max(a_cap, b_cap) / spacing)))
                for j in range(n):
                    f = j / n
                    m = 1 if j == 0 else max(6, int(np.ceil(2 * np.pi * f * max(a_cap, b_cap)
                                                            / spacing)))
                    t = 2 * np.pi * np.arange(m) / m
                    caps.append(np.stack([f * a_cap * np.cos(t), f * b_cap * np.sin(t),
                                          np.full(m, z)], axis=1))
                    cap_limb.append(np.full(m, i))
        local = np.concatenate([side, *caps])
        limb = np.concatenate([limb, *cap_limb])
        order = np.argsort(limb, kind="stable")
        return local[order], limb[order]

    def limb_surface(self, name: str, n_around: int = 16,
                     n_rings: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """A triangle mesh of one limb's closed frustum in its own frame, for drawing.

        Returns (vertices (n_rings * n_around + 2, 3), triangles (T, 3) int): rings from bottom to
        top, then the centres of the bottom and top caps.
        """
        i = self._limb_index(name)
        return frustum_mesh(self.a0[i], self.b0[i], self.a1[i], self.b1[i], self.length[i],
                            segments=n_around, rings=n_rings)


def _resize(limbs: list[Limb], joints: list[Joint], index: dict[str, int], name: str,
            bottom, top, length: float) -> tuple[list[Limb], list[Joint]]:
    """:meth:`BodyModel.with_limb_size` on lists of limbs and joints."""
    i = index[name]
    stretch = np.array([1.0, 1.0, length / limbs[i].length])
    limbs = list(limbs)
    limbs[i] = dataclasses.replace(limbs[i], bottom=tuple(bottom), top=tuple(top),
                                   length=float(length),
                                   points={k: v * stretch for k, v in limbs[i].points.items()})
    for c, limb in enumerate(limbs):
        if limb.parent == name:
            limbs[c] = dataclasses.replace(limb, placement=Transform(
                limb.placement.rotation, limb.placement.translation * stretch))
    out = []
    for j in joints:
        if j.child == name:
            # the child end is at the joint point, which sits at the child's base: keep it
            j = dataclasses.replace(j, child_points=j.child_points * stretch)
        if j.parent == name or j.child == name:
            child = limbs[index[j.child]]
            j = dataclasses.replace(j, parent_points=child.placement.apply(j.child_points))
        out.append(j)
    return limbs, out


def _place(limbs: list[Limb], joints: list[Joint], index: dict[str, int], child: str,
           offset) -> tuple[list[Limb], list[Joint]]:
    """:meth:`BodyModel.with_child_offset` on lists of limbs and joints."""
    i = index[child]
    limb = limbs[i]
    offset = np.asarray(offset, dtype=np.float64)
    shift = offset - limb.placement.translation
    limbs = list(limbs)
    limbs[i] = dataclasses.replace(limb, placement=Transform(limb.placement.rotation, offset))
    p = index[limb.parent]
    names = {j.name for j in joints if j.child == child}
    limbs[p] = dataclasses.replace(limbs[p], points={
        k: v + shift if k in names else v for k, v in limbs[p].points.items()})
    joints = [dataclasses.replace(j, parent_points=limbs[i].placement.apply(j.child_points))
              if j.child == child else j for j in joints]
    return limbs, joints


def limb_shapes(model: "BodyModel | Mapping[str, LimbShape] | None") -> dict[str, LimbShape]:
    """:data:`LimbShape` per limb name of a body model (its arrays ``names``, ``a0``, ``b0``,
    ``a1``, ``b1``, ``length``), or of a mapping of those as plain floats; None gives none."""
    if model is None:
        return {}
    if isinstance(model, Mapping):
        return {name: tuple(float(v) for v in shape) for name, shape in model.items()}
    return {
        name: (float(model.a0[i]), float(model.b0[i]), float(model.a1[i]), float(model.b1[i]),
               float(model.length[i]))
        for i, name in enumerate(model.names)
    }


def frustum_mesh(a0: float, b0: float, a1: float, b1: float, length: float, segments: int = 24,
                 rings: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh of an elliptic frustum (:data:`LimbShape`) in its limb frame.

    Vertices (rings * segments + 2, 3) metres: ``rings`` rings from the bottom ellipse
    (a0 cos t, b0 sin t, 0) to the top one (a1 cos t, b1 sin t, length) at the same angles t,
    then the centres of the bottom and top caps; every vertex lies on the frustum surface, those
    of the end rings exactly. Triangles (2 * rings * segments, 3) vertex indices, wound
    counter-clockwise seen from outside: the sides band by band, then the bottom and top caps.
    """
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    s = np.linspace(0.0, 1.0, rings)[:, None]  # 0 at the bottom ellipse, 1 at the top one
    # (1 - s) a0 + s a1 rather than a0 + s (a1 - a0): the end rings get a0 and a1 exactly
    a, b = (1.0 - s) * a0 + s * a1, (1.0 - s) * b0 + s * b1
    z = np.broadcast_to(s * float(length), (rings, segments))
    ring = np.stack([a * np.cos(t), b * np.sin(t), z], axis=-1).reshape(-1, 3)
    vertices = np.vstack([ring, [[0.0, 0.0, 0.0]], [[0.0, 0.0, float(length)]]])
    r, k = np.meshgrid(np.arange(rings - 1), np.arange(segments), indexing="ij")
    bi, bj = (r * segments + k).ravel(), (r * segments + (k + 1) % segments).ravel()
    ti, tj = bi + segments, bj + segments
    k = np.arange(segments)
    top = (rings - 1) * segments
    bottom_centre = np.full(segments, rings * segments)
    top_centre = bottom_centre + 1
    triangles = np.vstack([
        np.column_stack([bi, bj, ti]),
        np.column_stack([ti, bj, tj]),
        np.column_stack([bottom_centre, (k + 1) % segments, k]),
        np.column_stack([top_centre, top + k, top + (k + 1) % segments]),
    ])
    return vertices, triangles


def _limb_from_config(config: LimbConfig, scale: float) -> Limb:
    sizes = (*config.bottom, *config.top, config.length)
    if min(sizes) <= 0:
        raise VoodooError(f"limb {config.name}: semi-axes and length must be positive")
    return Limb(
        name=config.name,
        parent=config.parent,
        bottom=(config.bottom[0] * scale, config.bottom[1] * scale),
        top=(config.top[0] * scale, config.top[1] * scale),
        length=config.length * scale,
        placement=Transform(rotation_from_vector(config.rotation),
                            np.asarray(config.offset, dtype=np.float64) * scale),
        points={k: np.asarray(v, dtype=np.float64) * scale for k, v in config.points.items()},
    )


def make_joint(config: JointConfig, parent: Limb, child: Limb, scale: float = 1.0) -> Joint:
    """The bands of ``config`` between two (already scaled) limbs; ``config.size`` is scaled."""
    if child.parent != parent.name:
        raise VoodooError(f"joint {config.name}: {parent.name} is not the parent of {child.name}")
    if config.name not in child.points:
        raise VoodooError(f"joint {config.name}: limb {child.name} has no point {config.name}")
    if config.stiffness < 0:
        raise VoodooError(f"joint {config.name}: stiffness must not be negative")
    ends = band_points(config, child.points[config.name], scale)
    flexion = None
    if config.flexion is not None:
        flexion = (float(config.flexion[0]), float(config.flexion[1]))
        if flexion[0] > flexion[1]:
            raise VoodooError(f"joint {config.name}: flexion must be (lo, hi) with lo <= hi")
    if config.cone_angle is not None and not 0.0 < config.cone_angle <= np.pi:
        raise VoodooError(f"joint {config.name}: cone_angle must lie in (0, pi]")
    twist = None
    if config.twist is not None:
        twist = (float(config.twist[0]), float(config.twist[1]))
        if not -np.pi <= twist[0] <= twist[1] <= np.pi:
            raise VoodooError(f"joint {config.name}: twist must be (lo, hi) with -pi <= lo <= hi <= pi")
    return Joint(config.name, parent.name, child.name, config.type, float(config.stiffness),
                 ends, child.placement.apply(ends), _unit(config.axis, f"joint {config.name}: axis"),
                 flexion, _unit(config.cone_axis, f"joint {config.name}: cone_axis"),
                 None if config.cone_angle is None else float(config.cone_angle), twist)


def _unit(vector, what: str) -> np.ndarray:
    v = np.asarray(vector, dtype=np.float64)
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise VoodooError(f"{what} must not be zero")
    return v / norm

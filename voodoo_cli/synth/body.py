"""The person's body surface: a triangle mesh posed from joints and segment orientations.

Deliberately not the tracker's model of cylinders: limbs are tapered with elliptic cross-sections
and rounded ends (the caps make the joints round), the torso has a rounded-box cross-section
whose width and depth change from the hips over the waist to the chest and shoulders, the head
is an ellipsoid with hair at the back and top (hair also thickens it there), the hands are flat
ellipsoids and the feet shoe-shaped. Long sleeves and trousers in the subject's clothing colours
with a pattern; face, neck and hands in the subject's skin tone.

Each body part is a surface of revolution ("lathe") built once per subject in the local frame of
its segment (:data:`voodoo_cli.motion.motion` orientation convention) and posed per frame by a
rigid transform per segment; along the bone, rings stretch with the posed bone length so that a
mesh always joins its joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.motion.motion import swing_to
from voodoo_cli.motion.subjects import Subject
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.synth.surface import Material, SurfaceMesh, vertex_normals

#: Labels a body triangle can carry (codes of ``render.SKIN_LABELS``).
BODY, FACE, L_HAND, R_HAND = 1, 2, 3, 4

#: Materials of a body, indices into :attr:`BodyTemplate.materials`.
SHIRT, TROUSERS, SKIN, HAIR, SHOES = range(5)

#: Reference height of the proportions below; a subject scales them by height / this.
_REFERENCE_HEIGHT = 1.75


@dataclass(frozen=True)
class _Part:
    """One body part: its segment, the bone that stretches it, how its lathe axis lies."""

    name: str
    joint: str  #: segment (orientation) and origin
    child: str | None  #: the bone's other end; None for parts of fixed length (hands, feet)
    #: Rotation from lathe coordinates (axis +z along the bone) into the segment frame.
    lathe_to_segment: np.ndarray
    material: int
    label: int


_UP = np.eye(3)
_DOWN = np.diag([1.0, -1.0, -1.0])
#: Lathe +z onto segment +x (the foot), lathe +x onto segment -z.
_FORWARD = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])

PARTS: tuple[_Part, ...] = (
    _Part("torso", "humanoid_root", "vc7", _UP, SHIRT, BODY),
    _Part("neck", "vc7", "skullbase", _UP, SKIN, FACE),
    _Part("head", "skullbase", "skull_vertex", _UP, SKIN, FACE),
    *(
        part
        for side, hand_label in (("l", L_HAND), ("r", R_HAND))
        for part in (
            _Part(f"{side}_upper_arm", f"{side}_shoulder", f"{side}_elbow", _DOWN, SHIRT, BODY),
            _Part(f"{side}_forearm", f"{side}_elbow", f"{side}_wrist", _DOWN, SHIRT, BODY),
            _Part(f"{side}_hand", f"{side}_wrist", None, _DOWN, SKIN, hand_label),
            _Part(f"{side}_thigh", f"{side}_hip", f"{side}_knee", _DOWN, TROUSERS, BODY),
            _Part(f"{side}_shin", f"{side}_knee", f"{side}_ankle", _DOWN, TROUSERS, BODY),
            _Part(f"{side}_foot", f"{side}_ankle", None, _FORWARD, SHOES, BODY),
        )
    ),
)

#: Rows of a lathe: (t = fraction of the bone, extra = metres along the bone beyond t,
#: rx, ry = half sizes across (lathe x, y), cx = shift of the centre along lathe x).
_Rows = list[tuple[float, float, float, float, float]]


def _capsule_rows(r0: tuple[float, float], r1: tuple[float, float], n_along: int = 6, n_cap: int = 4) -> _Rows:
    """A tapered tube from radius r0 at the joint to r1 at the child, closed by half-ellipsoids.

    The tube's rings sit at fractions of the bone, so it stretches with the posed bone length.
    """
    rows: _Rows = []
    cap0, cap1 = 0.5 * sum(r0), 0.5 * sum(r1)
    for phi in np.linspace(np.pi / 2, 0.0, n_cap, endpoint=False):
        rows.append((0.0, -cap0 * np.sin(phi), r0[0] * np.cos(phi), r0[1] * np.cos(phi), 0.0))
    for t in np.linspace(0.0, 1.0, n_along + 1):
        rows.append((float(t), 0.0, r0[0] + (r1[0] - r0[0]) * t, r0[1] + (r1[1] - r0[1]) * t, 0.0))
    for phi in np.linspace(0.0, np.pi / 2, n_cap + 1)[1:]:
        rows.append((1.0, cap1 * np.sin(phi), r1[0] * np.cos(phi), r1[1] * np.cos(phi), 0.0))
    return rows


def _ellipsoid_rows(centre: float, half_length: float, rx: float, ry: float, cx: float = 0.0,
                    n: int = 12) -> _Rows:
    """A rigid ellipsoid along the lathe axis centred ``centre`` metres from the joint."""
    phis = np.linspace(-np.pi / 2, np.pi / 2, n + 1)
    return [(0.0, centre + half_length * np.sin(p), rx * np.cos(p), ry * np.cos(p), cx) for p in phis]


#: Torso profile of a reference person: t (fraction pelvis centre -> vc7), half depth (front-back),
#: half width (left-right), forward shift of the section's centre; metres.
_TORSO_PROFILE = (
    (-0.27, 0.015, 0.03, 0.0),
    (-0.25, 0.06, 0.10, 0.0),
    (-0.19, 0.095, 0.150, -0.005),
    (-0.06, 0.108, 0.168, -0.008),
    (0.10, 0.100, 0.158, 0.0),
    (0.30, 0.092, 0.140, 0.006),
    (0.50, 0.102, 0.150, 0.014),
    (0.68, 0.112, 0.168, 0.018),
    (0.84, 0.106, 0.186, 0.010),
    (0.94, 0.090, 0.176, 0.0),
    (1.00, 0.072, 0.130, -0.005),
    (1.04, 0.055, 0.070, -0.005),
    (1.06, 0.02, 0.02, -0.005),
)
#: Cross-section exponent of the torso (2 = ellipse; larger = boxier).
_TORSO_EXPONENT = 2.8

#: Limb radii at (joint, child) of a reference person: (rx, ry) in the lathe frame.
_LIMB_RADII = {
    "upper_arm": ((0.052, 0.050), (0.038, 0.036)),
    "forearm": ((0.038, 0.036), (0.028, 0.024)),
    "thigh": ((0.085, 0.080), (0.052, 0.050)),
    "shin": ((0.052, 0.050), (0.036, 0.034)),
    "neck": ((0.055, 0.058), (0.048, 0.050)),
}

#: Head ellipsoid of a reference person: half depth, half width, half height, forward shift.
_HEAD = (0.100, 0.078, 0.115, 0.018)


def _lathe(rows: _Rows, n_around: int, exponent: float = 2.0):
    """Rings of a surface of revolution: lathe-frame offsets, bone fractions and triangles.

    Returns ``offset`` (V, 3) metres, ``t`` (V,), ``theta`` (V,) radians and ``triangles``
    (F, 3); each ring has ``n_around + 1`` vertices (the seam is doubled so texture
    coordinates do not wrap inside a triangle).
    """
    rows_a = np.asarray(rows, dtype=np.float64)
    theta = np.linspace(0.0, 2 * np.pi, n_around + 1)
    c, s = np.cos(theta), np.sin(theta)
    power = 2.0 / exponent
    cs = np.sign(c) * np.abs(c) ** power
    ss = np.sign(s) * np.abs(s) ** power
    t, extra, rx, ry, cx = (rows_a[:, i][:, None] for i in range(5))
    x = cx + rx * cs[None, :]
    y = ry * ss[None, :]
    z = np.broadcast_to(extra, x.shape)
    offset = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    t_v = np.broadcast_to(t, x.shape).reshape(-1)
    theta_v = np.broadcast_to(theta[None, :], x.shape).reshape(-1)
    ring = n_around + 1
    r, j = np.meshgrid(np.arange(len(rows) - 1), np.arange(n_around), indexing="ij")
    a = (r * ring + j).reshape(-1)
    b, cc, d = a + 1, a + ring, a + ring + 1
    triangles = np.concatenate([np.stack([a, b, cc], 1), np.stack([b, d, cc], 1)])
    return offset, t_v, theta_v, triangles


@dataclass(frozen=True)
class BodyTemplate:
    """A subject's body mesh in segment coordinates, ready to be posed (:meth:`pose`).

    Per vertex: ``part`` (V,) index into PARTS, ``offset`` (V, 3) metres in the part's segment
    frame apart from the stretch along the bone, ``t`` (V,) fraction of the bone, ``normals``
    (V, 3) in the segment frame, ``texcoords`` (V, 2) metres on the surface. Per triangle:
    ``triangles`` (F, 3), ``material`` (F,), ``label`` (F,).
    """

    subject: Subject
    part: np.ndarray
    offset: np.ndarray
    t: np.ndarray
    normals: np.ndarray
    texcoords: np.ndarray
    triangles: np.ndarray
    material: np.ndarray
    label: np.ndarray
    materials: tuple[Material, ...]
    #: For each joint (JOINT_NAMES order), the largest distance from the joint to the surface
    #: of the parts that meet there (m): the body is at most this thick in front of the joint.
    joint_radius: np.ndarray

    def pose(self, joints: np.ndarray, orientations: np.ndarray) -> SurfaceMesh:
        """The mesh in world for joints (16, 3) metres and segment orientations (16, 3, 3)."""
        return pose_body(self, joints, orientations)


def _materials(subject: Subject) -> tuple[Material, ...]:
    """Clothing with a pattern chosen by the subject's texture seed, skin, hair and shoes."""
    rng = np.random.default_rng(subject.texture_seed)
    shirt = np.asarray(subject.shirt_rgb)
    trousers = np.asarray(subject.trousers_rgb)
    pattern = ("stripes", "checks", "blotches", "plain")[int(rng.integers(4))]
    # The second colour is a darker or lighter shade of the same hue, so it stays non-skin.
    shade = float(rng.choice([0.55, 1.45]))
    alt_shirt = tuple(float(c) for c in np.clip(shirt * shade, 0.0, 1.0))
    return (
        Material("shirt", tuple(subject.shirt_rgb), alt_shirt, pattern,
                 scale_m=float(rng.uniform(0.03, 0.08)), grain=0.10, ir_reflectivity=0.6,
                 seed=subject.texture_seed),
        Material("trousers", tuple(subject.trousers_rgb), tuple(float(c) for c in trousers * 0.75),
                 "blotches", scale_m=0.05, grain=0.15, ir_reflectivity=0.5,
                 seed=subject.texture_seed + 1),
        Material("skin", tuple(subject.skin_rgb), tuple(subject.skin_rgb), "plain", grain=0.04,
                 ir_reflectivity=0.55, seed=subject.texture_seed + 2),
        Material("hair", tuple(subject.hair_rgb), tuple(float(c) for c in np.asarray(subject.hair_rgb) * 0.6),
                 "blotches", scale_m=0.03, grain=0.2, ir_reflectivity=0.25,
                 seed=subject.texture_seed + 3),
        Material("shoes", (0.08, 0.07, 0.07), (0.2, 0.18, 0.16), "plain", grain=0.1,
                 ir_reflectivity=0.3, seed=subject.texture_seed + 4),
    )


#: Torso sections up to this fraction of pelvis -> vc7 are as wide as the subject's hips, from
#: the second on as its shoulders; the width factor blends linearly between them.
_HIP_SECTIONS, _SHOULDER_SECTIONS = 0.10, 0.68


def _torso_width_factor(subject: Subject, t: float) -> float:
    """Width factor of the torso section at ``t`` of a reference person (the subject's hip and
    shoulder builds: a broad-shouldered subject's chest widens, not its pelvis)."""
    blend = float(np.clip((t - _HIP_SECTIONS) / (_SHOULDER_SECTIONS - _HIP_SECTIONS), 0.0, 1.0))
    return (1.0 - blend) * subject.hip_build + blend * subject.shoulder_build


def build_body(subject: Subject) -> BodyTemplate:
    """The body mesh of ``subject`` (height and build scale the reference proportions, its
    trunk, arm, shoulders and hips ratios the bone lengths and the torso's widths)."""
    s = subject.height_m / _REFERENCE_HEIGHT
    w = s * subject.build
    bones = subject.bone_lengths()
    pieces = []
    joint_radius = np.zeros(len(JOINT_NAMES))

    def note(joint: str | None, radius: float) -> None:
        if joint is not None:
            i = JOINT_INDEX[joint]
            joint_radius[i] = max(joint_radius[i], radius)

    for index, part in enumerate(PARTS):
        kind = part.name[2:] if part.name[:2] in ("l_", "r_") else part.name
        exponent, n_around = 2.0, 16
        region = None
        if kind == "torso":
            widths = [_torso_width_factor(subject, t) for t, *_ in _TORSO_PROFILE]
            # a broader section is also a little deeper (depth grows as the root of the width)
            rows = [(t, 0.0, hd * s * np.sqrt(f * subject.build), hw * s * f, cx * w)
                    for (t, hd, hw, cx), f in zip(_TORSO_PROFILE, widths)]
            exponent, n_around = _TORSO_EXPONENT, 32
            length = bones["vc7"]
            hips = max(r[2] + abs(r[4]) for r in rows[2:5])
            shoulders = max(r[2] + abs(r[4]) for r in rows[-5:-1])
            # The hip and shoulder joints lie inside the torso's ends.
            for joint in (part.joint, "l_hip", "r_hip"):
                note(joint, hips)
            for joint in (part.child, "l_shoulder", "r_shoulder"):
                note(joint, shoulders)
            ref_radius = 0.14 * w
        elif kind == "head":
            a, b, c, cx = (v * s for v in _HEAD)
            length = bones["skull_vertex"]
            rows = _ellipsoid_rows(length - c, c, a, b, cx, n=14)
            n_around = 24
            note(part.joint, float(np.hypot(a + cx, length - c)))
            note(part.child, a + cx)
            ref_radius = b
            region = "head"
        elif kind == "hand":
            length = subject.hand_length_m
            rows = _ellipsoid_rows(0.45 * length, 0.55 * length, 0.045 * s, 0.016 * s, n=8)
            n_around = 12
            note(part.joint, 0.045 * s)
            ref_radius = 0.03 * s
        elif kind == "foot":
            length = subject.foot_length_m
            heel = 0.25 * length
            rows = _ellipsoid_rows(0.5 * length - heel, 0.5 * length, 0.04 * s, 0.048 * s,
                                   cx=0.045 * s, n=10)
            exponent, n_around = 3.0, 14
            note(part.joint, 0.08 * s)
            ref_radius = 0.045 * s
        else:
            r0, r1 = _LIMB_RADII[kind]
            r0 = (r0[0] * w, r0[1] * w)
            r1 = (r1[0] * w, r1[1] * w)
            length = bones[part.child]
            rows = _capsule_rows(r0, r1)
            note(part.joint, max(r0))
            note(part.child, max(r1))
            ref_radius = 0.5 * (max(r0) + max(r1))
        offset, t, theta, tris = _lathe(rows, n_around, exponent)
        material = np.full(len(tris), part.material)
        label = np.full(len(tris), part.label)
        if region == "head":
            material, offset = _hair(offset, tris, length - _HEAD[2] * s, _HEAD, s)
        # Texture coordinates: arc length around and distance along the bone (nominal length).
        along = offset[:, 2] + t * length
        texcoords = np.stack([theta * ref_radius, along], axis=1)
        # Positions at the nominal length give the normals; posing stretches the bone only a little.
        nominal = offset + np.outer(t * length, [0.0, 0.0, 1.0])
        normals = vertex_normals(nominal, tris)
        pieces.append((index, offset @ part.lathe_to_segment.T, t, normals @ part.lathe_to_segment.T,
                       texcoords, tris, material, label))

    v_start = np.cumsum([0] + [len(p[1]) for p in pieces])
    return BodyTemplate(
        subject=subject,
        part=np.concatenate([np.full(len(p[1]), p[0]) for p in pieces]),
        offset=np.concatenate([p[1] for p in pieces]),
        t=np.concatenate([p[2] for p in pieces]),
        normals=np.concatenate([p[3] for p in pieces]),
        texcoords=np.concatenate([p[4] for p in pieces]).astype(np.float32),
        triangles=np.concatenate([p[5] + v for p, v in zip(pieces, v_start)]).astype(np.uint32),
        material=np.concatenate([p[6] for p in pieces]).astype(np.int32),
        label=np.concatenate([p[7] for p in pieces]).astype(np.uint8),
        materials=_materials(subject),
        joint_radius=joint_radius,
    )


def _hair(offset: np.ndarray, triangles: np.ndarray, centre_z: float, head: tuple, s: float):
    """Hair on the back and top of the head ellipsoid: material per triangle, thickened offsets.

    ``offset`` (V, 3) lathe coordinates of the head (z up from the skull base, x forward).
    """
    a, b, c, cx = (v * s for v in head)
    n = np.stack([(offset[:, 0] - cx) / a, offset[:, 1] / b, (offset[:, 2] - centre_z) / c], 1)
    # Hairline: low at the back (down to the nape), high on the forehead.
    hair_v = (n[:, 2] > 0.30 + 0.35 * n[:, 0]) | ((n[:, 0] < -0.35) & (n[:, 2] > -0.55))
    thick = offset.copy()
    thick[hair_v] = np.column_stack([
        cx + (offset[hair_v, 0] - cx) * 1.12,
        offset[hair_v, 1] * 1.06,
        centre_z + (offset[hair_v, 2] - centre_z) * 1.06,
    ])
    hair_f = hair_v[triangles].sum(axis=1) >= 2
    return np.where(hair_f, HAIR, SKIN), thick


def segment_frames(template: BodyTemplate, joints: np.ndarray, orientations: np.ndarray):
    """Rotation (P, 3, 3), origin (P, 3) and bone length (P,) of every part for one pose.

    A part's frame is its segment's orientation turned by the least rotation that lays the
    segment's axis along the posed bone, so the twist about the bone is the orientation's.
    """
    idx = np.array([JOINT_INDEX[p.joint] for p in PARTS])
    has_child = np.array([p.child is not None for p in PARTS])
    child = np.array([JOINT_INDEX[p.child] if p.child else JOINT_INDEX[p.joint] for p in PARTS])
    rot = orientations[idx].astype(np.float64)
    origin = joints[idx].astype(np.float64)
    bone = joints[child] - origin
    length = np.linalg.norm(bone, axis=1)
    # Limbs hang along -z, torso, neck and head rise along +z of their segment.
    up = np.array([p.lathe_to_segment[2, 2] for p in PARTS])
    target = np.where(has_child[:, None], bone * up[:, None], rot[:, :, 2])
    swung = swing_to(rot, np.where(length[:, None] > 1e-9, target, rot[:, :, 2]))
    nominal = np.array([0.0 if p.child is None else 1.0 for p in PARTS])
    return swung, origin, np.where(has_child, length, 0.0) * nominal


def pose_body(template: BodyTemplate, joints: np.ndarray, orientations: np.ndarray) -> SurfaceMesh:
    """The body mesh in world for joints (16, 3) metres and orientations (16, 3, 3)."""
    rot, origin, length = segment_frames(template, joints, orientations)
    up = np.array([p.lathe_to_segment[2, 2] for p in PARTS])
    # Stretch along the segment's bone axis (+z or -z of the segment frame).
    local = template.offset.copy()
    local[:, 2] += template.t * (length * up)[template.part]
    r = rot[template.part]
    vertices = np.einsum("vij,vj->vi", r, local) + origin[template.part]
    normals = np.einsum("vij,vj->vi", r, template.normals)
    return SurfaceMesh(
        vertices=vertices.astype(np.float32),
        normals=normals.astype(np.float32),
        texcoords=template.texcoords,
        triangles=template.triangles,
        material=template.material,
        label=template.label,
        materials=template.materials,
    )

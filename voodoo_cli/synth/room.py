"""The room around the person: floor, walls, ceiling and some clutter, all textured; the chair.

The robot stands at the origin looking along +x. In the default set's cluttered room the person
moves in the free area in front of it (about 1.2 to 4.5 m ahead, up to 1.3 m to either side);
clutter stands behind and beside it. The wide set also has bare rooms (floor, walls and ceiling
only) and rooms with one box, made deeper and wider where its people go farther.
"""

from __future__ import annotations

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.synth.surface import Material, SurfaceMesh

BACKGROUND = 0

# Each box face: its normal axis and sign; the other two axes span it (texture u, v).
_FACES = ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0))


def _boxes(boxes: list[tuple[np.ndarray, np.ndarray, float, int]]) -> tuple[np.ndarray, ...]:
    """Vertices, normals, texcoords, triangles and materials of axis-aligned-then-yawed boxes.

    Each box: centre (3,), size (3,) metres, yaw (radians about z), material index. Faces do
    not share vertices so that each keeps its flat normal and its own texture projection.
    """
    corners_unit = []
    normals_unit = []
    uv_axes = []
    for axis, sign in _FACES:
        u_axis, v_axis = [a for a in range(3) if a != axis]
        quad = np.zeros((4, 3))
        quad[:, axis] = 0.5 * sign
        quad[:, u_axis] = [-0.5, 0.5, 0.5, -0.5]
        quad[:, v_axis] = [-0.5, -0.5, 0.5, 0.5]
        if sign < 0:
            quad = quad[::-1]
        corners_unit.append(quad)
        n = np.zeros(3)
        n[axis] = sign
        normals_unit.append(np.repeat(n[None], 4, axis=0))
        uv_axes.append((u_axis, v_axis))
    corners_unit = np.concatenate(corners_unit)  # (24, 3)
    normals_unit = np.concatenate(normals_unit)
    quad_tris = np.array([[0, 1, 2], [0, 2, 3]])
    face_tris = np.concatenate([quad_tris + 4 * f for f in range(6)])  # (12, 3)
    verts, norms, tcs, tris, mats = [], [], [], [], []
    for i, (centre, size, yaw, material) in enumerate(boxes):
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        local = corners_unit * size
        verts.append(local @ rot.T + centre)
        norms.append(normals_unit @ rot.T)
        tc = np.concatenate([
            np.stack([local[4 * f : 4 * f + 4, u] + centre[u], local[4 * f : 4 * f + 4, v] + centre[v]], 1)
            for f, (u, v) in enumerate(uv_axes)
        ])
        tcs.append(tc)
        tris.append(face_tris + 24 * i)
        mats.append(np.full(12, material))
    return (np.concatenate(verts), np.concatenate(norms), np.concatenate(tcs),
            np.concatenate(tris), np.concatenate(mats))


def _mesh(boxes, materials: tuple[Material, ...]) -> SurfaceMesh:
    v, n, tc, tris, mats = _boxes(boxes)
    return SurfaceMesh(
        vertices=v.astype(np.float32), normals=n.astype(np.float32), texcoords=tc.astype(np.float32),
        triangles=tris.astype(np.uint32), material=mats.astype(np.int32),
        label=np.full(len(tris), BACKGROUND, dtype=np.uint8), materials=materials,
    )


def _room_materials(rng: np.random.Generator) -> tuple[Material, ...]:
    wall = tuple(float(c) for c in rng.choice([[0.82, 0.82, 0.78], [0.70, 0.78, 0.80], [0.75, 0.80, 0.70]]))
    floor_pattern = str(rng.choice(["tiles", "blotches"]))
    seed = int(rng.integers(2**31))
    return (
        Material("floor", (0.42, 0.44, 0.48), (0.25, 0.26, 0.30), floor_pattern, scale_m=0.5,
                 grain=0.12, ir_reflectivity=0.35, seed=seed),
        Material("wall", wall, tuple(0.85 * c for c in wall), "blotches", scale_m=0.25, grain=0.10,
                 ir_reflectivity=0.7, seed=seed + 1),
        Material("ceiling", (0.9, 0.9, 0.9), (0.8, 0.8, 0.8), "tiles", scale_m=0.6, grain=0.05,
                 ir_reflectivity=0.7, seed=seed + 2),
        Material("cabinet", (0.55, 0.40, 0.26), (0.42, 0.30, 0.19), "planks", scale_m=0.12,
                 grain=0.1, ir_reflectivity=0.5, seed=seed + 3),
        Material("cardboard", (0.62, 0.48, 0.32), (0.45, 0.34, 0.22), "blotches", scale_m=0.08,
                 grain=0.15, ir_reflectivity=0.55, seed=seed + 4),
        Material("metal", (0.55, 0.57, 0.60), (0.35, 0.36, 0.38), "stripes", scale_m=0.05,
                 grain=0.06, ir_reflectivity=0.4, seed=seed + 5),
        Material("poster", (0.15, 0.35, 0.65), (0.90, 0.85, 0.20), "blotches", scale_m=0.1,
                 grain=0.05, ir_reflectivity=0.6, seed=seed + 6),
        Material("table", (0.85, 0.86, 0.84), (0.65, 0.66, 0.64), "checks", scale_m=0.15,
                 grain=0.06, ir_reflectivity=0.7, seed=seed + 7),
        Material("door", (0.30, 0.33, 0.40), (0.20, 0.22, 0.28), "planks", scale_m=0.2,
                 grain=0.08, ir_reflectivity=0.45, seed=seed + 8),
    )


FLOOR, WALL, CEILING, CABINET, CARDBOARD, METAL, POSTER, TABLE, DOOR = range(9)


#: Kinds of room: the cluttered office of the default set, bare (floor, walls and ceiling only),
#: or bare with one box somewhere.
ROOM_KINDS = ("cluttered", "bare", "one_box")

#: A box of a room: centre (3,), size (3,) metres, yaw (radians about z), material index.
Box = tuple[np.ndarray, np.ndarray, float, int]


def room_boxes(seed: int, kind: str = "cluttered", *, back_min_m: float = 0.0,
               half_width_min_m: float = 0.0, back_m: float | None = None
               ) -> tuple[tuple[Material, ...], list[list[Box]]]:
    """Materials and boxes of a room drawn from ``seed``, grouped by the object they make.

    The first group is the shell (floor, ceiling and walls; the cluttered room's door and poster
    are a group of their own); each further group is one piece of furniture (a table with its legs and the box on it is one).
    ``back_min_m`` and ``half_width_min_m`` make the room at least that deep (x of the wall the
    robot faces) and half as wide, for people farther away or farther to the side; at their
    default 0 a cluttered room is the default set's room, draw for draw. ``back_m`` puts the
    wall the robot faces at exactly that distance instead.
    """
    if kind not in ROOM_KINDS:
        raise VoodooError(f"unknown room kind {kind!r}: choose one of {', '.join(ROOM_KINDS)}")
    rng = np.random.default_rng(seed)
    materials = _room_materials(rng)
    back = max(float(rng.uniform(5.8, 6.6)), back_min_m)  # x of the wall the robot faces
    if back_m is not None:
        back = float(back_m)
    half_width = max(float(rng.uniform(3.0, 3.8)), half_width_min_m)
    height = 2.8
    t = 0.1  # wall thickness
    floor = (np.array([back / 2, 0.0, -t / 2]), np.array([back + 4.0, 2 * half_width + 1.0, t]), 0.0, FLOOR)
    ceiling = (np.array([back / 2, 0.0, height + t / 2]), np.array([back + 4.0, 2 * half_width + 1.0, t]),
               0.0, CEILING)
    walls = [
        (np.array([back + t / 2, 0.0, height / 2]), np.array([t, 2 * half_width, height]), 0.0, WALL),
        (np.array([back / 2, half_width + t / 2, height / 2]), np.array([back + 4.0, t, height]), 0.0, WALL),
        (np.array([back / 2, -half_width - t / 2, height / 2]), np.array([back + 4.0, t, height]), 0.0, WALL),
    ]
    if kind != "cluttered":
        groups = [[floor, ceiling, *walls]]
        if kind == "one_box":
            size = rng.uniform([0.4, 0.4, 0.4], [0.9, 1.2, 1.9])
            groups.append([(np.array([rng.uniform(2.0, back - 0.6), rng.uniform(-half_width + 0.6, half_width - 0.6),
                                      size[2] / 2]), size, float(rng.uniform(0, np.pi)),
                            int(rng.choice([CARDBOARD, METAL, CABINET])))])
        return materials, groups
    groups = [[floor, ceiling, *walls]]
    side = float(rng.choice([-1.0, 1.0]))
    # A cabinet against the back wall, a door and a poster on it.
    cab_y = side * float(rng.uniform(0.8, 2.0))
    groups.append([(np.array([back - 0.25, cab_y, 0.9]), np.array([0.5, 1.0, 1.8]), 0.0, CABINET)])
    door_y = -side * float(rng.uniform(1.0, 2.2))
    groups.append([(np.array([back - 0.02, door_y, 1.0]), np.array([0.04, 0.9, 2.0]), 0.0, DOOR),
                   (np.array([back - 0.01, cab_y - side * 1.3, 1.5]), np.array([0.02, 0.6, 0.8]), 0.0, POSTER)])
    # A table at one side with a box on it, some boxes on the floor at the other.
    tx, ty = float(rng.uniform(3.0, 4.5)), side * float(rng.uniform(1.7, 2.4))
    yaw = float(rng.uniform(-0.4, 0.4))
    table = [(np.array([tx, ty, 0.72]), np.array([0.8, 1.2, 0.04]), yaw, TABLE)]
    for dx, dy in ((-0.35, -0.5), (0.35, -0.5), (-0.35, 0.5), (0.35, 0.5)):
        c, s = np.cos(yaw), np.sin(yaw)
        table.append((np.array([tx + c * dx - s * dy, ty + s * dx + c * dy, 0.35]),
                      np.array([0.04, 0.04, 0.70]), yaw, METAL))
    table.append((np.array([tx, ty + 0.2, 0.86]), np.array([0.3, 0.4, 0.25]), yaw + 0.3, CARDBOARD))
    groups.append(table)
    for _ in range(int(rng.integers(2, 5))):
        size = rng.uniform([0.3, 0.3, 0.25], [0.7, 0.6, 0.8])
        groups.append([(np.array([rng.uniform(4.8, back - 0.5), -side * rng.uniform(1.6, half_width - 0.4),
                                  size[2] / 2]), size, float(rng.uniform(0, np.pi)),
                        int(rng.choice([CARDBOARD, METAL, CABINET])))])
    return materials, groups


def build_room(seed: int) -> SurfaceMesh:
    """A room of about 7 x 7 x 2.8 m with clutter; its size and layout drawn from ``seed``."""
    materials, groups = room_boxes(seed)
    return room_mesh(materials, groups)


def room_mesh(materials: tuple[Material, ...], groups: list[list[Box]]) -> SurfaceMesh:
    """The mesh of a room's boxes (:func:`room_boxes`)."""
    return _mesh([box for group in groups for box in group], materials)


def box_footprint_distance(box: Box, xy: np.ndarray) -> np.ndarray:
    """(N,) distance (m) on the floor plane from points ``xy`` (N, 2) to a box's footprint
    (0 inside)."""
    centre, size, yaw, _ = box
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(xy, dtype=float) - centre[:2]
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
    outside = np.maximum(np.abs(local) - 0.5 * size[:2], 0.0)
    return np.linalg.norm(outside, axis=1)


def clear_of(groups: list[list[Box]], xy: np.ndarray, clearance_m: float) -> list[list[Box]]:
    """The shell and the furniture groups none of whose boxes come within ``clearance_m`` of
    the floor points ``xy`` (N, 2) (where people stand and walk): nobody walks through a table."""
    return [groups[0]] + [g for g in groups[1:]
                          if all(box_footprint_distance(b, xy).min() > clearance_m for b in g)]


def build_chair(pose: np.ndarray, seed: int = 0) -> SurfaceMesh:
    """A chair whose seat top centre has the (4, 4) ``pose`` (x = where the seat faces, z up)."""
    rng = np.random.default_rng(seed)
    colour = tuple(float(c) for c in rng.choice([[0.2, 0.25, 0.35], [0.3, 0.3, 0.3], [0.15, 0.3, 0.2]]))
    materials = (
        Material("seat", colour, tuple(0.7 * c for c in colour), "checks", scale_m=0.04,
                 grain=0.1, ir_reflectivity=0.45, seed=seed),
        Material("frame", (0.5, 0.52, 0.55), (0.35, 0.36, 0.38), "plain", grain=0.05,
                 ir_reflectivity=0.4, seed=seed + 1),
    )
    seat_h = float(pose[2, 3])
    boxes = [(np.array([0.0, 0.0, -0.03]), np.array([0.46, 0.46, 0.06]), 0.0, 0),
             (np.array([-0.22, 0.0, 0.25]), np.array([0.04, 0.44, 0.45]), 0.0, 0)]
    for dx in (-0.2, 0.2):
        for dy in (-0.2, 0.2):
            boxes.append((np.array([dx, dy, -(seat_h + 0.06) / 2]),
                          np.array([0.03, 0.03, seat_h - 0.06]), 0.0, 1))
    mesh = _mesh(boxes, materials)
    rot, trans = pose[:3, :3], pose[:3, 3]
    return SurfaceMesh(
        vertices=(mesh.vertices @ rot.T + trans).astype(np.float32),
        normals=(mesh.normals @ rot.T).astype(np.float32),
        texcoords=mesh.texcoords, triangles=mesh.triangles, material=mesh.material,
        label=mesh.label, materials=materials,
    )

"""What rays hit: triangle meshes with materials, and the procedural textures of the materials.

A texture is evaluated per hit point from the texture coordinates (metres on the surface) that
the hit triangle's vertices carry, interpolated by the hit's barycentric coordinates. Body
vertices keep their texture coordinates while the body moves, so clothing patterns move with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: Patterns a material can carry (see :func:`albedo`).
PATTERNS = ("plain", "stripes", "checks", "blotches", "planks", "tiles")

#: Feature size of the fine surface grain: a few pixels at the person's distance, so that both
#: cameras of the stereo pair see the same texture rather than aliasing of their own.
GRAIN_M = 0.025


@dataclass(frozen=True)
class Material:
    """How a surface looks to the colour cameras and to the ToF camera."""

    name: str
    rgb: tuple[float, float, float]  #: base colour, linear 0..1
    alt_rgb: tuple[float, float, float]  #: second colour of the pattern
    pattern: str = "plain"  #: one of PATTERNS
    scale_m: float = 0.1  #: period or feature size of the pattern
    grain: float = 0.08  #: relative brightness variation of the fine surface grain
    ir_reflectivity: float = 0.5  #: reflectivity at the ToF camera's wavelength
    seed: int = 0  #: of the pattern's random parts


@dataclass(frozen=True)
class SurfaceMesh:
    """Triangles with per-vertex normals and texture coordinates, per-triangle material and label.

    ``vertices`` (N, 3) float32 metres in world, ``normals`` (N, 3) float32 unit vectors,
    ``texcoords`` (N, 2) float32 metres, ``triangles`` (M, 3) uint32 vertex indices,
    ``material`` (M,) int32 indices into ``materials``, ``label`` (M,) uint8 codes of
    ``render.SKIN_LABELS``.
    """

    vertices: np.ndarray
    normals: np.ndarray
    texcoords: np.ndarray
    triangles: np.ndarray
    material: np.ndarray
    label: np.ndarray
    materials: tuple[Material, ...]


def empty_mesh() -> SurfaceMesh:
    """A mesh without triangles (a scene without anybody in it)."""
    return SurfaceMesh(
        vertices=np.zeros((0, 3), np.float32), normals=np.zeros((0, 3), np.float32),
        texcoords=np.zeros((0, 2), np.float32), triangles=np.zeros((0, 3), np.uint32),
        material=np.zeros(0, np.int32), label=np.zeros(0, np.uint8), materials=(),
    )


def merge(meshes: list[SurfaceMesh]) -> SurfaceMesh:
    """One mesh holding all of ``meshes`` (their vertex and material indices shifted)."""
    v_offsets = np.cumsum([0] + [len(m.vertices) for m in meshes])
    m_offsets = np.cumsum([0] + [len(m.materials) for m in meshes])
    return SurfaceMesh(
        vertices=np.concatenate([m.vertices for m in meshes]).astype(np.float32),
        normals=np.concatenate([m.normals for m in meshes]).astype(np.float32),
        texcoords=np.concatenate([m.texcoords for m in meshes]).astype(np.float32),
        triangles=np.concatenate(
            [m.triangles.astype(np.uint32) + np.uint32(o) for m, o in zip(meshes, v_offsets)]
        ),
        material=np.concatenate([m.material.astype(np.int32) + o for m, o in zip(meshes, m_offsets)]),
        label=np.concatenate([m.label for m in meshes]).astype(np.uint8),
        materials=tuple(mat for m in meshes for mat in m.materials),
    )


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit normals (N, 3) of a mesh's vertices; (0, 0, 1) where undefined."""
    v = vertices[triangles]
    face = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normals = np.zeros_like(vertices, dtype=np.float64)
    for corner in range(3):
        np.add.at(normals, triangles[:, corner], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.where(length > 1e-12, normals / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])


@lru_cache(maxsize=256)
def _lattice(seed: int) -> np.ndarray:
    """A (256, 256) table of reproducible random values in [0, 1): the noise lattice of a seed."""
    return np.random.default_rng(seed & 0xFFFFFFFF).random((_LATTICE, _LATTICE), dtype=np.float32)


_LATTICE = 256


def _lattice_values(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """The lattice value at integer points (the lattice repeats every 256 units)."""
    return _lattice(seed)[ix.astype(np.int64) & (_LATTICE - 1), iy.astype(np.int64) & (_LATTICE - 1)]


def value_noise(uv: np.ndarray, seed: int) -> np.ndarray:
    """Smooth noise in [0, 1] of (P, 2) lattice coordinates (one feature per unit)."""
    cell = np.floor(uv)
    f = (uv - cell).astype(np.float32)
    f = f * f * (3.0 - 2.0 * f)
    ix, iy = cell[:, 0].astype(np.int64), cell[:, 1].astype(np.int64)
    a = _lattice_values(ix, iy, seed)
    b = _lattice_values(ix + 1, iy, seed)
    c = _lattice_values(ix, iy + 1, seed)
    d = _lattice_values(ix + 1, iy + 1, seed)
    top = a + (b - a) * f[:, 0]
    bottom = c + (d - c) * f[:, 0]
    return top + (bottom - top) * f[:, 1]


def _square_wave(x: np.ndarray, sharpness: float = 6.0) -> np.ndarray:
    """A period-1 wave in [0, 1] with soft edges (avoids aliasing stairs)."""
    return 0.5 + 0.5 * np.tanh(sharpness * np.sin(2.0 * np.pi * x))


def _pattern(material: Material, tc: np.ndarray) -> np.ndarray:
    """The pattern's mix factor (P,) in [0, 1] between ``rgb`` and ``alt_rgb`` at (P, 2) coords."""
    s = material.scale_m
    if material.pattern == "plain":
        return np.zeros(len(tc), dtype=np.float32)
    if material.pattern == "stripes":
        return _square_wave(tc[:, 1] / s)
    if material.pattern == "checks":
        return 0.6 * _square_wave(tc[:, 0] / s) + 0.4 * _square_wave(tc[:, 1] / s)
    if material.pattern == "blotches":
        n = 0.65 * value_noise(tc / s, material.seed) + 0.35 * value_noise(tc / (0.37 * s), material.seed + 1)
        return np.clip((n - 0.35) * 2.5, 0.0, 1.0)
    if material.pattern == "planks":
        row = np.floor(tc[:, 1] / s)
        tone = _lattice_values(row, np.zeros_like(row), material.seed)
        along = value_noise(np.stack([tc[:, 0] / (4 * s), tc[:, 1] / (0.15 * s)], axis=1), material.seed + 2)
        gap = (tc[:, 1] / s - row) < 0.04
        return np.where(gap, 1.0, 0.55 * tone + 0.35 * along)
    if material.pattern == "tiles":
        fx, fy = tc[:, 0] / s, tc[:, 1] / s
        grout = ((fx - np.floor(fx)) < 0.04) | ((fy - np.floor(fy)) < 0.04)
        tone = _lattice_values(np.floor(fx), np.floor(fy), material.seed)
        return np.where(grout, 1.0, 0.25 * tone)
    raise ValueError(f"unknown pattern {material.pattern!r}")


def albedo(materials: tuple[Material, ...], material_ids: np.ndarray, texcoords: np.ndarray) -> np.ndarray:
    """Surface colour (P, 3) float32 in 0..1 at hits of ``material_ids`` (P,) and (P, 2) coords."""
    out = np.empty((len(material_ids), 3), dtype=np.float32)
    for index in np.unique(material_ids):
        mat = materials[index]
        sel = material_ids == index
        tc = texcoords[sel].astype(np.float32)
        mix = _pattern(mat, tc)[:, None].astype(np.float32)
        colour = (1.0 - mix) * np.asarray(mat.rgb, np.float32) + mix * np.asarray(mat.alt_rgb, np.float32)
        grain = 1.0 + mat.grain * (2.0 * value_noise(tc / GRAIN_M, mat.seed + 7) - 1.0)
        out[sel] = np.clip(colour * grain[:, None], 0.0, 1.0)
    return out


def ir_reflectivity(materials: tuple[Material, ...], material_ids: np.ndarray) -> np.ndarray:
    """ToF reflectivity (P,) of hits of ``material_ids``."""
    table = np.array([m.ir_reflectivity for m in materials], dtype=np.float32)
    return table[material_ids]

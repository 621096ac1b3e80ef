"""The tracker's input: one array type per input kind of section IV-A, all in ``world``.

Every kind carries a weight per entry that says how accurate its sensor is (section IV-C);
the paper's defaults are 3D points 1.0, face 30, hands 20. Model points are named: the joints of
``voodoo_cli.skeleton.JOINT_NAMES`` or the H-Anim feature points below.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: H-Anim feature points that the skin-colour front-end measures (face centre, hand centres).
FACE_POINT = "sellion"
HAND_POINTS = {"l": "l_metacarpal_phalanx_3", "r": "r_metacarpal_phalanx_3"}


def _weights(weights: np.ndarray | float, n: int) -> np.ndarray:
    w = np.broadcast_to(np.asarray(weights, dtype=np.float64), (n,)).copy()
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite and non-negative")
    return w


def _points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p


@dataclass(frozen=True)
class FreePoints:
    """3D points that may or may not lie on the person (ToF, stereo): the tracker decides.

    ``points`` (N, 3) metres in world, ``weights`` (N,).
    """

    points: np.ndarray
    weights: np.ndarray
    source: str = ""

    @classmethod
    def make(cls, points, weights=1.0, source: str = "") -> "FreePoints":
        p = _points(points)
        return cls(p, _weights(weights, len(p)), source)


@dataclass(frozen=True)
class BodyPoints:
    """3D points known to lie on the person, on no particular limb. (N, 3) and (N,)."""

    points: np.ndarray
    weights: np.ndarray
    source: str = ""

    @classmethod
    def make(cls, points, weights=1.0, source: str = "") -> "BodyPoints":
        p = _points(points)
        return cls(p, _weights(weights, len(p)), source)


@dataclass(frozen=True)
class LimbPoints:
    """3D points known to lie on one named limb (for example stereo points of a hand blob)."""

    limb: str
    points: np.ndarray  #: (N, 3) metres in world
    weights: np.ndarray  #: (N,)
    source: str = ""

    @classmethod
    def make(cls, limb: str, points, weights=1.0, source: str = "") -> "LimbPoints":
        p = _points(points)
        return cls(limb, p, _weights(weights, len(p)), source)


@dataclass(frozen=True)
class PointRelations:
    """3D point-to-point relations: data point i belongs to the named model point i."""

    model_points: tuple[str, ...]  #: (N,) joint or feature point names
    points: np.ndarray  #: (N, 3) metres in world
    weights: np.ndarray  #: (N,)
    source: str = ""

    @classmethod
    def make(cls, model_points, points, weights=1.0, source: str = "") -> "PointRelations":
        p = _points(points)
        names = tuple(model_points)
        if len(names) != len(p):
            raise ValueError("one model point name per data point")
        return cls(names, p, _weights(weights, len(p)), source)


@dataclass(frozen=True)
class LineRelations:
    """2D point-to-line relations: the named model point i lies on the ray i.

    The ray of an image measurement runs from the camera centre ``origins[i]`` along the unit
    vector ``directions[i]`` (both in world).
    """

    model_points: tuple[str, ...]  #: (N,)
    origins: np.ndarray  #: (N, 3) metres
    directions: np.ndarray  #: (N, 3) unit vectors
    weights: np.ndarray  #: (N,)
    source: str = ""

    @classmethod
    def make(cls, model_points, origins, directions, weights=1.0, source: str = "") -> "LineRelations":
        o = _points(origins)
        d = _points(directions)
        norms = np.linalg.norm(d, axis=1, keepdims=True)
        if np.any(norms == 0):
            raise ValueError("ray directions must be non-zero")
        names = tuple(model_points)
        if not (len(names) == len(o) == len(d)):
            raise ValueError("one model point name, origin and direction per ray")
        return cls(names, o, d / norms, _weights(weights, len(o)), source)


@dataclass
class Measurements:
    """Everything one frame tells the tracker, several sources of each kind allowed.

    ``floor``: the floor plane found in the data, ``(normal (3,) unit and pointing up, offset
    metres)`` with the floor ``{p : normal . p = offset}`` and a point's height above it
    ``normal . p - offset``; None where none was found (then the floor is z = 0 of world).
    """

    stamp: float = 0.0
    free: list[FreePoints] = field(default_factory=list)
    body: list[BodyPoints] = field(default_factory=list)
    limb: list[LimbPoints] = field(default_factory=list)
    point_relations: list[PointRelations] = field(default_factory=list)
    line_relations: list[LineRelations] = field(default_factory=list)
    floor: tuple[np.ndarray, float] | None = None  # last: positional construction keeps its meaning

"""Foxglove's ``foxglove.SceneUpdate`` in its JSON encoding: the schema and the messages we write.

The schema is the official JSON schema of ``foxglove.SceneUpdate`` (foxglove/schemas,
``schemas/jsonschema/SceneUpdate.json``), built here from its shared parts (time, Vector3,
Quaternion, Pose, Color, Point3, the eight primitives) so that the file we embed in every
tracks.mcap is the same document without a 40 kB literal. The official schema has no
``required`` lists; Foxglove's own types treat every field as present, so the messages below fill
every field of every primitive they use.

A limb is drawn as its degenerate cylinder (paper section III-C), an elliptic frustum in the limb
frame: axis z, bottom ellipse (a0 along x, b0 along y) at z = 0, top ellipse (a1, b1) at
z = length (the convention of ``voodoo_cli.tracker.geometry``). A TriangleListPrimitive carries
the two ellipses exactly; CylinderPrimitive could only scale both ends by one factor.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from voodoo_cli.recording.frames import Transform
from voodoo_cli.tracker.model import frustum_mesh

#: The schema name Foxglove recognises, and the encodings of channel and schema.
SCENE_UPDATE_SCHEMA_NAME = "foxglove.SceneUpdate"
JSON_ENCODING = "json"
JSONSCHEMA_ENCODING = "jsonschema"

#: foxglove.LineType and foxglove.SceneEntityDeletionType values.
LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2
DELETE_MATCHING_ID, DELETE_ALL = 0, 1

#: Limb mesh colour (r, g, b, a); a lost limb is drawn in LOST_COLOR.
LIMB_COLOR = (0.25, 0.55, 0.95, 0.55)
LOST_COLOR = (0.95, 0.2, 0.15, 0.55)
SKELETON_COLOR = (1.0, 1.0, 1.0, 1.0)
#: Correspondence line colour by kind (paper IV-A input kinds plus the elastic bands).
KIND_COLORS = {
    "free": (0.6, 0.6, 0.6, 0.8),
    "body": (0.2, 0.8, 0.3, 0.9),
    "limb": (0.1, 0.9, 0.9, 0.9),
    "point": (1.0, 0.85, 0.1, 1.0),
    "line": (1.0, 0.4, 0.9, 1.0),
    "band": (1.0, 0.55, 0.0, 1.0),
}
OTHER_KIND_COLOR = (1.0, 1.0, 1.0, 0.8)


# --- the official schema, from its parts ------------------------------------------------------


def _object(title: str | None, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    schema: dict[str, Any] = {}
    if title is not None:
        schema["title"] = title
    schema["description"] = description
    schema["type"] = "object"
    schema["properties"] = properties
    return schema


def _typed(type_: str, description: str) -> dict[str, Any]:
    return {"type": type_, "description": description}


def _array(items: dict[str, Any], description: str) -> dict[str, Any]:
    return {"type": "array", "items": items, "description": description}


def _time(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": description,
    }


def _duration(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": description,
    }


def _vector3(description: str) -> dict[str, Any]:
    return _object(
        "foxglove.Vector3",
        description,
        {axis: _typed("number", f"{axis} coordinate length") for axis in "xyz"},
    )


def _point3(description: str) -> dict[str, Any]:
    return _object(
        "foxglove.Point3",
        description,
        {axis: _typed("number", f"{axis} coordinate position") for axis in "xyz"},
    )


def _quaternion() -> dict[str, Any]:
    return _object(
        "foxglove.Quaternion",
        "Quaternion denoting orientation in 3D space",
        {axis: _typed("number", f"{axis} value") for axis in "xyzw"},
    )


def _pose(description: str) -> dict[str, Any]:
    return _object(
        "foxglove.Pose",
        description,
        {
            "position": _vector3("Point denoting position in 3D space"),
            "orientation": _quaternion(),
        },
    )


def _color(description: str, title: str = "foxglove.Color") -> dict[str, Any]:
    names = {"r": "Red", "g": "Green", "b": "Blue", "a": "Alpha"}
    return _object(
        title,
        description,
        {c: _typed("number", f"{name} value between 0 and 1") for c, name in names.items()},
    )


def _indices() -> dict[str, Any]:
    return _array(
        {"type": "integer", "minimum": 0},
        "Indices into the `points` and `colors` attribute arrays; omitted or empty means "
        "[0, 1, ..., N-1].",
    )


def _enum(title: str, description: str, values: list[tuple[str, int, str]]) -> dict[str, Any]:
    return {
        "title": title,
        "description": description,
        "oneOf": [{"title": name, "const": value, "description": what} for name, value, what in values],
    }


def _primitives() -> dict[str, dict[str, Any]]:
    """The SceneEntity array fields and their primitive schemas, in the official order."""
    per_point_colors = _array(_color("A color in RGBA format"), "Per-point colors (same length as `points`)")
    return {
        "arrows": _object(
            "foxglove.ArrowPrimitive",
            "A primitive representing an arrow",
            {
                "pose": _pose("Position of the arrow's tail and orientation of the arrow (+x)"),
                "shaft_length": _typed("number", "Length of the arrow shaft"),
                "shaft_diameter": _typed("number", "Diameter of the arrow shaft"),
                "head_length": _typed("number", "Length of the arrow head"),
                "head_diameter": _typed("number", "Diameter of the arrow head"),
                "color": _color("Color of the arrow"),
            },
        ),
        "cubes": _object(
            "foxglove.CubePrimitive",
            "A primitive representing a cube or rectangular prism",
            {
                "pose": _pose("Position of the center of the cube and orientation of the cube"),
                "size": _vector3("Size of the cube along each axis"),
                "color": _color("Color of the cube"),
            },
        ),
        "spheres": _object(
            "foxglove.SpherePrimitive",
            "A primitive representing a sphere or ellipsoid",
            {
                "pose": _pose("Position of the center of the sphere and orientation of the sphere"),
                "size": _vector3("Size (diameter) of the sphere along each axis"),
                "color": _color("Color of the sphere"),
            },
        ),
        "cylinders": _object(
            "foxglove.CylinderPrimitive",
            "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
            {
                "pose": _pose("Position of the center of the cylinder; flat faces perpendicular to z"),
                "size": _vector3("Size of the cylinder's bounding box"),
                "bottom_scale": _typed("number", "0-1, ratio of the bottom face diameter (min z) to the bounding box"),
                "top_scale": _typed("number", "0-1, ratio of the top face diameter (max z) to the bounding box"),
                "color": _color("Color of the cylinder"),
            },
        ),
        "lines": _object(
            "foxglove.LinePrimitive",
            "A primitive representing a series of points connected by lines",
            {
                "type": _enum(
                    "foxglove.LineType",
                    "Drawing primitive to use for lines",
                    [
                        ("LINE_STRIP", LINE_STRIP, "Connected line segments: 0-1, 1-2, ..., (n-1)-n"),
                        ("LINE_LOOP", LINE_LOOP, "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0"),
                        ("LINE_LIST", LINE_LIST, "Individual line segments: 0-1, 2-3, 4-5, ..."),
                    ],
                ),
                "pose": _pose("Origin of lines relative to reference frame"),
                "thickness": _typed("number", "Line thickness"),
                "scale_invariant": _typed("boolean", "Whether `thickness` is in screen pixels (true) or world units (false)"),
                "points": _array(_point3("A point representing a position in 3D space"), "Points along the line"),
                "color": _color("Solid color for the whole line. One of `color` or `colors` must be provided."),
                "colors": per_point_colors,
                "indices": _indices(),
            },
        ),
        "triangles": _object(
            "foxglove.TriangleListPrimitive",
            "A primitive representing a set of triangles or a surface tiled by triangles",
            {
                "pose": _pose("Origin of triangles relative to reference frame"),
                "points": _array(
                    _point3("A point representing a position in 3D space"),
                    "Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)",
                ),
                "color": _color("Solid color for the whole shape. One of `color` or `colors` must be provided."),
                "colors": per_point_colors,
                "indices": _indices(),
            },
        ),
        "texts": _object(
            "foxglove.TextPrimitive",
            "A primitive representing a text label",
            {
                "pose": _pose("Position of the center of the text box and orientation of the text"),
                "billboard": _typed("boolean", "Whether the text respects `pose.orientation` (false) or faces the camera (true)"),
                "font_size": _typed("number", "Font size (height of one line of text)"),
                "scale_invariant": _typed("boolean", "Whether `font_size` is in screen pixels (true) or world units (false)"),
                "color": _color("Color of the text"),
                "text": _typed("string", "Text"),
            },
        ),
        "models": _object(
            "foxglove.ModelPrimitive",
            "A primitive representing a 3D model file loaded from an external URL or embedded data",
            {
                "pose": _pose("Origin of model relative to reference frame"),
                "scale": _vector3("Scale factor to apply to the model along each axis"),
                "color": _color("Solid color to use for the whole model if `override_color` is true."),
                "override_color": _typed("boolean", "Whether to use `color` instead of the model's materials"),
                "url": _typed("string", "URL pointing to model file. One of `url` or `data` should be provided."),
                "media_type": _typed("string", "Media type of embedded model (e.g. `model/gltf-binary`)"),
                "data": {
                    "type": "string",
                    "contentEncoding": "base64",
                    "description": "Embedded model. One of `url` or `data` should be provided.",
                },
            },
        ),
    }


def scene_update_schema() -> dict[str, Any]:
    """The official JSON schema of ``foxglove.SceneUpdate`` (a fresh dict on every call)."""
    names = {
        "arrows": "Arrow primitives",
        "cubes": "Cube primitives",
        "spheres": "Sphere primitives",
        "cylinders": "Cylinder primitives",
        "lines": "Line primitives",
        "triangles": "Triangle list primitives",
        "texts": "Text primitives",
        "models": "Model primitives",
    }
    entity_properties: dict[str, Any] = {
        "timestamp": _time("Timestamp of the entity"),
        "frame_id": _typed("string", "Frame of reference"),
        "id": _typed("string", "Identifier for the entity; replaces any prior entity on the topic with this id."),
        "lifetime": _duration("Time after `timestamp` to remove the entity; zero keeps it until replaced or deleted."),
        "frame_locked": _typed("boolean", "Whether the entity follows `frame_id` (true) or keeps its place in the fixed frame (false)"),
        "metadata": _array(
            _object(
                "foxglove.KeyValuePair",
                "A key with its associated value",
                {"key": _typed("string", "Key"), "value": _typed("string", "Value")},
            ),
            "Additional user-provided metadata associated with the entity. Keys must be unique.",
        ),
    }
    for field, primitive in _primitives().items():
        entity_properties[field] = _array(primitive, names[field])
    deletion = _object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        {
            "timestamp": _time("Only matching entities earlier than this timestamp are deleted."),
            "type": _enum(
                "foxglove.SceneEntityDeletionType",
                "Type of deletion action to perform",
                [
                    ("MATCHING_ID", DELETE_MATCHING_ID, "Delete the existing entity on the same topic that has the provided `id`"),
                    ("ALL", DELETE_ALL, "Delete all existing entities on the same topic"),
                ],
            ),
            "id": _typed("string", "Identifier which must match if `type` is `MATCHING_ID`."),
        },
    )
    entity = _object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene. An entity may be composed of multiple primitives which "
        "all share the same frame of reference.",
        entity_properties,
    )
    schema = _object(
        SCENE_UPDATE_SCHEMA_NAME,
        "An update to the entities displayed in a 3D scene",
        {
            "deletions": _array(deletion, "Scene entities to delete"),
            "entities": _array(entity, "Scene entities to add or replace"),
        },
    )
    schema["$comment"] = "Generated by https://github.com/foxglove/schemas"
    return schema


# --- messages ---------------------------------------------------------------------------------


def _time_msg(stamp_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _color_msg(rgba) -> dict[str, float]:
    r, g, b, a = (float(c) for c in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


#: Decimals (metres) of drawn points: 10 um is far below what a viewer shows, and short numbers
#: make the JSON several times faster to write and smaller. Poses keep full precision.
DRAW_DECIMALS = 5


def _points_msg(points: np.ndarray) -> list[dict[str, float]]:
    xyz = np.round(np.asarray(points, dtype=np.float64), DRAW_DECIMALS) + 0.0  # + 0.0: no "-0.0"
    return [{"x": x, "y": y, "z": z} for x, y, z in xyz.tolist()]


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices -> (N, 4) unit quaternions (x, y, z, w) with w >= 0."""
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    if not len(rotations):
        return np.zeros((0, 4))
    q = Rotation.from_matrix(rotations).as_quat()
    return np.where(q[:, 3:] < 0, -q, q)


def _identity_pose() -> dict[str, Any]:
    return {
        "position": {"x": 0.0, "y": 0.0, "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    }


def poses_msg(transforms: list[Transform]) -> list[dict[str, Any]]:
    """foxglove.Pose of each ``world <- child`` transform (one rotation conversion for all)."""
    q = quaternions(np.array([t.rotation for t in transforms])).tolist()
    out = []
    for t, (qx, qy, qz, qw) in zip(transforms, q):
        x, y, z = np.asarray(t.translation, dtype=np.float64).tolist()
        out.append(
            {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}
        )
    return out


def fair_subsample(kinds: np.ndarray, budget: int) -> np.ndarray:
    """Indices of at most ``budget`` entries, shared fairly between kinds (max-min fairness).

    A rare kind (a few elastic bands, a face relation) keeps all its entries while the
    thousands of free-point correspondences are thinned evenly. Returns sorted indices.
    """
    kinds = np.asarray(kinds)
    n = len(kinds)
    if n <= budget:
        return np.arange(n)
    labels, inverse, counts = np.unique(kinds, return_inverse=True, return_counts=True)
    quota = np.zeros(len(labels), dtype=np.int64)
    left = budget
    for rank, k in enumerate(np.argsort(counts)):
        share = left // (len(labels) - rank)
        quota[k] = min(counts[k], share)
        left -= quota[k]
    keep = []
    for k in range(len(labels)):
        members = np.flatnonzero(inverse == k)
        if quota[k]:
            keep.append(members[np.linspace(0, len(members) - 1, quota[k]).round().astype(np.int64)])
    return np.sort(np.concatenate(keep)) if keep else np.zeros(0, dtype=np.int64)


def _line_list(points: np.ndarray, rgba, thickness: float) -> dict[str, Any]:
    """A LINE_LIST primitive of one colour: ``points`` (2K, 3) world metres, pairs are segments."""
    return {
        "type": LINE_LIST,
        "pose": _identity_pose(),
        "thickness": thickness,
        "scale_invariant": True,
        "points": _points_msg(points),
        "color": _color_msg(rgba),
        "colors": [],
        "indices": [],
    }


def _entity(stamp_ns: int, entity_id: str, *, lines=(), triangles=(), metadata=()) -> dict[str, Any]:
    return {
        "timestamp": _time_msg(stamp_ns),
        "frame_id": "world",
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in metadata],
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": [],
        "lines": list(lines),
        "triangles": list(triangles),
        "texts": [],
        "models": [],
    }


@lru_cache(maxsize=256)
def _mesh_msg(shape: tuple[float, float, float, float, float], segments: int) -> tuple[list, list]:
    """JSON-ready vertices and indices of a frustum mesh (cached: a shape rarely changes)."""
    vertices, triangles = frustum_mesh(*shape, segments=segments)
    return _points_msg(vertices), triangles.reshape(-1).tolist()


def scene_update(
    stamp_ns: int,
    limb_poses: Mapping[str, Transform],
    limb_shapes: Mapping[str, tuple[float, float, float, float, float]],
    lost: Mapping[str, bool],
    joints: Mapping[str, np.ndarray],
    bones: tuple[tuple[str, str], ...],
    correspondences: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    max_lines: int,
    segments: int = 24,
) -> dict[str, Any]:
    """One foxglove.SceneUpdate (as a JSON-ready dict) of a tracked frame at ``stamp_ns``
    (integer nanoseconds), all in ``world``.

    Entities: ``limb/<name>`` (the frustum mesh of each limb with a pose and a shape, in the limb
    frame, placed by its pose), ``skeleton`` (a line per bone whose two joints are present) and
    ``correspondences`` (``data``/``model`` (M, 3) and ``kinds`` (M,) of the last ICP iteration,
    at most ``max_lines`` segments from data point to model point, one LINE_LIST per kind in
    its colour). The update first deletes every older entity, so a limb that disappears is not
    left behind.
    """
    entities = []
    names = [name for name in limb_poses if name in limb_shapes]
    poses = poses_msg([limb_poses[name] for name in names])
    for name, pose in zip(names, poses):
        points, indices = _mesh_msg(tuple(float(v) for v in limb_shapes[name]), segments)
        is_lost = bool(lost.get(name, False))
        mesh = {
            "pose": pose,
            "points": points,
            "color": _color_msg(LOST_COLOR if is_lost else LIMB_COLOR),
            "colors": [],
            "indices": indices,
        }
        metadata = [("lost", str(is_lost).lower())]
        entities.append(_entity(stamp_ns, f"limb/{name}", triangles=[mesh], metadata=metadata))
    segments_xyz = [np.stack([joints[p], joints[c]]) for p, c in bones if p in joints and c in joints]
    if segments_xyz:
        bones_list = _line_list(np.concatenate(segments_xyz), SKELETON_COLOR, 3.0)
        entities.append(_entity(stamp_ns, "skeleton", lines=[bones_list]))
    if correspondences is not None and len(correspondences[0]):
        data, model, kinds = correspondences
        keep = fair_subsample(kinds, max_lines)
        kept_kinds = np.asarray(kinds)[keep].astype(str)
        lines = []
        for kind in np.unique(kept_kinds):
            chosen = keep[kept_kinds == kind]
            pts = np.empty((2 * len(chosen), 3))
            pts[0::2] = np.asarray(data, dtype=np.float64)[chosen]
            pts[1::2] = np.asarray(model, dtype=np.float64)[chosen]
            lines.append(_line_list(pts, KIND_COLORS.get(kind, OTHER_KIND_COLOR), 1.0))
        metadata = [("kinds", ",".join(np.unique(kept_kinds)))]
        entities.append(_entity(stamp_ns, "correspondences", lines=lines, metadata=metadata))
    return {
        "deletions": [{"timestamp": _time_msg(stamp_ns), "type": DELETE_ALL, "id": ""}],
        "entities": entities,
    }

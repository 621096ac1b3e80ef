"""BVH motion capture files: the HIERARCHY, the MOTION channels, forward kinematics.

A joint has 3 (rotation) or 6 (position and rotation) channels in any order; its rotation is the
product of the elementary rotations in the order the channels list them (``Zrotation Xrotation
Yrotation`` gives Rz @ Rx @ Ry, degrees). A joint with position channels takes them as its
translation from the parent instead of its OFFSET (Bandai-Namco and CMU files repeat the OFFSET
there). ``End Site`` blocks become end sites of their joint.

:func:`to_world` converts the file's units and its Y-up axes to ``world`` (metres, z up): BVH
+Z (the usual facing direction) becomes +x, BVH +X becomes +y, BVH +Y becomes +z.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.motion import rot_x, rot_y, rot_z

_ROTATIONS = {"xrotation": rot_x, "yrotation": rot_y, "zrotation": rot_z}
_POSITIONS = {"xposition": 0, "yposition": 1, "zposition": 2}

#: Maps BVH axes to ``world``: world = BVH_TO_WORLD @ bvh (a proper rotation).
BVH_TO_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class BvhJoint:
    """One joint of the hierarchy; ``parent`` is an index into the clip's joints (-1 for a root)."""

    name: str
    parent: int
    offset: np.ndarray  # (3,) file units
    channels: tuple[str, ...]  # lower case, e.g. ("xposition", ..., "zrotation")
    first_channel: int  # column of the first channel in ``BvhClip.channels``


@dataclass(frozen=True)
class BvhClip:
    """A parsed BVH file: joints in file order (parents before children), channel data."""

    joints: tuple[BvhJoint, ...]
    end_sites: tuple[tuple[int, np.ndarray], ...]  # (joint index, (3,) offset) per End Site
    frame_time: float  # seconds
    channels: np.ndarray  # (T, C) file units and degrees

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def frame_count(self) -> int:
        return self.channels.shape[0]

    def index(self, name: str) -> int:
        """Index of the joint called ``name``."""
        for i, joint in enumerate(self.joints):
            if joint.name == name:
                return i
        raise KeyError(name)

    def end_site_of(self, joint: int) -> int | None:
        """Index into ``end_sites`` of the first End Site of ``joint``, None where it has none."""
        for k, (owner, _) in enumerate(self.end_sites):
            if owner == joint:
                return k
        return None

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Global joint poses in the file's frame and units, all frames at once.

        Returns ``positions`` (T, J, 3), ``rotations`` (T, J, 3, 3) (the joint frame in the file's
        frame) and ``end_site_positions`` (T, E, 3).
        """
        count = self.frame_count
        positions = np.empty((count, len(self.joints), 3))
        rotations = np.empty((count, len(self.joints), 3, 3))
        for j, joint in enumerate(self.joints):
            translation = np.broadcast_to(joint.offset, (count, 3)).copy()
            local = np.broadcast_to(np.eye(3), (count, 3, 3))
            for k, channel in enumerate(joint.channels):
                column = self.channels[:, joint.first_channel + k]
                if channel in _POSITIONS:
                    translation[:, _POSITIONS[channel]] = column
                else:
                    local = local @ _ROTATIONS[channel](np.radians(column))
            if joint.parent < 0:
                positions[:, j] = translation
                rotations[:, j] = local
            else:
                parent_rot = rotations[:, joint.parent]
                positions[:, j] = positions[:, joint.parent] + np.einsum(
                    "tij,tj->ti", parent_rot, translation
                )
                rotations[:, j] = parent_rot @ local
        ends = np.empty((count, len(self.end_sites), 3))
        for k, (owner, offset) in enumerate(self.end_sites):
            ends[:, k] = positions[:, owner] + rotations[:, owner] @ offset
        return positions, rotations, ends


def to_world(
    positions: np.ndarray, rotations: np.ndarray, unit_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (..., 3) in file units and rotations (..., 3, 3) of a Y-up file to ``world``.

    Returns metres and rotations of the same frames expressed in ``world`` axes.
    """
    return (
        unit_m * positions @ BVH_TO_WORLD.T,
        BVH_TO_WORLD @ rotations @ BVH_TO_WORLD.T,
    )


def read_bvh(path: Path) -> BvhClip:
    """Parse the BVH file at ``path``; a malformed file raises VoodooError naming it."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as error:
        raise VoodooError(f"cannot read BVH file {path}: {error.strerror}") from None
    try:
        return parse_bvh(text)
    except VoodooError as error:
        raise VoodooError(f"{path}: {error}") from None


def parse_bvh(text: str) -> BvhClip:
    """Parse BVH text (see the module docstring); raises VoodooError on malformed input."""
    head, sep, motion = text.partition("MOTION")
    if not sep:
        raise VoodooError("not a BVH file: no MOTION section")
    tokens = head.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise VoodooError("not a BVH file: it does not start with HIERARCHY")
    joints: list[BvhJoint] = []
    end_sites: list[tuple[int, np.ndarray]] = []
    stack: list[int] = []  # joint index per open brace; -2 marks an End Site block
    pos = 1
    channel_count = 0
    pending: tuple[str, int] | None = None  # (name, parent) of a joint whose brace is next
    try:
        while pos < len(tokens):
            word = tokens[pos]
            if word in ("ROOT", "JOINT"):
                parent = stack[-1] if stack else -1
                if word == "JOINT" and parent < 0:
                    raise VoodooError("JOINT outside a joint block")
                pending = (tokens[pos + 1], parent)
                pos += 2
            elif word == "End":
                if tokens[pos + 1] != "Site" or not stack or stack[-1] < 0:
                    raise VoodooError("End Site outside a joint block")
                pending = ("", -2)
                pos += 2
            elif word == "{":
                if pending is None:
                    raise VoodooError("'{' without ROOT, JOINT or End Site")
                name, parent = pending
                if parent == -2:
                    end_sites.append((stack[-1], np.zeros(3)))
                    stack.append(-2)
                else:
                    joints.append(BvhJoint(name, parent, np.zeros(3), (), channel_count))
                    stack.append(len(joints) - 1)
                pending = None
                pos += 1
            elif word == "}":
                stack.pop()
                pos += 1
            elif word == "OFFSET":
                offset = np.array([float(t) for t in tokens[pos + 1 : pos + 4]])
                if stack[-1] == -2:
                    end_sites[-1] = (end_sites[-1][0], offset)
                else:
                    j = stack[-1]
                    old = joints[j]
                    joints[j] = BvhJoint(old.name, old.parent, offset, old.channels,
                                         old.first_channel)
                pos += 4
            elif word == "CHANNELS":
                n = int(tokens[pos + 1])
                names = tuple(t.lower() for t in tokens[pos + 2 : pos + 2 + n])
                unknown = [c for c in names if c not in _ROTATIONS and c not in _POSITIONS]
                if unknown or len(names) != n:
                    raise VoodooError(f"bad CHANNELS line: {' '.join(tokens[pos:pos + 2 + n])}")
                j = stack[-1]
                joints[j] = BvhJoint(joints[j].name, joints[j].parent, joints[j].offset, names,
                                     channel_count)
                channel_count += n
                pos += 2 + n
            else:
                raise VoodooError(f"unexpected word {word!r} in HIERARCHY")
    except (IndexError, ValueError):
        raise VoodooError("truncated or malformed HIERARCHY") from None
    if stack or not joints:
        raise VoodooError("unbalanced braces or no joints in HIERARCHY")

    words = motion.split()
    try:
        if words[0] != "Frames:" or words[2:4] != ["Frame", "Time:"]:
            raise VoodooError("MOTION must start with 'Frames:' and 'Frame Time:'")
        frames = int(words[1])
        frame_time = float(words[4])
        values = np.array(words[5:], dtype=float)
    except (IndexError, ValueError):
        raise VoodooError("malformed MOTION header or values") from None
    if frame_time <= 0 or frames <= 0:
        raise VoodooError("MOTION needs a positive frame count and frame time")
    if values.size < frames * channel_count:
        raise VoodooError(
            f"MOTION holds {values.size} values, expected {frames} frames x {channel_count}"
            " channels"
        )
    data = values[: frames * channel_count].reshape(frames, channel_count)
    return BvhClip(tuple(joints), tuple(end_sites), frame_time, data)

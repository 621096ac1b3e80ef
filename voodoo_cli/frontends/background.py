"""The session's static background per depth pixel: who is the person, whatever the room.

A recording is processed in batch, so the whole of it can be used. Where the depth camera does
not move (its ``/tf_static`` pose is the same in every frame), each pixel sees the room most of
the time and the person only while they pass, stand or wave in front of it. Per pixel, the
background is the **farthest surface seen often enough**: of a subsample of the session's depth
frames (at most ``max_frames``, spread evenly: memory stays bounded), the farthest depth that at
least ``min_support`` of the frames (and ``min_support_frames``) agree on within the sensor's
noise. That is the free-space principle: a pixel that saw farther than a surface, often enough
that it was no noise, has seen through where that surface is now, so the surface moved and is
not the room. A person who stands still for most of the session is still in front of the wall
as long as the wall behind them showed in a few of the sampled frames.

A point of a frame in front of its pixel's background by more than ``sigmas`` times the
sensor's range noise at that depth (and with enough such neighbours: single noisy pixels are
no body) is one of the paper's "3D points on the human body"; every other point stays a free
point. Where the camera moves, there is no per-pixel background: everything stays free points.

The background's points also give the room's planes (``voodoo_cli.frontends.planes``), and of
them the floor: its height and tilt as the data show it, not assumed at z = 0.

What this cannot do: a person who never moves at all over the session, at every sampled frame
(a mannequin), is background to it; their points stay free points and only geometry finds them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import cv2
import numba
import numpy as np

from voodoo_cli.frontends.config import BackgroundConfig, FrontendConfig, TofConfig
from voodoo_cli.frontends.planes import Plane, find_planes, floor_plane
from voodoo_cli.frontends.sensor_model import tof_noise
from voodoo_cli.frontends.tof import TofView, depth_to_camera_points, ray_grid, valid_depth_mask
from voodoo_cli.recording import messages
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.frames import CameraModel, DepthImage, Transform
from voodoo_cli.recording.session import Session, world_poses

_ROW_BLOCK = 32  # rows sorted at a time: the sort's temporaries stay a fraction of the stack


@dataclass(frozen=True)
class BackgroundModel:
    """What the session shows of the room.

    ``static``: the depth camera kept its pose over the session. ``depth`` (H, W) float32
    background z of camera ``frame_id`` in metres (NaN: no surface seen often enough) and
    ``noise`` (H, W) float32 its range noise (1 sigma, metres); both None where the camera moves. ``world_from_camera`` its pose. ``frames``: depth frames sampled.
    ``floor``: the floor plane in world (normal up), from the background's points (the first
    frame's where the camera moves); None where none was found.
    """

    static: bool
    frame_id: str | None
    depth: np.ndarray | None
    noise: np.ndarray | None
    world_from_camera: Transform | None
    frames: int
    floor: Plane | None = None
    on_floor: np.ndarray | None = None  #: (H, W) bool: the background there is the floor (grow_floor_m)

    def applies(self, image: DepthImage, world_from_camera: Transform, config: BackgroundConfig) -> bool:
        """Whether the per-pixel background holds for ``image``: same camera, size and pose."""
        return (self.depth is not None and image.frame_id == self.frame_id
                and image.depth.shape == self.depth.shape
                and same_pose(world_from_camera, self.world_from_camera, config))

    def describe(self) -> str:
        """One line for the user: static or moving, what was found."""
        if not self.static:
            head = "sensor moving: no per-pixel background, all depth points stay free points"
        else:
            known = float(np.mean(np.isfinite(self.depth))) if self.depth is not None else 0.0
            head = f"sensor static: background of {known:.0%} of the depth pixels from {self.frames} frames"
        floor = "no floor plane found" if self.floor is None else (
            f"floor at {self.floor.offset / max(self.floor.normal[2], 1e-9):.3f} m, tilted "
            f"{np.degrees(np.arccos(np.clip(self.floor.normal[2], -1, 1))):.1f} deg")
        return f"{head}; {floor}"


def same_pose(a: Transform, b: Transform, config: BackgroundConfig) -> bool:
    """Whether two poses differ by less than ``static_translation_m`` and ``static_rotation_rad``."""
    shift = float(np.linalg.norm(a.translation - b.translation))
    cos_angle = (np.trace(a.rotation.T @ b.rotation) - 1.0) / 2.0
    angle = float(np.arccos(np.clip(cos_angle, -1.0, 1.0)))
    return shift <= config.static_translation_m and angle <= config.static_rotation_rad


def background_depth(stack: np.ndarray, tof: TofConfig, config: BackgroundConfig
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) float32 background depth and range noise of a (K, H, W) stack of depth frames
    (metres, NaN invalid).

    Per pixel, the farthest run of ``m`` sorted valid depths that spans at most twice ``sigmas``
    times the range noise at its near end, with ``m = max(min_support_frames, ceil(min_support *
    K))``, is the background surface; its depth is the median of the samples within ``sigmas``
    noise sigmas of it. Its noise is the larger of the sensor model's (:func:`tof_noise`) and
    the samples' own spread about it (1.4826 times their median absolute deviation): a dark or
    slanted surface returns less light and is noisier than the model's frontal target. NaN
    where no run exists.
    """
    k = stack.shape[0]
    m = max(config.min_support_frames, int(np.ceil(config.min_support * k)))
    height, width = stack.shape[1:]
    out = np.full((height, width), np.nan, dtype=np.float32)
    noise = np.full((height, width), np.nan, dtype=np.float32)
    if m > k:
        return out, noise
    for row in range(0, height, _ROW_BLOCK):
        block = np.sort(stack[:, row : row + _ROW_BLOCK], axis=0)  # NaN sorts last
        near, far = block[: k - m + 1], block[m - 1 :]
        with np.errstate(invalid="ignore"):
            run = (far - near) <= 2.0 * config.sigmas * tof_noise(near, tof)
        found = run.any(axis=0)
        last = (k - m) - np.argmax(run[::-1], axis=0)  # the farthest run's start
        surface = np.take_along_axis(block, (last + m // 2)[None], axis=0)[0]
        surface[~found] = np.nan
        # The farthest run sits at the far end of its surface's noise: its median is re-taken
        # over every sample of that surface (twice, the second around the first's answer). The
        # samples within a band of depths are a contiguous range of the sorted block.
        band = config.sigmas * tof_noise(surface, tof)
        for _ in range(2):
            with np.errstate(invalid="ignore"):
                inside = np.abs(block - surface) <= band
                first = np.sum(block < surface - band, axis=0)
            count = np.sum(inside, axis=0)
            surface = _sorted_quantile(block, first, count, 0.5)
        # their spread: 1.4826 times the median absolute deviation (1 sigma if Gaussian)
        deviation = np.sort(np.where(inside, np.abs(block - surface), np.nan), axis=0)
        spread = 1.4826 * _sorted_quantile(deviation, np.zeros_like(count), count, 0.5)
        out[row : row + _ROW_BLOCK] = surface
        noise[row : row + _ROW_BLOCK] = np.fmax(tof_noise(surface, tof), spread)
    return out, noise


def _sorted_quantile(block: np.ndarray, first: np.ndarray, count: np.ndarray, q: float) -> np.ndarray:
    """(H', W) the ``q`` quantile (linear between ranks, as numpy's) of the ``count`` (H', W)
    samples from index ``first`` (H', W) on of the (K, H', W) ``block`` sorted along K; NaN
    where there are none."""
    position = first + q * np.maximum(count - 1, 0)
    low = np.minimum(np.floor(position).astype(np.int64), block.shape[0] - 1)
    high = np.minimum(low + 1, block.shape[0] - 1)
    share = (position - low)[None]
    lower = np.take_along_axis(block, low[None], axis=0)
    upper = np.take_along_axis(block, high[None], axis=0)
    value = lower + share * (np.where(share > 0, upper, lower) - lower)
    return np.where(count > 0, value[0], np.nan)


def foreground_mask(depth: np.ndarray, valid: np.ndarray, background: np.ndarray, noise: np.ndarray,
                    config: BackgroundConfig) -> np.ndarray:
    """(H, W) bool: valid pixels more than ``sigmas`` times the background's range ``noise`` in
    front of it, with at least ``min_neighbours`` such neighbours of 8.

    ``depth`` (H, W) metres, ``valid`` (H, W) bool its usable pixels, ``background`` and
    ``noise`` (H, W) metres (NaN: unknown, never foreground).
    """
    with np.errstate(invalid="ignore"):
        ahead = valid & (depth < background - config.sigmas * noise)
    if config.min_neighbours <= 0:
        return ahead
    mask = ahead.astype(np.uint8)
    neighbours = cv2.filter2D(mask, -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    return ahead & (neighbours - mask >= config.min_neighbours)


def surface_breaks(depth: np.ndarray, valid: np.ndarray, tof: TofConfig) -> np.ndarray:
    """(H, W) bool: valid pixels with a 4-neighbour off their surface (the ToF flying-pixel test's
    step, ``|dz| > max(edge_min_m, edge_relative * z)``) or invalid: where one surface ends."""
    z = np.where(valid, depth, np.nan).astype(np.float64)
    breaks = ~valid.copy()
    with np.errstate(invalid="ignore"):
        for axis in (0, 1):
            a = z[:-1] if axis == 0 else z[:, :-1]
            b = z[1:] if axis == 0 else z[:, 1:]
            step = ~(np.abs(a - b) <= np.maximum(tof.edge_min_m, tof.edge_relative * np.fmin(a, b)))
            if axis == 0:
                breaks[:-1] |= step
                breaks[1:] |= step
            else:
                breaks[:, :-1] |= step
                breaks[:, 1:] |= step
    return breaks


def plane_heights(plane: Plane, depth: np.ndarray, camera: CameraModel, world_from_camera: Transform
                  ) -> np.ndarray:
    """(H, W) signed distance, metres, of every pixel's point of ``depth`` (H, W) from ``plane``
    (NaN: no depth)."""
    # n . (R c + t) - d with c = z (x, y, 1): a plane in the camera frame, no world points
    normal = world_from_camera.rotation.T @ plane.normal
    offset = plane.offset - plane.normal @ world_from_camera.translation
    rays = ray_grid(camera, depth.shape)
    return depth * (rays[..., 0] * normal[0] + rays[..., 1] * normal[1] + normal[2]) - offset


def grow_candidates_reference(image: DepthImage, world_from_camera: Transform, valid: np.ndarray,
                              seeds: np.ndarray, background: BackgroundModel, tof: TofConfig,
                              config: BackgroundConfig) -> np.ndarray:
    """(H, W) bool: the pixels :func:`grow_foreground` joins into surfaces (valid, on no depth
    break, above the floor and not on its background): the numpy reference of
    :func:`grow_candidates`."""
    candidates = valid & ~surface_breaks(image.depth, valid, tof)
    if background.floor is not None:
        with np.errstate(invalid="ignore"):
            candidates &= plane_heights(background.floor, image.depth, image.camera,
                                        world_from_camera) > config.grow_floor_m
        # the floor's noisy far end, by its denoised background, where it shows now
        candidates &= ~(background.on_floor & ~seeds)
    return candidates


def grow_candidates(image: DepthImage, world_from_camera: Transform, valid: np.ndarray,
                    seeds: np.ndarray, background: BackgroundModel, tof: TofConfig,
                    config: BackgroundConfig) -> np.ndarray:
    """:func:`grow_candidates_reference` in one compiled pass (the same pixels: the same
    float64 arithmetic in the same order)."""
    floor = background.floor
    if floor is None:
        normal, offset, on_floor = np.zeros(3), 0.0, np.zeros((0, 0), dtype=np.bool_)
    else:  # plane_heights' plane in the camera frame
        normal = world_from_camera.rotation.T @ floor.normal
        offset = float(floor.offset - floor.normal @ world_from_camera.translation)
        on_floor = np.ascontiguousarray(background.on_floor, dtype=np.bool_)
    depth = np.ascontiguousarray(image.depth)
    return _grow_candidates(depth, np.ascontiguousarray(valid, dtype=np.bool_),
                            np.ascontiguousarray(seeds, dtype=np.bool_), float(tof.edge_min_m),
                            float(tof.edge_relative), ray_grid(image.camera, depth.shape),
                            np.ascontiguousarray(normal, dtype=np.float64), offset,
                            float(config.grow_floor_m), floor is not None, on_floor)


@numba.njit(cache=True, nogil=True)
def _step(a, b, edge_min, edge_relative):
    """surface_breaks' test of two neighbours' depths (NaN: no return): off one surface."""
    if a != a or b != b:
        return True
    return not (abs(a - b) <= max(edge_min, edge_relative * min(a, b)))


@numba.njit(cache=True, nogil=True)
def _grow_candidates(depth, valid, seeds, edge_min, edge_relative, rays, normal, offset, floor_m,
                     with_floor, on_floor):
    height, width = depth.shape
    z = np.empty((height, width))
    for r in range(height):
        for c in range(width):
            z[r, c] = np.float64(depth[r, c]) if valid[r, c] else np.nan
    keep = np.empty((height, width), dtype=np.bool_)
    for r in range(height):
        for c in range(width):
            keep[r, c] = valid[r, c]
    for r in range(height - 1):
        for c in range(width):
            if _step(z[r, c], z[r + 1, c], edge_min, edge_relative):
                keep[r, c] = False
                keep[r + 1, c] = False
    for r in range(height):
        for c in range(width - 1):
            if _step(z[r, c], z[r, c + 1], edge_min, edge_relative):
                keep[r, c] = False
                keep[r, c + 1] = False
    if with_floor:
        for r in range(height):
            for c in range(width):
                if not keep[r, c]:
                    continue
                above = np.float64(depth[r, c]) * ((rays[r, c, 0] * normal[0] + rays[r, c, 1] * normal[1])
                                                   + normal[2]) - offset
                keep[r, c] = above > floor_m and not (on_floor[r, c] and not seeds[r, c])
    return keep


def grow_foreground(image: DepthImage, world_from_camera: Transform, valid: np.ndarray, seeds: np.ndarray,
                    background: BackgroundModel, tof: TofConfig, config: BackgroundConfig) -> np.ndarray:
    """(H, W) bool: ``seeds`` (the moving foreground) and every surface they are part of.

    A person who stands still while their arms move is background where they stand, but their
    torso is one surface with their moving arms. Surfaces are the connected regions of valid
    pixels between depth breaks (:func:`surface_breaks`), without the pixels on the room's
    floor (up to ``grow_floor_m`` above it), where a person always touches the room; a surface
    holding at least ``grow_min_seeds`` seed pixels, and at least ``grow_min_share`` of its own
    pixels (a wall with a few noisy pixels in front of its background is no person), joins them. A person leaning on a wall or a
    cabinet would take it along (walls found as planes cannot be told from a still person's
    front, which is as flat within the noise).
    """
    candidates = grow_candidates(image, world_from_camera, valid, seeds, background, tof, config)
    # seeds on a depth break are no bridge: a silhouette's rim would join the person to the wall
    count, regions = cv2.connectedComponents(candidates.view(np.uint8), connectivity=4)
    held_seeds = np.bincount(regions[seeds & candidates], minlength=count)
    held = (held_seeds >= config.grow_min_seeds) & (
        held_seeds >= config.grow_min_share * np.bincount(regions.ravel(), minlength=count))
    held[0] = False
    return seeds | (held[regions] & candidates)


def tof_view(image: DepthImage, world_from_camera: Transform, config: FrontendConfig,
             background: BackgroundModel | None) -> TofView:
    """One ToF image's valid pixels and, where the background model applies to it, which of
    them are foreground."""
    valid = valid_depth_mask(image.depth, config.tof)
    foreground = None
    if background is not None and background.applies(image, world_from_camera, config.background):
        foreground = foreground_mask(image.depth, valid, background.depth, background.noise,
                                     config.background)
        if config.background.grow_min_seeds > 0:
            foreground = grow_foreground(image, world_from_camera, valid, foreground, background,
                                         config.tof, config.background)
    return TofView(image, world_from_camera, valid, foreground)


def _world_cloud(image: DepthImage, pose: Transform, depth: np.ndarray, tof: TofConfig) -> np.ndarray:
    mask = np.isfinite(depth) & (depth >= tof.min_range_m) & (depth <= tof.max_range_m)
    return pose.apply(depth_to_camera_points(depth, image.camera, mask))


def build_background(frames: Iterable[tuple[DepthImage, Transform]], total: int | None,
                     config: FrontendConfig) -> BackgroundModel | None:
    """The background model of a session's depth frames ``(image, world <- camera)`` in order.

    ``total``: how many there are (for an even subsample of at most ``max_frames``; None: every
    frame is a candidate, the first ``max_frames`` kept). Every frame's pose is compared with the
    first's; one that differs makes the sensor moving (no per-pixel background; the floor from
    the first frame). None without any frame.
    """
    bg = config.background
    stride = max(1, int(np.ceil(total / bg.max_frames))) if total else 1
    samples: list[np.ndarray] = []
    first: tuple[DepthImage, Transform] | None = None
    static = True
    for index, (image, pose) in enumerate(frames):
        if first is None:
            first = (image, pose)
        elif static and not (image.frame_id == first[0].frame_id and image.depth.shape == first[0].depth.shape
                             and same_pose(pose, first[1], bg)):
            static = False
            samples = []
        if static and index % stride == 0 and len(samples) < bg.max_frames:
            samples.append(np.where(valid_depth_mask(image.depth, config.tof), image.depth, np.nan)
                           .astype(np.float32))
    if first is None:
        return None
    image, pose = first
    if static:
        depth, noise = background_depth(np.stack(samples), config.tof, bg)
        cloud = _world_cloud(image, pose, depth, config.tof)
    else:
        depth = noise = None
        cloud = _world_cloud(image, pose, np.where(valid_depth_mask(image.depth, config.tof),
                                                   image.depth, np.nan), config.tof)
    floor = floor_plane(find_planes(cloud, bg), pose.translation, bg)
    on_floor = None
    if floor is not None and depth is not None:
        with np.errstate(invalid="ignore"):
            on_floor = plane_heights(floor, depth, image.camera, pose) <= bg.grow_floor_m
    return BackgroundModel(
        static=static, frame_id=image.frame_id, depth=depth, noise=noise,
        world_from_camera=pose if static else None, frames=len(samples) if static else 0,
        floor=floor, on_floor=on_floor,
    )


def _depth_only(recording: RecordingConfig) -> RecordingConfig:
    """The recording settings with every stream but the depth camera (and its poses) switched off."""
    return dataclasses.replace(recording, left_topic="", right_topic="", ground_truth_topic="",
                               external_topic="")


def session_background(path: Path, recording: RecordingConfig, config: FrontendConfig
                       ) -> BackgroundModel | None:
    """The background model of the session at ``path`` from one pass over its depth messages
    only (stereo images are skipped undecoded). None where it has no depth camera."""
    session = Session.open(Path(path), _depth_only(recording))
    if "depth" not in session.roles:
        return None
    topic = session.roles["depth"]
    total = next((t.count for t in session.topics if t.name == topic), None)
    frames = ((f.depth, f.world_from_camera[f.depth.frame_id]) for f in session.frames()
              if f.depth is not None and f.depth.frame_id in f.world_from_camera)
    return build_background(frames, total, config)


def sensor_motion(session: Session, config: BackgroundConfig) -> str:
    """``voodoo info``'s line on the cameras' poses over the whole session (its ``/tf_static``
    messages only): static, moving (which cameras), or unknown without poses."""
    topic = session.roles.get("tf_static")
    cameras = {c.frame_id for c in session.cameras.values()}
    if topic is None or not cameras:
        return "sensor: unknown (no cameras with poses in /tf_static)"
    edges: dict[str, tuple[str, Transform]] = {}
    first: dict[str, Transform] = {}
    moved: set[str] = set()
    for raw in session.messages([topic]):
        for parent, child, transform in messages.transforms(raw.message):
            edges[child] = (parent, transform)
        for frame_id, pose in world_poses(edges).items():
            if frame_id in cameras:
                first.setdefault(frame_id, pose)
                if not same_pose(pose, first[frame_id], config):
                    moved.add(frame_id)
    if moved:
        return (f"sensor: moving ({', '.join(sorted(moved))} change pose over the session): no "
                "background model, people are found by geometry alone")
    return "sensor: static (camera poses constant over the session): background model and floor from the data"

"""Ray casting of one frame: the ToF depth image with its faults and the stereo colour images.

ToF: one ray per pixel; where a pixel's 3 x 3 neighbourhood spans a depth edge, the pixel is
cast again with ``edge_subsamples``^2 sub-rays whose returns mix as the sensor mixes them: phasors
of amplitude ``reflectivity * cos(incidence) / range^2`` and phase ``2 pi range / R`` (R the
unambiguous range) add up, so a pixel that sees foreground and background measures a range in
between (a flying pixel) while a pixel on a flat surface measures its true range (phases are
taken about the mean range: no wrap-around, beyond R nothing returns). Then range
noise of std ``noise_at_2m / sqrt(amplitude)`` and no return where the amplitude is too low,
outside the range, or at random. Depth is written as z in whole millimetres.

Stereo: one ray per pixel; colour = texture albedo x (ambient + two directional lights) with
normals interpolated over the triangle, then optical blur and sensor noise, in 8 bit.

Speed: the room does not move, so a :class:`Renderer` renders it once per camera; per frame only
the rays in the body's bounding rectangle (grown by the reach of sub-rays and edge tests) are
cast against the body, and pixels where the body is nearer than the room are redone. Outside
that rectangle no ray can see the body, so the result equals casting everything every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d

from voodoo_cli.recording.frames import ColorImage, DepthImage, Frame
from voodoo_cli.synth.cameras import Camera, SensorHead
from voodoo_cli.synth.config import StereoConfig, SynthConfig, ToFConfig
from voodoo_cli.synth.surface import SurfaceMesh, albedo, ir_reflectivity

SKIN_LABELS = {0: "background", 1: "body", 2: "face", 3: "l_hand", 4: "r_hand"}

#: Reflectivity of the target that ``ToFConfig.noise_at_2m_m`` and ``min_amplitude`` refer to.
REFERENCE_REFLECTIVITY = 0.5

#: Lights of the colour images: ambient level, and (direction towards the light, strength).
AMBIENT = 0.32
LIGHTS = (
    (np.array([-0.35, 0.25, 1.0]) / np.linalg.norm([-0.35, 0.25, 1.0]), 0.55),  # ceiling
    (np.array([-1.0, -0.4, 0.3]) / np.linalg.norm([-1.0, -0.4, 0.3]), 0.25),  # window behind the robot
)
#: Luma weights of a mono8 image.
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)
#: Pixels by which a body's projected bounding rectangle grows: sub-rays reach half a pixel
#: out, the edge test one pixel.
_RECT_MARGIN = 3


@dataclass
class RenderedFrame:
    """One rendered time step with what the images really show.

    ``frame`` is what the reader yields for this stamp (depth NaN = no return, RGB uint8, a mono8
    right image repeated into three channels, cameras, world_from_camera, ground truth).
    ``tof_true_depth`` (124, 160) float32 z in metres without faults (NaN where nothing is hit),
    ``tof_labels`` (124, 160) and ``left_labels`` (240, 320) uint8 SKIN_LABELS codes of what
    each pixel's centre ray hits. ``left_labels`` is None where the stereo pair was not rendered
    (sessions whose stereo runs at a lower rate than the ToF camera).
    """

    stamp: float
    frame: Frame
    tof_true_depth: np.ndarray
    tof_labels: np.ndarray
    left_labels: np.ndarray | None


@dataclass(frozen=True)
class Hits:
    """First hits of (P,) rays: ``t`` along the ray (inf = miss), ``triangle`` (-1 = miss),
    barycentric ``uv`` (P, 2) of the hit within its triangle."""

    t: np.ndarray
    triangle: np.ndarray
    uv: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.triangle >= 0


class Scene:
    """One mesh in an Open3D ray-casting scene, and what its surface looks like at hits."""

    def __init__(self, mesh: SurfaceMesh, threads: int = 1):
        self.mesh = mesh
        self.threads = threads
        self._scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
        if len(mesh.triangles):
            self._scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(mesh.triangles, dtype=np.uint32)),
            )
        attributes = np.hstack([mesh.normals, mesh.texcoords]).astype(np.float32)
        #: (F, 15): the three corners' normal and texture coordinates of every triangle.
        self._corners = attributes[mesh.triangles].reshape(len(mesh.triangles), 15)
        self._reflectivity = ir_reflectivity(mesh.materials, mesh.material) if len(mesh.triangles) else None

    def cast(self, origin: np.ndarray, directions: np.ndarray) -> Hits:
        """Cast rays from ``origin`` (3,) along ``directions`` (P, 3) (t in their units)."""
        p = len(directions)
        if not len(self.mesh.triangles) or p == 0:
            return Hits(np.full(p, np.inf, np.float32), np.full(p, -1, np.int64), np.zeros((p, 2), np.float32))
        rays = np.empty((p, 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = directions
        out = self._scene.cast_rays(o3d.core.Tensor(rays), nthreads=self.threads)
        t = out["t_hit"].numpy()
        triangle = out["primitive_ids"].numpy().astype(np.int64)
        triangle[~np.isfinite(t)] = -1
        return Hits(t, triangle, out["primitive_uvs"].numpy())

    def surface_at(self, triangle: np.ndarray, uv: np.ndarray, directions: np.ndarray):
        """Unit normals (P, 3), turned towards the rays ``directions`` (P, 3), and texture
        coordinates (P, 2) at hits on ``triangle`` (P,) with barycentrics ``uv`` (P, 2)."""
        c = np.take(self._corners, triangle, axis=0)
        u, v = uv[:, 0:1], uv[:, 1:2]
        attr = c[:, 0:5] + u * (c[:, 5:10] - c[:, 0:5]) + v * (c[:, 10:15] - c[:, 0:5])
        n = attr[:, :3]
        n /= np.maximum(np.sqrt(np.einsum("pc,pc->p", n, n))[:, None], 1e-9)
        facing = np.einsum("pc,pc->p", n, directions) > 0.0
        n[facing] *= -1.0
        return n, attr[:, 3:]

    def labels(self, triangle: np.ndarray) -> np.ndarray:
        """SKIN_LABELS codes (P,) of hit triangles (P,)."""
        return self.mesh.label[triangle]

    def colour(self, triangle: np.ndarray, uv: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Noise-free colour (P, 3) float32 in grey levels 0..255 of hits seen along directions."""
        n, texcoords = self.surface_at(triangle, uv, directions)
        base = albedo(self.mesh.materials, self.mesh.material[triangle], texcoords)
        shade = np.full(len(triangle), AMBIENT, dtype=np.float32)
        for direction, strength in LIGHTS:
            shade += strength * np.clip(n @ direction.astype(np.float32), 0.0, None)
        return base * (255.0 * shade)[:, None]

    def returns(self, hits: Hits, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ToF range (P,) metres along the rays and amplitude (P,) relative to the reference
        target at 2 m, of hits (every entry of ``hits`` must be a hit)."""
        length = np.sqrt(np.einsum("pc,pc->p", directions, directions))
        unit = directions / length[:, None]
        r = hits.t * length
        n, _ = self.surface_at(hits.triangle, hits.uv, unit)
        cos = np.abs(np.einsum("pc,pc->p", n, unit))
        rho = self._reflectivity[hits.triangle]
        amp = (rho / REFERENCE_REFLECTIVITY) * cos * (2.0 / np.maximum(r, 1e-3)) ** 2
        return r.astype(np.float64), amp.astype(np.float64)


def _nearest(scenes: list[Scene], origin: np.ndarray, directions: np.ndarray):
    """First hits (P,) among several scenes: per ray the index of the scene hit (-1 = none)."""
    all_hits = [s.cast(origin, directions) for s in scenes]
    t = np.stack([h.t for h in all_hits])
    which = np.argmin(t, axis=0)
    which[~np.isfinite(np.min(t, axis=0))] = -1
    return which, all_hits


def _returns_among(scenes: list[Scene], origin: np.ndarray, directions: np.ndarray):
    """ToF range and amplitude (P,) of rays cast into several scenes (0, 0 where nothing hit)."""
    which, all_hits = _nearest(scenes, origin, directions)
    range_m = np.zeros(len(directions))
    amp = np.zeros(len(directions))
    for k, (scene, hits) in enumerate(zip(scenes, all_hits)):
        sel = which == k
        if sel.any():
            sub = Hits(hits.t[sel], hits.triangle[sel], hits.uv[sel])
            range_m[sel], amp[sel] = scene.returns(sub, directions[sel])
    return range_m, amp


def edge_pixels(range_m: np.ndarray, hit: np.ndarray, threshold: float) -> np.ndarray:
    """(H, W) bool: pixels whose 3 x 3 neighbourhood spans more than ``threshold`` in range."""
    far = np.where(hit, range_m, 1e3).astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    spread = cv2.dilate(far, kernel) - cv2.erode(far, kernel)
    return spread > threshold


def _subpixel_offsets(s: int) -> np.ndarray:
    """(s * s, 2) pixel offsets of a regular grid of sub-rays over a pixel, borders included:
    neighbours share their border rays, so an edge anywhere falls between two rays of a pixel."""
    steps = np.linspace(-0.5, 0.5, s)
    return np.stack(np.meshgrid(steps, steps, indexing="xy"), axis=-1).reshape(-1, 2)


@dataclass
class _Layer:
    """What the centre rays of a camera's pixels (or of a rectangle of them) hit, (h, w) each.

    ``t`` float32 z metres (inf = nothing hit), ``labels`` uint8; for the ToF camera ``range_m``
    and ``amp`` (0 where nothing hit); for colour cameras ``colour`` (h, w, 3) float32 grey
    levels before blur and noise.
    """

    t: np.ndarray
    labels: np.ndarray
    range_m: np.ndarray | None = None
    amp: np.ndarray | None = None
    colour: np.ndarray | None = None

    def copy(self) -> "_Layer":
        return _Layer(*(None if a is None else a.copy() for a in
                        (self.t, self.labels, self.range_m, self.amp, self.colour)))

    def paste(self, rect: tuple[slice, slice], other: "_Layer", where: np.ndarray) -> None:
        """Take ``other`` (the size of ``rect``) where ``where`` (rect-sized bool) holds."""
        for name in ("t", "labels", "range_m", "amp", "colour"):
            mine, theirs = getattr(self, name), getattr(other, name)
            if mine is not None:
                mask = where if theirs.ndim == 2 else where[:, :, None]
                mine[rect] = np.where(mask, theirs, mine[rect])


def _cast_layer(scene: Scene, camera: Camera, rect: tuple[slice, slice], tof: bool) -> _Layer:
    """Centre rays of the pixels in ``rect`` cast into ``scene``."""
    origin, directions = camera.rays()
    dirs = directions[rect]
    shape = dirs.shape[:2]
    flat = dirs.reshape(-1, 3)
    hits = scene.cast(origin, flat)
    sel = hits.hit
    sub = Hits(hits.t[sel], hits.triangle[sel], hits.uv[sel])
    labels = np.zeros(len(flat), np.uint8)
    labels[sel] = scene.labels(sub.triangle)
    layer = _Layer(hits.t.reshape(shape).astype(np.float32), labels.reshape(shape))
    if tof:
        range_m, amp = np.zeros(len(flat)), np.zeros(len(flat))
        range_m[sel], amp[sel] = scene.returns(sub, flat[sel])
        layer.range_m, layer.amp = range_m.reshape(shape), amp.reshape(shape)
    else:
        colour = np.zeros((len(flat), 3), np.float32)
        colour[sel] = scene.colour(sub.triangle, sub.uv, flat[sel])
        layer.colour = colour.reshape(shape + (3,))
    return layer


def _full(camera: Camera) -> tuple[slice, slice]:
    return slice(0, camera.model.height), slice(0, camera.model.width)


def _mix_edges(centre: _Layer, rect: tuple[slice, slice], camera: Camera, scenes: list[Scene],
               cfg: ToFConfig) -> tuple[np.ndarray, np.ndarray]:
    """ToF range and amplitude of the pixels in ``rect`` with the edge pixels' sub-rays mixed.

    ``centre`` is the whole image's centre-ray layer (edges are judged on it).
    """
    range_m = centre.range_m[rect].copy()
    amp = centre.amp[rect].copy()
    edges = edge_pixels(centre.range_m, np.isfinite(centre.t), cfg.edge_threshold_m)[rect]
    if cfg.edge_subsamples < 2 or not edges.any():
        return range_m, amp
    offsets = _subpixel_offsets(cfg.edge_subsamples)
    v, u = np.nonzero(edges)
    uv = np.stack([u + rect[1].start, v + rect[0].start], axis=1)[:, None, :] + offsets[None]
    sub_dirs = camera.directions_at(uv).astype(np.float32).reshape(-1, 3)
    sub_range, sub_amp = _returns_among(scenes, camera.world_from_camera.translation, sub_dirs)
    sub_range = sub_range.reshape(len(v), -1)
    sub_amp = sub_amp.reshape(len(v), -1)
    k = 2 * np.pi / cfg.range_max_m  # the unambiguous range is one turn of the phase
    # Phases are taken relative to the amplitude-weighted mean range, so that mixing moves a
    # pixel between its surfaces without wrapping it around the unambiguous range (a surface
    # beyond the range gives no return, as the configured sensor does).
    weight = sub_amp.sum(axis=1)
    mean_range = np.where(weight > 0, (sub_amp * sub_range).sum(axis=1) / np.maximum(weight, 1e-12), 0.0)
    phasor = np.mean(sub_amp * np.exp(1j * k * (sub_range - mean_range[:, None])), axis=1)
    amp[v, u] = np.abs(phasor)
    range_m[v, u] = mean_range + np.angle(phasor) / k
    return range_m, amp


def tof_faults(range_m: np.ndarray, amp: np.ndarray, camera: Camera, cfg: ToFConfig,
               rng: np.random.Generator) -> np.ndarray:
    """Measured depth (H, W) float32 z metres in whole millimetres, NaN = no return, from the
    true ranges and amplitudes (H, W): noise, dropouts, range limits, quantisation."""
    noise = rng.standard_normal(range_m.shape)
    dropout = rng.random(range_m.shape) < cfg.dropout_rate
    sigma = cfg.noise_at_2m_m / np.sqrt(np.maximum(amp, 1e-6))
    measured = range_m + sigma * noise
    valid = (amp >= cfg.min_amplitude) & ~dropout & (measured >= cfg.range_min_m) & (measured <= cfg.range_max_m)
    _, directions = camera.rays()
    z = measured / np.linalg.norm(directions, axis=-1)
    mm = np.where(valid, np.clip(np.round(z * 1000.0), 1, 65535), 0).astype(np.uint16)
    return depth_from_millimetres(mm)


def depth_from_millimetres(mm: np.ndarray) -> np.ndarray:
    """16UC1 millimetres (0 = no return) as the reader gives them: float32 metres, NaN."""
    return np.where(mm > 0, mm.astype(np.float32) / np.float32(1000.0), np.float32(np.nan)).astype(np.float32)


def millimetres_from_depth(depth: np.ndarray) -> np.ndarray:
    """The 16UC1 image (uint16 mm, 0 = no return) of a depth image made by :func:`tof_faults`."""
    return np.where(np.isfinite(depth), np.round(np.nan_to_num(depth) * 1000.0), 0).astype(np.uint16)


def colour_faults(colour: np.ndarray, cfg: StereoConfig, rng: np.random.Generator, grey: bool = False) -> np.ndarray:
    """The camera's 8-bit image of noise-free colours (H, W, 3) grey levels: optics blur,
    sensor noise; (H, W, 3) RGB, or (H, W) mono8 if ``grey``."""
    image = colour @ _LUMA if grey else colour
    if cfg.blur_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), cfg.blur_px)
    image = image + cfg.noise_levels * rng.standard_normal(image.shape, dtype=np.float32)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


class Renderer:
    """Renders frames of a body moving through a static scene, as the sensor head sees them."""

    def __init__(self, static: SurfaceMesh, head: SensorHead, config: SynthConfig):
        self.head = head
        self.config = config
        self.static = Scene(static, config.threads)
        tof_full = _full(head.tof)
        self._tof_centre = _cast_layer(self.static, head.tof, tof_full, tof=True)
        self._tof_final = _mix_edges(self._tof_centre, tof_full, head.tof, [self.static], config.tof)
        self._colour = {
            cam.frame_id: _cast_layer(self.static, cam, _full(cam), tof=False) for cam in (head.left, head.right)
        }

    def _rect(self, camera: Camera, body: Scene) -> tuple[slice, slice] | None:
        """Pixels whose rays (or whose neighbours' sub-rays) may see the body: its projected
        bounding box grown by a margin; None where it is out of view."""
        if not len(body.mesh.vertices):
            return None
        uv, z = camera.project(body.mesh.vertices)
        if np.any(z < 0.05):
            return _full(camera)
        h, w = camera.model.height, camera.model.width
        lo = np.floor(uv.min(axis=0)).astype(int) - _RECT_MARGIN
        hi = np.ceil(uv.max(axis=0)).astype(int) + _RECT_MARGIN + 1
        u0, v0, u1, v1 = max(lo[0], 0), max(lo[1], 0), min(hi[0], w), min(hi[1], h)
        if u0 >= u1 or v0 >= v1:
            return None
        return slice(v0, v1), slice(u0, u1)

    def _composite(self, static: _Layer, camera: Camera, body: Scene, tof: bool):
        """The static layer with the body pasted where it is nearer; and the body's rectangle."""
        rect = self._rect(camera, body)
        if rect is None:
            return static.copy(), None  # a copy: callers own what a frame holds
        mine = _cast_layer(body, camera, rect, tof)
        out = static.copy()
        out.paste(rect, mine, mine.t < static.t[rect])
        return out, rect

    def render(self, body: SurfaceMesh, rngs, *, index: int, stamp: float,
               ground_truth: dict[str, np.ndarray] | None, stereo: bool = True) -> RenderedFrame:
        """All cameras at one time step (the stereo pair only if ``stereo``).

        ``rngs``: three generators for the ToF, left and right sensor noise.
        """
        head, cfg = self.head, self.config
        body_scene = Scene(body, cfg.threads)
        centre, rect = self._composite(self._tof_centre, head.tof, body_scene, tof=True)
        range_m, amp = (a.copy() for a in self._tof_final)
        if rect is not None:
            range_m[rect], amp[rect] = _mix_edges(centre, rect, head.tof, [self.static, body_scene], cfg.tof)
        depth = tof_faults(range_m, amp, head.tof, cfg.tof, rngs[0])
        true_depth = np.where(np.isfinite(centre.t), centre.t, np.nan).astype(np.float32)
        frame = Frame(
            index=index,
            stamp=stamp,
            depth=DepthImage(stamp, head.tof.frame_id, depth, head.tof.model),
            world_from_camera=head.world_from_camera(),
            ground_truth=ground_truth,
        )
        left_labels = None
        if stereo:
            grey = cfg.stereo.right_encoding == "mono8"
            images = {}
            for camera, rng, mono in ((head.left, rngs[1], False), (head.right, rngs[2], grey)):
                layer, _ = self._composite(self._colour[camera.frame_id], camera, body_scene, tof=False)
                image = colour_faults(layer.colour, cfg.stereo, rng, grey=mono)
                if mono:
                    image = np.repeat(image[:, :, None], 3, axis=2)
                images[camera.frame_id] = ColorImage(stamp, camera.frame_id, image, camera.model)
                if camera is head.left:
                    left_labels = layer.labels
            frame.left = images[head.left.frame_id]
            frame.right = images[head.right.frame_id]
        return RenderedFrame(stamp, frame, true_depth, centre.labels, left_labels)

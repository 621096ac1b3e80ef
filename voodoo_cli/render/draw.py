"""Drawing on (H, W, 3) uint8 RGB images with OpenCV; each function draws many items in one go.

Pixel coordinates are float (u, v) as :mod:`voodoo_cli.render.projection` gives them; lines and
polygons are drawn with 4 bits of sub-pixel precision and anti-aliasing. Non-finite or absurdly
far coordinates are dropped before they reach OpenCV.
"""

from __future__ import annotations

import zlib

import cv2
import numpy as np

from voodoo_cli.errors import VoodooError

Colour = tuple[int, int, int]

#: Sub-pixel bits of OpenCV's fixed-point coordinates.
SHIFT = 4
_ONE = 1 << SHIFT
#: Coordinates beyond this many pixels are dropped (OpenCV's fixed point would overflow).
_FAR = 1.0e6

#: Colour of each correspondence kind of the tracker (RGB).
KIND_COLOURS: dict[str, Colour] = {
    "free": (0, 200, 255),
    "body": (255, 230, 0),
    "limb": (255, 140, 0),
    "point": (255, 0, 255),
    "line": (0, 255, 80),
    "band": (255, 60, 60),
}
LOST_COLOUR: Colour = (140, 140, 140)
_SIDE_HUES = {"l_": (40, 110, 255), "r_": (255, 80, 40)}  # the person's left blue, right red
_CENTRE_COLOURS = {"torso": (235, 200, 60), "head": (250, 170, 210)}


def limb_colour(name: str, lost: bool = False) -> Colour:
    """The colour of a limb: left limbs blue, right limbs red, lower limbs lighter; a lost limb
    grey; a limb outside the standard model a fixed colour from its name."""
    if lost:
        return LOST_COLOUR
    if name in _CENTRE_COLOURS:
        return _CENTRE_COLOURS[name]
    hue = _SIDE_HUES.get(name[:2])
    if hue is None:
        h = zlib.crc32(name.encode())
        return (80 + h % 160, 80 + (h >> 8) % 160, 80 + (h >> 16) % 160)
    if "lower" in name:
        return tuple(int(c + (255 - c) * 0.45) for c in hue)
    return hue


def _fixed(uv: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(uv, dtype=np.float64) * _ONE).astype(np.int32)


def _drawable(*uvs: np.ndarray) -> np.ndarray:
    """(N,) rows where every given (N, 2) array is finite and not absurdly far."""
    ok = np.ones(len(uvs[0]), dtype=bool)
    for uv in uvs:
        ok &= np.all(np.isfinite(uv), axis=1) & np.all(np.abs(np.nan_to_num(uv)) < _FAR, axis=1)
    return ok


def draw_segments(image: np.ndarray, a: np.ndarray, b: np.ndarray, colour: Colour, thickness: int = 1) -> None:
    """Lines from a to b, both (N, 2) pixels."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    ok = _drawable(a, b)
    if np.any(ok):
        cv2.polylines(image, _fixed(np.stack([a[ok], b[ok]], axis=1)), False, colour, thickness, cv2.LINE_AA, SHIFT)


def draw_polylines(image: np.ndarray, lines: np.ndarray, colour: Colour, closed: bool = True, thickness: int = 1) -> None:
    """Polylines (P, K, 2) pixels; a polyline with any undrawable vertex is left out."""
    lines = np.asarray(lines, dtype=np.float64)
    if lines.size == 0:
        return
    ok = _drawable(lines.reshape(len(lines), -1))
    if np.any(ok):
        cv2.polylines(image, _fixed(lines[ok]), closed, colour, thickness, cv2.LINE_AA, SHIFT)


def fill_convex(image: np.ndarray, polygon: np.ndarray, colour: Colour) -> None:
    """Fill one convex polygon (K, 2) pixels."""
    polygon = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if len(polygon) >= 3 and np.all(_drawable(polygon)):
        cv2.fillConvexPoly(image, _fixed(polygon), colour, cv2.LINE_AA, SHIFT)


def paint_polygons(image: np.ndarray, groups: list[np.ndarray], order: np.ndarray, fills: np.ndarray,
                   edges: np.ndarray) -> None:
    """Fill convex polygons one after the other (a painter's algorithm: the last drawn is on
    top), each outlined in its edge colour.

    ``groups``: arrays (P_g, K_g, 2) pixels of polygons with K_g vertices; ``order`` (N, 2) int
    rows (group, polygon) in drawing order; ``fills`` and ``edges`` (N, 3) colours in that order.
    Polygons with an undrawable vertex are left out."""
    fixed = [_fixed(np.nan_to_num(g)) for g in groups]
    ok = [_drawable(np.asarray(g, dtype=np.float64).reshape(len(g), -1)) for g in groups]
    for (g, i), fill, edge in zip(order, fills.tolist(), edges.tolist()):
        if ok[g][i]:
            cv2.fillConvexPoly(image, fixed[g][i], fill, cv2.LINE_AA, SHIFT)
            cv2.polylines(image, fixed[g][i][None], True, edge, 1, cv2.LINE_AA, SHIFT)


def convex_hull(uv: np.ndarray) -> np.ndarray:
    """(H, 2) the convex hull of points (N, 2) in drawing order."""
    uv = np.asarray(uv, dtype=np.float32).reshape(-1, 2)
    if len(uv) < 3:
        return uv.astype(np.float64)
    return cv2.convexHull(uv).reshape(-1, 2).astype(np.float64)


def draw_dots(image: np.ndarray, uv: np.ndarray, colour: Colour, radius: int = 1) -> None:
    """Filled discs of ``radius`` pixels (0: single pixels) at (N, 2) pixels, all at once."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    uv = uv[_drawable(uv)]
    if len(uv) == 0:
        return
    r = int(radius)
    dv, du = np.mgrid[-r:r + 1, -r:r + 1]
    disc = (du * du + dv * dv) <= r * r + r  # a little round rather than a diamond at r = 1
    offsets = np.stack([du[disc], dv[disc]], axis=1)
    pixels = (np.round(uv).astype(np.int64)[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    h, w = image.shape[:2]
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < w) & (pixels[:, 1] >= 0) & (pixels[:, 1] < h)
    pixels = pixels[inside]
    image[pixels[:, 1], pixels[:, 0]] = colour


def draw_crosses(image: np.ndarray, uv: np.ndarray, colour: Colour, size: float = 4.0, thickness: int = 1) -> None:
    """Diagonal crosses of half-width ``size`` pixels at (N, 2) pixels."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    d1, d2 = np.array([size, size]), np.array([size, -size])
    draw_segments(image, np.concatenate([uv - d1, uv - d2]), np.concatenate([uv + d1, uv + d2]), colour, thickness)


def put_text(image: np.ndarray, text: str, origin: tuple[int, int], scale: float = 0.5, colour: Colour = (255, 255, 255)) -> None:
    """Text with its baseline's left end at ``origin`` (pixels), outlined dark for contrast."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    x, y = origin
    # Shifted copies of the same thin text: a thicker stroke would advance its glyphs further.
    for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, 1), (-1, 1), (1, -1)):
        cv2.putText(image, text, (x + dx, y + dy), font, scale, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(image, text, origin, font, scale, colour, 1, cv2.LINE_AA)


def blend(image: np.ndarray, overlay: np.ndarray, alpha: float) -> np.ndarray:
    """``alpha`` of overlay over ``1 - alpha`` of image (both (H, W, 3) uint8)."""
    return cv2.addWeighted(overlay, float(alpha), image, 1.0 - float(alpha), 0.0)


def placeholder(width: int, height: int, text: str) -> np.ndarray:
    """A grey panel with ``text`` in its middle, for a sensor the session lacks."""
    panel = np.full((height, width, 3), 90, dtype=np.uint8)
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.8, 1)
    put_text(panel, text, ((width - tw) // 2, (height + th) // 2), 0.8, (220, 220, 220))
    return panel


def colormap_code(name: str) -> int:
    """OpenCV's code of a colour map by its name (``bone``, ``jet``, ``turbo``, ...)."""
    code = getattr(cv2, f"COLORMAP_{name.upper()}", None)
    if not isinstance(code, int):
        raise VoodooError(f"render.depth_colormap: OpenCV has no colour map {name!r}")
    return code


def colourise_depth(depth: np.ndarray, near: float, far: float, colormap: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a depth image (H, W) metres: ``near`` brightest, ``far`` darkest on
    the colour map, no return (NaN) black."""
    if not far > near:
        raise VoodooError("render.depth_max must be greater than render.depth_min")
    valid = np.isfinite(depth)
    level = np.clip((far - np.where(valid, depth, far)) / (far - near), 0.0, 1.0)
    grey = np.round(level * 255).astype(np.uint8)
    rgb = cv2.cvtColor(cv2.applyColorMap(grey, colormap_code(colormap)), cv2.COLOR_BGR2RGB)
    rgb[~valid] = 0
    return rgb


def fit_image(image: np.ndarray, width: int, height: int,
              interpolation: int) -> tuple[np.ndarray, tuple[float, float], tuple[int, int]]:
    """The image resized to fit a ``width`` x ``height`` panel (aspect kept, centred on black).

    Returns the panel, the (x, y) scale and the (x, y) offset of the image in the panel."""
    h, w = image.shape[:2]
    scale = min(width / w, height / h)
    new_w, new_h = max(1, int(round(w * scale))), max(1, int(round(h * scale)))
    panel = np.zeros((height, width, 3), dtype=np.uint8)
    x0, y0 = (width - new_w) // 2, (height - new_h) // 2
    panel[y0:y0 + new_h, x0:x0 + new_w] = cv2.resize(image, (new_w, new_h), interpolation=interpolation)
    return panel, (new_w / w, new_h / h), (x0, y0)

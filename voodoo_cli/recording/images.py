"""``sensor_msgs/msg/Image`` pixels: the encodings voodoo reads, and their conversion.

Depth encodings are ``16UC1`` (millimetres, 0 = no return) and ``32FC1`` (metres, NaN or 0 = no
return); colour encodings are ``rgb8``, ``bgr8`` and ``mono8``. Rows may be padded (``step``) and
multi-byte pixels may be big-endian (``is_bigendian``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from voodoo_cli.errors import VoodooError

#: encoding -> (numpy element type, channels)
ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "16UC1": (np.dtype(np.uint16), 1),
    "32FC1": (np.dtype(np.float32), 1),
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "mono8": (np.dtype(np.uint8), 1),
}
DEPTH_ENCODINGS = ("16UC1", "32FC1")
COLOR_ENCODINGS = ("rgb8", "bgr8", "mono8")


def _unknown(encoding: str, topic: str, allowed: tuple[str, ...]) -> VoodooError:
    return VoodooError(
        f"image on {topic} has encoding {encoding!r}; voodoo reads {', '.join(allowed)} there"
    )


def decode_pixels(message: Any, topic: str) -> np.ndarray:
    """The pixels of a decoded Image message in their own encoding, native byte order.

    Returns (H, W) for one channel, (H, W, 3) for three; a copy, so it outlives the message.
    """
    encoding = message.encoding
    if encoding not in ENCODINGS:
        raise _unknown(encoding, topic, tuple(ENCODINGS))
    dtype, channels = ENCODINGS[encoding]
    height, width, step = int(message.height), int(message.width), int(message.step)
    row_bytes = width * channels * dtype.itemsize
    data = message.data
    if step < row_bytes or len(data) < step * height:
        raise VoodooError(
            f"image on {topic} is {width}x{height} {encoding} but has step {step} and "
            f"{len(data)} bytes (needs step >= {row_bytes} and {row_bytes * height} bytes)"
        )
    rows = np.frombuffer(data, dtype=np.uint8, count=step * height).reshape(height, step)
    stored = dtype.newbyteorder(">" if message.is_bigendian else "<")
    pixels = rows[:, :row_bytes].copy().view(stored).reshape(height, width, channels)
    pixels = pixels.astype(dtype, copy=False)
    return pixels[:, :, 0] if channels == 1 else pixels


def depth_metres(pixels: np.ndarray, encoding: str, topic: str) -> np.ndarray:
    """(H, W) depth pixels as float32 metres, NaN where the sensor had no return."""
    if encoding == "16UC1":
        metres = (pixels.astype(np.float64) / 1000.0).astype(np.float32)
    elif encoding == "32FC1":
        metres = pixels.astype(np.float32, copy=True)
    else:
        raise _unknown(encoding, topic, DEPTH_ENCODINGS)
    metres[pixels == 0] = np.nan
    return metres


def rgb(pixels: np.ndarray, encoding: str, topic: str) -> np.ndarray:
    """Colour pixels as (H, W, 3) uint8 RGB (bgr8 reordered, mono8 repeated)."""
    if encoding == "rgb8":
        return pixels
    if encoding == "bgr8":
        return np.ascontiguousarray(pixels[:, :, ::-1])
    if encoding == "mono8":
        return np.repeat(pixels[:, :, None], 3, axis=2)
    raise _unknown(encoding, topic, COLOR_ENCODINGS)


def image_dict(header: dict[str, Any], image: np.ndarray, encoding: str) -> dict[str, Any]:
    """An Image message (little-endian, unpadded rows) of ``image`` in ``encoding``.

    16UC1 (H, W) uint16 mm; 32FC1 (H, W) float32 m; rgb8/bgr8 (H, W, 3) uint8; mono8 (H, W) uint8.
    """
    if encoding not in ENCODINGS:
        raise VoodooError(f"cannot write encoding {encoding!r}; voodoo writes {', '.join(ENCODINGS)}")
    dtype, channels = ENCODINGS[encoding]
    image = np.asarray(image)
    shape_ok = image.ndim == 2 if channels == 1 else (image.ndim == 3 and image.shape[2] == channels)
    if not shape_ok or image.dtype != dtype:
        wanted = "(H, W)" if channels == 1 else f"(H, W, {channels})"
        raise VoodooError(
            f"a {encoding} image must be {wanted} {dtype.name}, not {image.shape} {image.dtype.name}"
        )
    height, width = image.shape[:2]
    return {
        "header": header,
        "height": height,
        "width": width,
        "encoding": encoding,
        "is_bigendian": 0,
        "step": width * channels * dtype.itemsize,
        "data": np.ascontiguousarray(image, dtype=dtype.newbyteorder("<")).tobytes(),
    }

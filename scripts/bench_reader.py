"""Reader speed: frames per second and file size of a ToF + stereo session.

Writes a session of ToF 160x124 16UC1 and stereo 320x240 rgb8 at 20 frames/s with ground truth
(or takes one with ``--session``), then times ``Session.open`` (which includes compiling the
message types once per process), reading all its frames, and reading its whole ground truth
at once (``Session.ground_truth_arrays``, as ``voodoo evaluate`` does).

    .venv/bin/python scripts/bench_reader.py [--frames 200] [--compression zstd|lz4|none]
                                             [--session PATH] [--keep PATH]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import CameraModel, Transform
from voodoo_cli.recording.session import Session
from voodoo_cli.recording.writer import SessionWriter
from voodoo_cli.skeleton import JOINT_NAMES

RATE = 20.0
TOF = (160, 124)
STEREO = (320, 240)


def _camera(frame_id: str, size: tuple[int, int], fx: float, baseline: float = 0.0) -> CameraModel:
    w, h = size
    k = np.array([[fx, 0.0, (w - 1) / 2], [0.0, fx, (h - 1) / 2], [0.0, 0.0, 1.0]])
    p = np.hstack([k, np.array([[-fx * baseline], [0.0], [0.0]])])
    return CameraModel(frame_id, w, h, k, np.zeros(5), np.eye(3), p)


def write_bench_session(path: Path, frames: int, compression: str) -> float:
    """A moving scene of sensor-like images (smooth depth with noise, textured colour);
    returns the seconds the writer took."""
    rng = np.random.default_rng(0)
    tof = _camera("tof", TOF, 150.0)
    left, right = _camera("left", STEREO, 300.0), _camera("right", STEREO, 300.0, 0.09)
    ty, tx = np.mgrid[0 : TOF[1], 0 : TOF[0]]
    sy, sx = np.mgrid[0 : STEREO[1], 0 : STEREO[0]]
    texture = rng.integers(0, 256, (STEREO[1], STEREO[0] + 2 * frames, 3)).astype(np.uint8)
    start = time.perf_counter()
    with SessionWriter(path, compression=compression) as w:
        w.add_metadata("voodoo.sequence", {"movement": "bench", "subject": "none"})
        w.write_static_transforms(0.0, {
            "tof": Transform(np.eye(3), np.array([0.0, 0.0, 1.2])),
            "left": Transform(np.eye(3), np.array([0.2, 0.0, 1.4])),
            "right": Transform(np.eye(3), np.array([0.29, 0.0, 1.4])),
        })
        for i in range(frames):
            stamp = i / RATE
            person = ((tx - 80 - 20 * np.sin(stamp)) ** 2 + (ty - 62) ** 2) < 900
            mm = np.where(person, 2000, 4500) + rng.normal(0, 15, ty.shape)
            mm[rng.random(ty.shape) < 0.02] = 0
            w.write_camera_info("/tof/camera_info", stamp, tof)
            w.write_image("/tof/depth", stamp, "tof", mm.astype(np.uint16), "16UC1")
            for name, cam, shift in (("left", left, 0), ("right", right, 12)):
                image = texture[:, i + shift : i + shift + STEREO[0]].copy()
                image[((sx - 160) ** 2 + (sy - 120) ** 2) < 2500] = (200, 150, 120)
                w.write_camera_info(f"/stereo/{name}/camera_info", stamp, cam)
                w.write_image(f"/stereo/{name}/image_raw", stamp, name, image, "rgb8")
            w.write_ground_truth(stamp, {j: np.array([2.0, 0.1 * k, 1.0 + np.sin(stamp)]) for k, j in enumerate(JOINT_NAMES)})
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    parser.add_argument("--session", type=Path, help="read this session instead of writing one")
    parser.add_argument("--keep", type=Path, help="write the session here (kept) instead of a temporary file")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        path = args.session
        if path is None:
            path = args.keep or Path(tmp) / "bench.mcap"
            seconds = write_bench_session(path, args.frames, args.compression)
            print(f"wrote {args.frames} frames ({args.compression}) in {seconds:.2f} s: "
                  f"{args.frames / seconds:.0f} frames/s")
        size = sum(f.stat().st_size for f in ([path] if path.is_file() else path.glob("*.mcap")))
        start = time.perf_counter()
        session = Session.open(path)
        opened = time.perf_counter() - start
        start = time.perf_counter()
        count = sum(1 for _ in session.frames())
        seconds = time.perf_counter() - start
        print(f"session {path.name}: {size / 1e6:.2f} MB, {size / max(count, 1) / 1e3:.1f} kB/frame, "
              f"{session.duration:.1f} s at {1 / session.frame_period:.1f} frames/s")
        print(f"open: {opened * 1e3:.1f} ms")
        print(f"read: {count} frames in {seconds:.2f} s: {count / seconds:.0f} frames/s "
              f"({count / seconds / RATE:.1f}x real time)")
        if session.has_ground_truth:
            start = time.perf_counter()
            stamps, _ = session.ground_truth_arrays()
            seconds = time.perf_counter() - start
            print(f"ground truth: {len(stamps)} messages in {seconds:.3f} s "
                  f"({seconds / max(len(stamps), 1) * 1e3:.2f} ms/message, the whole session read once)")


if __name__ == "__main__":
    try:
        main()
    except VoodooError as error:
        raise SystemExit(f"bench_reader: error: {error}") from None

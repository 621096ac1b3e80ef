"""Speed and size of the track writers: ms/frame of TrackWriter, bytes per frame, read-back and
BVH export times. Postures are the default body model standing, turned a little per frame, with
a realistic number of correspondences. ``--max-lines`` and ``--mesh-segments`` default to the
configuration's defaults (``tracks:`` in configs/default.yaml).

    .venv/bin/python scripts/bench_tracks.py [--frames 300] [--correspondences 1500]
                                             [--max-lines N] [--mesh-segments N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from voodoo_cli.recording.frames import Transform
from voodoo_cli.tracker.config import BodyModelConfig
from voodoo_cli.tracker.loop import KINDS
from voodoo_cli.tracker.model import BodyModel, limb_shapes
from voodoo_cli.tracker.tracker import LimbFit, Posture, PostureCorrespondences
from voodoo_cli.tracks.bvh import export_bvh
from voodoo_cli.tracks.config import TracksConfig
from voodoo_cli.tracks.reader import read_track
from voodoo_cli.tracks.writer import TrackWriter


def postures(n: int, m: int, period: float = 1 / 20):
    rng = np.random.default_rng(0)
    model = BodyModel.from_config(BodyModelConfig())
    kinds = np.array(KINDS)[rng.integers(0, len(KINDS), m)]
    for k in range(n):
        rot, trans = model.standing_poses((0.02 * k, 2.0), 0.05 * k)
        points = {p: np.mean([rot[i] @ q + trans[i] for i, q in where], axis=0) for p, where in model.point_locations.items()}
        data = rng.normal(0, 0.3, (m, 3)) + trans[0]
        yield model, Posture(
            stamp=1_700_000_000.0 + k * period,
            limb_poses={name: Transform(rot[i], trans[i]) for i, name in enumerate(model.names)},
            joints={p: points[p] for p in points},
            points=points,
            fits={name: LimbFit(100, 0.01, False) for name in model.names},
            iterations=8,
            converged=True,
            correspondences=PostureCorrespondences(data, data + 0.01, rng.integers(0, 10, m), kinds),
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--correspondences", type=int, default=1500)
    parser.add_argument("--max-lines", type=int, default=TracksConfig().max_lines)
    parser.add_argument("--mesh-segments", type=int, default=TracksConfig().mesh_segments)
    args = parser.parse_args()
    config = TracksConfig(max_lines=args.max_lines, mesh_segments=args.mesh_segments)
    items = list(postures(args.frames, args.correspondences))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        with TrackWriter(out, limb_shapes(items[0][0]), config) as writer:
            for k, (_, posture) in enumerate(items):
                writer.write(posture, stamp_ns=1_700_000_000_000_000_000 + k * 50_000_000)
        t_write = time.perf_counter() - t0
        size_mcap = (out / "tracks.mcap").stat().st_size
        size_csv = (out / "tracks.csv").stat().st_size
        t0 = time.perf_counter()
        read_track(out / "tracks.mcap")
        t_mcap = time.perf_counter() - t0
        t0 = time.perf_counter()
        read_track(out / "tracks.csv")
        t_csv = time.perf_counter() - t0
        t0 = time.perf_counter()
        export_bvh(out / "tracks.mcap", out / "out.bvh")
        t_bvh = time.perf_counter() - t0
    n = args.frames
    print(f"{n} frames, {args.correspondences} correspondences/frame, at most {args.max_lines} lines drawn, "
          f"{args.mesh_segments} mesh segments")
    print(f"TrackWriter.write: {n / t_write:8.1f} frames/s  ({1e3 * t_write / n:.2f} ms/frame)")
    print(f"tracks.mcap: {size_mcap / n / 1024:8.1f} KiB/frame (zstd)   tracks.csv: {size_csv / n / 1024:.1f} KiB/frame")
    print(f"read_track mcap: {n / t_mcap:8.1f} frames/s   csv: {n / t_csv:.1f} frames/s")
    print(f"export_bvh: {t_bvh:.3f} s ({n / t_bvh:.0f} frames/s)")


if __name__ == "__main__":
    main()

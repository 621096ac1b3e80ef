"""Benchmark of ``voodoo render``: milliseconds per picture and per panel, and per PNG written.

A generated frame (wave, subject 0) is tracked for two frames so that the picture carries real
correspondences, then rendered repeatedly. Prints the figures; asserts nothing.

    .venv/bin/python scripts/bench_render.py [--repeats 20] [--width 480 --height 360]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from voodoo_cli.config import Config
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.render.compose import FrameWriter, render_frame
from voodoo_cli.render.config import RenderConfig
from voodoo_cli.render.scene import correspondences_of, placed_limbs
from voodoo_cli.render.views import colour_panel, depth_panel, scene_panel
from voodoo_cli.synth.generate import synthetic_frames
from voodoo_cli.tracker.model import limb_shapes
from voodoo_cli.tracker.tracker import Tracker


def _ms(fn, repeats: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=360)
    args = parser.parse_args()

    config = Config()
    frontends = FrontEnds(config.frontends, parse_inputs("fused"))
    tracker = Tracker(config)
    previous = None
    for rendered in synthetic_frames("wave", 0, times_s=[0.0, 0.05]):
        measurements = frontends.measure(rendered.frame, previous)
        posture = tracker.step(measurements)
        previous = posture.points if posture.initialised else None
    frame = rendered.frame
    shapes = limb_shapes(tracker.model)
    render = RenderConfig(panel_width=args.width, panel_height=args.height)
    limbs = placed_limbs(posture, shapes)
    corr = correspondences_of(posture)
    print(f"picture {args.height} x {3 * args.width}, {len(limbs)} limbs, {len(corr.kind)} correspondences")
    print(f"render_frame   {_ms(lambda: render_frame(frame, posture, shapes, measurements, render), args.repeats):7.1f} ms")
    print(f"  colour panel {_ms(lambda: colour_panel(frame, posture, limbs, measurements, render), args.repeats):7.1f} ms")
    print(f"  depth panel  {_ms(lambda: depth_panel(frame, posture, limbs, corr, render), args.repeats):7.1f} ms")
    print(f"  3D view      {_ms(lambda: scene_panel(frame, posture, limbs, corr, measurements, render), args.repeats):7.1f} ms")
    picture = render_frame(frame, posture, shapes, measurements, render)
    with tempfile.TemporaryDirectory() as tmp:
        with FrameWriter(Path(tmp), video=Path(tmp) / "run.mp4") as writer:
            index = iter(range(10**6))
            png = _ms(lambda: writer.write(next(index), 0.05 * len(writer.written), picture), args.repeats)
            start = time.perf_counter()
        video = (time.perf_counter() - start) / len(writer.written) * 1e3
        size = np.mean([p.stat().st_size for p in writer.written]) / 1e3
    print(f"PNG write      {png:7.1f} ms ({size:.0f} kB each)")
    print(f"video encode   {video:7.1f} ms per frame (at the end)")


if __name__ == "__main__":
    main()

"""Benchmark of the session generator: rendering speed on one core and file sizes.

Prints frames per second of rendering all cameras of a frame (ToF with its faults and the stereo
pair) in one thread, of writing whole sessions, and the sizes of the demo and of one typical
12-second sequence of the set. Run: ``.venv/bin/python scripts/bench_synth.py [--quick]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import frame_rngs, generate_demo, generate_session, pose_at, prepare_sequence


def render_speed(movement: str, frames: int, config: SynthConfig) -> tuple[float, float]:
    """CPU seconds per frame of posing the body and of rendering all three cameras."""
    seq = prepare_sequence(movement, 4, 1, config)
    times = np.arange(frames) / config.tof.rate_hz
    pose_s = render_s = 0.0
    for index, t in enumerate(times):
        c0 = time.process_time()
        joints, orientations = pose_at(seq.motion, t)
        body = seq.body.pose(joints, orientations)
        c1 = time.process_time()
        seq.renderer.render(body, frame_rngs(seq, index), index=index, stamp=t, ground_truth=None)
        c2 = time.process_time()
        pose_s += c1 - c0
        render_s += c2 - c1
    return pose_s / frames, render_s / frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer frames, no 12 s sequence")
    args = parser.parse_args()
    config = SynthConfig(threads=1)
    frames = 40 if args.quick else 120
    print(f"rendering, one thread, {frames} frames each (ToF 160x124 + stereo 2 x 320x240):")
    for movement in ("wave", "walk", "sit_down"):
        pose, render = render_speed(movement, frames, config)
        print(f"  {movement:9s} pose {1e3 * pose:5.1f} ms  render {1e3 * render:5.1f} ms  "
              f"-> {1.0 / (pose + render):5.1f} frames/s")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        c0, w0 = time.process_time(), time.perf_counter()
        demo = generate_demo(tmp / "demo.mcap", config)
        c1, w1 = time.process_time(), time.perf_counter()
        n = int(round(config.demo.duration_s * config.tof.rate_hz))
        print(f"demo ({config.demo.movement}, {config.demo.duration_s:g} s, stereo {config.demo.stereo_rate_hz:g} Hz, "
              f"right {config.demo.right_encoding}): {demo.stat().st_size / 1e6:.2f} MB, "
              f"{n / (c1 - c0):.1f} frames/s CPU, {w1 - w0:.1f} s wall")
        if not args.quick:
            c0, w0 = time.process_time(), time.perf_counter()
            seq = generate_session(tmp / "wave_s04.mcap", "wave", 4, seed=4, config=config)
            c1, w1 = time.process_time(), time.perf_counter()
            n = int(round(config.duration_s * config.tof.rate_hz))
            print(f"typical sequence (wave, {config.duration_s:g} s, all streams at {config.tof.rate_hz:g} Hz): "
                  f"{seq.stat().st_size / 1e6:.1f} MB, {n / (c1 - c0):.1f} frames/s CPU written, {w1 - w0:.1f} s wall")


if __name__ == "__main__":
    main()

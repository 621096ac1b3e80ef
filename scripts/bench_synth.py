"""Benchmark of the session generator: rendering speed on one core and file sizes.

Prints frames per second of rendering all cameras of a frame (ToF with its faults and the stereo
pair) in one thread, of writing whole sessions, and the sizes of the demo and of one typical
12-second sequence of the set; then, for each depth camera of the wide set, the rendering cost of
the depth image alone and with the stereo pair, on the same scene (a person 3.3 m away beside a
cabinet). Run: ``.venv/bin/python scripts/bench_synth.py [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import (
    frame_rngs,
    generate_demo,
    generate_planned,
    generate_session,
    pose_at,
    prepare_planned,
    prepare_sequence,
)
from voodoo_cli.synth.scenarios import scenario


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


def camera_speed(camera, frames: int, config: SynthConfig) -> tuple[float, float, float]:
    """Seconds to prepare (room cast once per camera), CPU seconds per frame of the depth image
    alone and of all three cameras, for the wide set's ``camera`` at its first rate."""
    plan = dataclasses.replace(scenario("cabinet_beside"), camera=camera.name, tof_width=camera.width,
                               tof_height=camera.height, tof_fov_x_deg=camera.fov_x_deg, duration_s=4.0)
    c0 = time.process_time()
    seq = prepare_planned(plan, config)
    prepare = time.process_time() - c0
    cost = []
    for stereo in (False, True):
        c0 = time.process_time()
        for index in range(frames):
            body = seq.body.pose(*pose_at(seq.motion, index / plan.tof_rate_hz))
            seq.renderer.render(body, frame_rngs(seq, index), index=index, stamp=0.0, ground_truth=None,
                                stereo=stereo)
        cost.append((time.process_time() - c0) / frames)
    return prepare, cost[0], cost[1]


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
    print(f"wide set cameras, one thread, {frames // 4} frames each (stereo 2 x 320x240):")
    for camera in config.wide.cameras:
        prepare, depth, both = camera_speed(camera, max(frames // 4, 5), config)
        print(f"  {camera.name:20s} prepare {prepare:4.2f} s  depth {1e3 * depth:6.1f} ms/frame  "
              f"all cameras {1e3 * both:6.1f} ms/frame")
    if args.quick:
        return
    with tempfile.TemporaryDirectory() as tmp:
        for camera in config.wide.cameras:
            plan = dataclasses.replace(scenario("cabinet_beside"), camera=camera.name, tof_width=camera.width,
                                       tof_height=camera.height, tof_fov_x_deg=camera.fov_x_deg, duration_s=6.0,
                                       tof_rate_hz=15.0, stereo_rate_hz=15.0)
            c0 = time.process_time()
            path = generate_planned(Path(tmp) / f"{camera.name}.mcap", plan, config)
            print(f"  {camera.name:20s} 6 s at 15 Hz written: {path.stat().st_size / 1e6:5.1f} MB, "
                  f"{time.process_time() - c0:5.1f} s CPU")


if __name__ == "__main__":
    main()

"""How fast ``Tracker.step`` is on a ToF-sized cloud, where its time goes, how it scales.

Run: ``.venv/bin/python scripts/bench_tracker.py [--frames N]``. One thread (BLAS and Open3D
pinned to one core). Times are CPU seconds of this process (``time.process_time``), so other
jobs on a shared machine disturb them less than wall-clock time; the best of several rounds
is reported next to the median.

The scene (from ``tests/test_tracker_scene.py``): a person of ellipsoids standing 3 m in front
of a 160 x 124 ToF camera, with floor and a wall 5 m away, 1 cm noise and 2 % outliers; the
cluttered variant adds a wall 0.35 m behind the person and a table beside them, which the
whole-body bounding box cannot remove but the KD-tree pruning against the model surface can.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

_START = time.perf_counter()
import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_tracker_scene import (  # noqa: E402
    POSTURES, background, clutter, ellipsoid_body, joint_errors, posed, tof_cloud, true_points)

from voodoo_cli.config import Config  # noqa: E402
from voodoo_cli.tracker import loop  # noqa: E402
from voodoo_cli.tracker.measurements import FreePoints, Measurements  # noqa: E402
from voodoo_cli.tracker.tracker import Tracker  # noqa: E402

IMPORT_S = time.perf_counter() - _START
KERNELS = "numba"  # tracker.kernels of every tracker made here (--kernels)


def make_tracker(**settings) -> Tracker:
    config = Config()
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    config.tracker.start_yaw = -np.pi / 2
    config.tracker.epsilon = -1.0  # never stop early: exactly max_iterations per frame
    config.tracker.kernels = KERNELS
    for key, value in settings.items():
        setattr(config.tracker, key, value)
    return Tracker(config)


def scene_cloud(model, cluttered: bool = False, resolution: float = 1.0) -> np.ndarray:
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, POSTURES["step"])
    mesh = ellipsoid_body(model, rot, trans) + background()
    if cluttered:
        mesh += clutter()
    return tof_cloud(mesh, np.random.default_rng(0), outliers=0.02, resolution=resolution)


def time_steps(tracker: Tracker, cloud: np.ndarray, frames: int):
    """(median, best, mean) CPU seconds per step and the mean seconds per stage."""
    measurements = Measurements(0.0, [FreePoints.make(cloud)])
    start = (tracker.rotation.copy(), tracker.translation.copy())
    tracker.step(measurements)  # warm-up
    times, stages = [], {}
    for _ in range(frames):
        # every frame starts from the same poses, so every frame does the same work
        tracker.rotation, tracker.translation = start[0].copy(), start[1].copy()
        t0 = time.process_time()
        tracker.step(measurements)
        times.append(time.process_time() - t0)
        for k, v in tracker.last_seconds.items():
            stages[k] = stages.get(k, 0.0) + v / frames
    return statistics.median(times), min(times), statistics.mean(times), stages


def started(**settings) -> Tracker:
    tracker = make_tracker(**settings)
    tracker.step(Measurements(0.0, []))  # places the start posture from the config
    return tracker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40, help="timed steps per figure")
    parser.add_argument("--kernels", choices=loop.KERNELS, default="numba",
                        help="tracker.kernels: the compiled kernels or the numpy reference")
    parser.add_argument("--quick", action="store_true",
                        help="only the frames/s and the time per stage")
    args = parser.parse_args()
    frames = args.frames
    global KERNELS
    KERNELS = args.kernels

    warm = time.perf_counter()
    if KERNELS == "numba":
        from voodoo_cli.tracker import kernels
        kernels.warm_up()
    print(f"start-up: imports {IMPORT_S:.2f} s, kernels {KERNELS} loaded or compiled "
          f"{time.perf_counter() - warm:.2f} s (numba compiles once, then loads from its cache)")
    tracker = started()
    cloud = scene_cloud(tracker.model)
    print(f"ToF cloud: {len(cloud)} points (160 x 124, person + floor + wall)")
    print("\nframes/s of step (CPU time, one thread):")
    for iterations in (3, 8, 15):
        median, best, _, _ = time_steps(started(max_iterations=iterations), cloud, frames)
        print(f"  {iterations:2d} iterations: {1 / median:6.1f} frames/s median "
              f"({median * 1e3:5.2f} ms), best {1 / best:6.1f} frames/s")

    _, _, mean, stages = time_steps(started(max_iterations=8), cloud, frames)
    print("\ntime per stage, 8 iterations (mean ms per frame, summed over iterations):")
    for name, seconds in stages.items():
        print(f"  {name:11s} {seconds * 1e3:6.2f}")
    print(f"  {'other':11s} {(mean - sum(stages.values())) * 1e3:6.2f}  (gathering the "
          "measurements, the Posture)")
    if args.quick:
        return

    print("\ngrowth with the number of points on the person (no downsampling, 8 iterations):")
    print("  resolution  cloud  on model   ms/frame")
    used_points, milliseconds = [], []
    for resolution in (0.5, 1.0, 1.5, 2.0, 3.0):
        t = started(max_iterations=8, sampling_factor=1.0, max_points_per_limb=10**6)
        c = scene_cloud(t.model, resolution=resolution)
        median, _, _, _ = time_steps(t, c, max(frames // 4, 5))
        used = int(sum(f.n_points for f in t.step(Measurements(0.0, [FreePoints.make(c)])).fits.values()))
        used_points.append(used)
        milliseconds.append(median * 1e3)
        print(f"  {resolution:10.1f} {len(c):6d} {used:9d} {median * 1e3:10.2f}")
    slope, intercept = np.polyfit(used_points, milliseconds, 1)
    worst = max(abs(m - (slope * u + intercept)) / m for u, m in zip(used_points, milliseconds))
    print(f"  linear fit: {intercept:.2f} ms + {slope * 1e3:.2f} us per point on the model "
          f"(largest deviation {worst:.0%}); per frame with the default downsampling the point "
          "count per limb is capped, so the fixed part dominates")

    print("\nKD-tree pruning against the model surface (8 iterations):")
    for cluttered in (False, True):
        for prune in (False, True):
            t = started(max_iterations=8, kdtree_prune=prune)
            c = scene_cloud(t.model, cluttered=cluttered)
            lo, hi = loop.body_box(t.model, t.rotation, t.translation, t.config.body_box_margin)
            in_box = c[loop.in_box(c, lo, hi)]
            kept = len(in_box)
            if prune:
                local, limb = t.model.surface_samples(t.config.kdtree_spacing)
                surface = np.einsum("mij,mj->mi", t.rotation[limb], local) + t.translation[limb]
                kept = int(loop.near_model_surface(in_box, surface, t.config.kdtree_radius).sum())
            median, _, _, stages = time_steps(t, c, frames)
            print(f"  {'cluttered' if cluttered else 'open     '} prune={str(prune):5s}: "
                  f"{len(in_box):5d} points in the body box, {kept:5d} to the loop, "
                  f"{median * 1e3:6.2f} ms/frame (prefilter {stages['prefilter'] * 1e3:5.2f}, "
                  f"{'correspond' if 'correspond' in stages else 'assign'} "
                  f"{stages.get('correspond', stages.get('assign', 0.0)) * 1e3:5.2f})")


    print("\nand what it does for the fit in the cluttered scene (16 frames into the step posture):")
    for prune in (False, True):
        t = started(kdtree_prune=prune, epsilon=1e-6)
        rng = np.random.default_rng(1)
        for k in range(1, 17):
            f = min(1.0, k / 14)
            rot, trans = posed(t.model, (0.0, 3.0), -np.pi / 2,
                               {n: tuple(f * np.asarray(v)) for n, v in POSTURES["step"].items()})
            mesh = ellipsoid_body(t.model, rot, trans) + background() + clutter()
            posture = t.step(Measurements(k / 15, [FreePoints.make(tof_cloud(mesh, rng, outliers=0.02))]))
        errors = joint_errors(posture, true_points(t.model, rot, trans))
        print(f"  prune={str(prune):5s}: mean joint error {np.mean(list(errors.values())) * 100:5.1f} cm, "
              f"largest {max(errors.values()) * 100:5.1f} cm ({max(errors, key=errors.get)})")


if __name__ == "__main__":
    main()

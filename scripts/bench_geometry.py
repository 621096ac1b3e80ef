"""Speed of the tracker's geometry: frustum closest points and batched Horn.

Prints, for 20k points over the 10 limbs of the default body model, the time and points/s of closest_points_on_frustum in the
default (converged) mode and with a fixed number of Newton steps, with each mode's largest
distance error against the converged one, on two clouds: points near the limb surfaces (what
the ICP loop sees: a ToF cloud assigned to limbs, noise of a few centimetres) and a harsher one
spread through and around the limbs. Then the time of horn_batch for 10 limbs x 2k
correspondences. Timings are the best of several repeats of process CPU time (the machine is
shared).

Everything runs twice: with glibc's default allocator settings, then after raising its trim and
mmap thresholds (mallopt), because by default numpy temporaries above 128 KiB are handed back
to the kernel and fault in again on every call, which on this machine slows numpy-heavy code
several-fold.

    .venv/bin/python scripts/bench_geometry.py
"""

from __future__ import annotations

import ctypes
import time

import numpy as np

from voodoo_cli.tracker.config import BodyModelConfig
from voodoo_cli.tracker.geometry import closest_points_on_frustum, horn_batch

N_POINTS = 20_000
N_LIMBS = 10


def _best_time(function, repeats: int = 7, number: int = 5) -> float:
    """Best mean time of ``number`` calls over ``repeats`` rounds, seconds."""
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(number):
            function()
        best = min(best, (time.process_time() - start) / number)
    return best


def _keep_freed_memory() -> None:
    """Let glibc keep freed memory (trim threshold) and serve big blocks from the heap (mmap
    threshold), so numpy's temporaries stop costing page faults."""
    libc = ctypes.CDLL("libc.so.6")
    m_trim_threshold, m_mmap_threshold = -1, -3
    libc.mallopt(m_trim_threshold, 1 << 30)
    libc.mallopt(m_mmap_threshold, 1 << 26)


def _limbs() -> np.ndarray:
    """(N_LIMBS, 5) limb shapes (a0, b0, a1, b1, length) in metres: the default body model."""
    return np.array([[*limb.bottom, *limb.top, limb.length] for limb in BodyModelConfig().limbs])


def _clouds(rng: np.random.Generator, shapes: np.ndarray, limb: np.ndarray) -> dict[str, np.ndarray]:
    a0, b0, a1, b1, length = shapes[limb].T
    theta = rng.uniform(-np.pi, np.pi, N_POINTS)
    s = rng.uniform(0.0, 1.0, N_POINTS)
    surface = np.stack([(a0 + s * (a1 - a0)) * np.cos(theta), (b0 + s * (b1 - b0)) * np.sin(theta),
                        s * length], axis=1)
    near = surface + rng.normal(scale=0.02, size=surface.shape)
    spread = rng.normal(scale=0.1, size=surface.shape) + np.stack([0 * length, 0 * length, length / 2], 1)
    return {"near surface (2 cm noise)": near, "spread (10 cm around the axis)": spread}


def main() -> None:
    print("glibc default allocator settings")
    _run()
    _keep_freed_memory()
    print("glibc keeping freed memory (mallopt)")
    _run()


def _run() -> None:
    rng = np.random.default_rng(0)
    shapes = _limbs()
    limb = rng.integers(0, N_LIMBS, N_POINTS)
    params = tuple(shapes[limb].T)
    print(f"  closest_points_on_frustum: {N_POINTS} points over {N_LIMBS} limbs")
    for name, cloud in _clouds(rng, shapes, limb).items():
        exact = closest_points_on_frustum(cloud, *params)[1]
        print(f"    cloud: {name}")
        for steps in (None, 0, 1, 2, 3, 4, 5, 6):
            seconds = _best_time(lambda: closest_points_on_frustum(cloud, *params, newton_steps=steps))
            error = np.abs(closest_points_on_frustum(cloud, *params, newton_steps=steps)[1] - exact)
            label = "converged" if steps is None else f"{steps} steps"
            print(f"      {label:>10}: {seconds * 1e3:6.2f} ms  {N_POINTS / seconds / 1e6:5.2f} M points/s  "
                  f"max error {error.max():.1e} m  99th percentile {np.quantile(error, 0.99):.1e} m")

    n_corr = 2000
    group = np.repeat(np.arange(N_LIMBS), n_corr)
    model = rng.normal(size=(len(group), 3))
    data = model + rng.normal(scale=0.01, size=model.shape)
    weights = rng.uniform(0.5, 1.0, len(group))
    seconds = _best_time(lambda: horn_batch(model, data, weights, group, N_LIMBS))
    print(f"  horn_batch: {N_LIMBS} limbs x {n_corr} correspondences: {seconds * 1e3:.2f} ms")


if __name__ == "__main__":
    main()

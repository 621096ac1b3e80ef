"""The tracker's geometry: closest points on the limbs' degenerate cylinders, weighted Horn.

Each limb of the body model is a "degenerate cylinder" (paper section III-C): two parallel,
unrotated ellipses joined by straight lines, i.e. an elliptic frustum whose semi-axes vary
linearly along its axis. The ICP loop (section IV-B.4, the most time-consuming step) asks, for
every data point of every limb at once, for the closest point on that limb's closed surface;
section III-B then needs the rigid motion that best moves the model points onto the data
points (Horn 1987, with weights), for every limb at once. All functions are vectorised over
points and limbs: every limb parameter may be a scalar or one value per point.
"""

from __future__ import annotations

import numpy as np


def closest_points_on_frustum(points, a0, b0, a1, b1, length) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the closed surface of elliptic frustums (lateral surface + both caps).

    points: (N, 3) in the frustum frame: axis z, bottom ellipse (a0 along x, b0 along y) at
    z = 0, top ellipse (a1, b1) at z = length. a0, b0, a1, b1, length: scalars or (N,) arrays,
    metres, all > 0. Returns (closest (N, 3), distance (N,)); points inside the solid map to the
    nearest surface point too.
    """
    raise NotImplementedError("closest_points_on_frustum: being implemented (issue 3)")


def horn(model, data, weights) -> tuple[np.ndarray, np.ndarray]:
    """Weighted absolute orientation (Horn 1987, unit quaternions, closed form).

    model, data: (N, 3); weights: (N,) >= 0. Returns (R (3, 3), t (3,)) minimising
    sum_i w_i |R model_i + t - data_i|^2 (so R, t move the model onto the data).
    """
    raise NotImplementedError("horn: being implemented (issue 3)")


def horn_batch(model, data, weights, group, n_groups) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """horn() for many limbs at once: group (N,) int in [0, n_groups) says which limb each
    correspondence belongs to. Returns R (n_groups, 3, 3), t (n_groups, 3); a group with fewer
    than 3 non-degenerate correspondences or zero weight gets the identity (and a group with
    points all at one place gets the pure translation), with a boolean `valid` mask as a third
    return value: (R, t, valid).
    """
    raise NotImplementedError("horn_batch: being implemented (issue 3)")


def closest_points_on_lines(points, origins, directions) -> np.ndarray:
    """(N, 3) closest point on each line (origin (N,3), unit direction (N,3)) to points (N,3)."""
    p = np.asarray(points, dtype=np.float64)
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    return o + np.einsum("ij,ij->i", p - o, d)[:, None] * d

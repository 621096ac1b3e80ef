"""Compiled (numba) kernels of the ICP loop: the per-point work of section IV-B, steps 1-7.

The numpy functions of ``geometry`` and ``loop`` are the reference; these kernels do the same
arithmetic point by point, so a frame's fit agrees with the reference to rounding
(tests/test_tracker_kernels.py compares them on random inputs, scripts/check_equivalence.py on a
whole session). What they add is speed: numpy spends most of a frame dispatching ~100 calls on
arrays of a few hundred points; here one call does one whole step for all points and limbs.

- :func:`correspond`: steps 1-4 of one iteration (whole-body box on the survivors, limb boxes
  with the overlap policy, downsampling, closest points on the frustums within the maximum
  distance) in one pass, giving the iteration's data correspondences.
- :func:`fit`: steps 5 and 7 (rays' closest points, Horn's weighted closed form per limb), the
  poses' update and the quality measure before and after it.
- :func:`frame_filter`: the frame's first whole-body box and floor test on the full cloud.
- :func:`bin_offsets`, :func:`bin_cells`, :func:`range_grid`, :func:`range_lookup`,
  :func:`near_surface_within`: the whole-body evidence's range images (the binning's
  trigonometry stays numpy's) and its explained points (``evidence``), outside the loop.
- :func:`band_targets`, :func:`twist_targets`: step 6, the bands' midpoints and the joint
  limits' targets and weights of one iteration (``joints.Bands.targets``).

The closest point on a frustum follows ``geometry.closest_points_on_frustum`` step by step
(fold into the quadrant, the cross-section start, safeguarded Newton on the angle, the searches
from both ends of the quadrant and from the rims, the caps); see that module for why.

Compilation: on first use, kept on disk by numba (``cache=True``, in ``__pycache__`` next to
this file or numba's user cache); ``scripts/setup.sh`` warms that cache with :func:`warm_up`.
numba checks only this file for changes: the constants and ``ruling_derivatives`` taken from
``geometry`` are frozen into the cached code, so after changing those, touch this file (or
delete its ``__pycache__``).
All kernels release the GIL (``nogil``), so front-ends of the next frame can run meanwhile.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from voodoo_cli.tracker.geometry import (BRACKET_TOLERANCE, FAR_SIZES, LEAN_TOLERANCE,
                                         MAX_NEWTON_STEPS, MAX_STEP, NEWTON_TOLERANCE,
                                         RANK_TOLERANCE, horn_sums, ruling_derivatives)

#: Overlap policy codes (the order of loop.OVERLAP_POLICIES).
SHARED, EXCLUSIVE, ADJACENT = 0, 1, 2
#: Correspondence kind of body points (loop.KINDS): they pass the whole-body box always.
_BODY = 1

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_END_C = 1.0 / math.hypot(1.0, 1e-6)  # the quadrant's ends as start angles, kept off the end
_END_S = 1e-6 / math.hypot(1.0, 1e-6)


# --- closest points on one frustum (scalar, one point) ---------------------------------------
@njit(**_JIT)
def _clip01(v):
    return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


@njit(**_JIT)
def _initial_angle(qx, qy, pz, a0, b0, da, db, length):
    s0 = _clip01(pz / length)
    a = a0 + s0 * da
    b = b0 + s0 * db
    scaled = math.sqrt((qx / a) * (qx / a) + (qy / b) * (qy / b))
    ray = math.sqrt(qx * qx + qy * qy) / (scaled if scaled > 0.0 else 1.0)
    t = max((scaled - 1.0) * ray * math.sqrt(a * b), -0.5 * min(a, b) ** 2)
    gc = a * qx * (b * b + t)
    gs = b * qy * (a * a + t)
    gc, gs = max(gc, 1e-12 * gs), max(gs, 1e-12 * gc)
    if gc == 0.0:
        gc = gs = 1.0
    norm = 1.0 / math.sqrt(gc * gc + gs * gs)
    return gc * norm, gs * norm


_ruling_derivatives = njit(inline="always", **_JIT)(ruling_derivatives)


@njit(**_JIT)
def _ruling_point(qx, qy, pz, a0, b0, da, db, length, c, sn):
    """Closest point (x, y, z) on the ruling at angle (c, sn) and its squared distance."""
    dx = da * c
    dy = db * sn
    raw = ((qx - a0 * c) * dx + (qy - b0 * sn) * dy + pz * length) / (dx * dx + dy * dy
                                                                     + length * length)
    s = _clip01(raw)
    x = (a0 + s * da) * c
    y = (b0 + s * db) * sn
    z = s * length
    return x, y, z, (x - qx) ** 2 + (y - qy) ** 2 + (z - pz) ** 2


@njit(**_JIT)
def _search_angle(qx, qy, pzl, a0, b0, da, db, l2, c, sn):
    """geometry._search_angles for one point (the default mode): safeguarded Newton steps on
    g'(theta) until an accepted step is below NEWTON_TOLERANCE or the bracket below
    BRACKET_TOLERANCE, at most MAX_NEWTON_STEPS."""
    lo_c, lo_s, hi_c, hi_s = 1.0, 0.0, 0.0, 1.0
    for _ in range(MAX_NEWTON_STEPS):
        dx = da * c
        dy = db * sn
        squared_length = dx * dx + dy * dy + l2
        raw = ((qx - a0 * c) * dx + (qy - b0 * sn) * dy + pzl) / squared_length
        s = _clip01(raw)
        f_t, f_tt, f_ts = _ruling_derivatives(qx, qy, a0, b0, da, db, c, sn, s, dx, dy)
        g_tt = f_tt - (f_ts * f_ts / squared_length if s == raw else 0.0)
        below = f_t < 0.0
        if below:
            lo_c, lo_s = c, sn
        else:
            hi_c, hi_s = c, sn
        step = f_t / g_tt
        if step > MAX_STEP:
            step = MAX_STEP
        elif step < -MAX_STEP:
            step = -MAX_STEP
        norm = 1.0 / math.sqrt(1.0 + step * step)
        nc = (c + step * sn) * norm
        ns = (sn - step * c) * norm
        if below:
            ok = g_tt > 0.0 and nc * hi_s - ns * hi_c >= 0.0
        else:
            ok = g_tt > 0.0 and lo_c * ns - lo_s * nc >= 0.0
        if ok:
            c, sn = nc, ns
        else:
            bc = lo_c + hi_c
            bs = lo_s + hi_s
            norm = 1.0 / math.sqrt(bc * bc + bs * bs)
            c, sn = bc * norm, bs * norm
        if (ok and abs(step) < NEWTON_TOLERANCE) or lo_c * hi_s - lo_s * hi_c < BRACKET_TOLERANCE:
            break
    return c, sn


@njit(**_JIT)
def _lateral_point(qx, qy, pz, a0, b0, da, db, length, c, sn):
    x, y, z, d2 = _ruling_point(qx, qy, pz, a0, b0, da, db, length, c, sn)
    if qx == 0.0 and qy == 0.0:  # on the axis: the better ruling of the quadrant's ends
        xx, xy, xz, xd2 = _ruling_point(qx, qy, pz, a0, b0, da, db, length, 1.0, 0.0)
        yx, yy, yz, yd2 = _ruling_point(qx, qy, pz, a0, b0, da, db, length, 0.0, 1.0)
        if xd2 <= yd2:
            return xx, xy, xz, xd2
        return yx, yy, yz, yd2
    return x, y, z, d2


@njit(**_JIT)
def closest_point(px, py, pz, a0, b0, a1, b1, length):
    """The closest point (x, y, z) on the closed frustum surface to (px, py, pz) in its frame,
    and its distance: ``geometry.closest_points_on_frustum`` for one point."""
    qx, qy = abs(px), abs(py)
    da, db = a1 - a0, b1 - b0
    pzl, l2 = pz * length, length * length
    c, sn = _initial_angle(qx, qy, pz, a0, b0, da, db, length)
    c, sn = _search_angle(qx, qy, pzl, a0, b0, da, db, l2, c, sn)
    x, y, z, d2 = _lateral_point(qx, qy, pz, a0, b0, da, db, length, c, sn)
    size = max(a0, b0, a1, b1, length)
    if abs(da - db) > LEAN_TOLERANCE * length or d2 > (FAR_SIZES * size) ** 2:
        for k in range(2):
            c, sn = (_END_C, _END_S) if k == 0 else (_END_S, _END_C)
            c, sn = _search_angle(qx, qy, pzl, a0, b0, da, db, l2, c, sn)
            nx, ny, nz, nd2 = _lateral_point(qx, qy, pz, a0, b0, da, db, length, c, sn)
            if nd2 < d2:
                x, y, z, d2 = nx, ny, nz, nd2
    radius = math.sqrt(qx * qx + qy * qy)
    for k in range(2):  # the rims: bottom, then top
        rim_a, rim_b, rim_z = (a0, b0, 0.0) if k == 0 else (a1, b1, length)
        ring_gap = max(0.0, radius - max(rim_a, rim_b), min(rim_a, rim_b) - radius)
        dz = pz - rim_z
        if not dz * dz + ring_gap * ring_gap < d2:
            continue
        c, sn = _initial_angle(qx, qy, 0.0, rim_a, rim_b, 0.0, 0.0, 1.0)
        c, sn = _search_angle(qx, qy, 0.0, rim_a, rim_b, 0.0, 0.0, 1.0, c, sn)
        rim_x, rim_y = rim_a * c, rim_b * sn
        rim_d2 = (rim_x - qx) ** 2 + (rim_y - qy) ** 2 + dz * dz
        if rim_d2 < d2:
            x, y, z, d2 = rim_x, rim_y, rim_z, rim_d2
        c, sn = _search_angle(qx, qy, pzl, a0, b0, da, db, l2, c, sn)
        nx, ny, nz, nd2 = _lateral_point(qx, qy, pz, a0, b0, da, db, length, c, sn)
        if nd2 < d2:
            x, y, z, d2 = nx, ny, nz, nd2
    bottom = pz * pz if (qx / a0) ** 2 + (qy / b0) ** 2 <= 1.0 else np.inf
    top = (length - pz) ** 2 if (qx / a1) ** 2 + (qy / b1) ** 2 <= 1.0 else np.inf
    cap = min(bottom, top)
    if cap < d2:
        x, y, z = qx, qy, (0.0 if bottom <= top else length)
    return math.copysign(x, px), math.copysign(y, py), z, math.sqrt(min(cap, d2))


@njit(**_JIT)
def closest_points_on_frustums(points, limb, a0, b0, a1, b1, length):
    """Closest points (N, 3) and distances (N,) of the (N, 3) points, each in the frame of its
    limb ``limb`` (N,) whose frustum parameters are a0 ... length (L,)."""
    n = len(points)
    closest = np.empty((n, 3))
    distance = np.empty(n)
    for i in range(n):
        j = limb[i]
        x, y, z, d = closest_point(points[i, 0], points[i, 1], points[i, 2],
                                   a0[j], b0[j], a1[j], b1[j], length[j])
        closest[i, 0], closest[i, 1], closest[i, 2] = x, y, z
        distance[i] = d
    return closest, distance


# --- steps 1 to 3 ------------------------------------------------------------------------
@njit(**_JIT)
def body_box(rot, trans, a0, b0, a1, b1, length, margin):
    """loop.body_box: lo (3,), hi (3,) of all limbs' boxes in world, enlarged by ``margin``."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for j in range(len(rot)):
        ax, by = max(a0[j], a1[j]), max(b0[j], b1[j])
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                for z in (0.0, length[j]):
                    x, y = sx * ax, sy * by
                    for k in range(3):
                        w = rot[j, k, 0] * x + rot[j, k, 1] * y + rot[j, k, 2] * z + trans[j, k]
                        lo[k] = min(lo[k], w)
                        hi[k] = max(hi[k], w)
    return lo - margin, hi + margin


@njit(inline="always", **_JIT)
def _in_box(points, i, centre, half):
    return (abs(points[i, 0] - centre[0]) <= half[0] and abs(points[i, 1] - centre[1]) <= half[1]
            and abs(points[i, 2] - centre[2]) <= half[2])


@njit(**_JIT)
def _limb_offsets(rot, trans):
    """(L, 3) R^T t per limb, as loop.to_limb_frames subtracts it."""
    offset = np.empty((len(rot), 3))
    for j in range(len(rot)):
        for k in range(3):
            offset[j, k] = rot[j, 0, k] * trans[j, 0] + rot[j, 1, k] * trans[j, 1] + rot[j, 2, k] * trans[j, 2]
    return offset


@njit(**_JIT)
def assign_to_limbs(points, rot, trans, a0, b0, a1, b1, length, adjacent, margin, policy):
    """loop.assign_to_limbs on world points (N, 3): (point (M,), limb (M,), local (M, 3)) with
    the point in that limb's frame; pairs in numpy's order (by limb for shared and adjacent,
    by point for exclusive)."""
    n_limbs, n = len(rot), len(points)
    offset = _limb_offsets(rot, trans)
    inside = np.empty((n_limbs, n), dtype=np.bool_)
    xs, ys, zs = points[:, 0].copy(), points[:, 1].copy(), points[:, 2].copy()
    best = np.full(n, np.inf)
    nearest = np.full(n, -1, dtype=np.int64)
    for j in range(n_limbs):  # limb by limb, point by point: a loop the compiler vectorises
        box_x, box_y = max(a0[j], a1[j]) + margin, max(b0[j], b1[j]) + margin
        half_z, length_j = 0.5 * length[j], length[j]
        r0, r1 = 0.5 * (a0[j] + b0[j]), 0.5 * (a1[j] + b1[j])
        taper = (r1 - r0) / length_j
        r00, r10, r20, r01, r11, r21, r02, r12, r22 = (rot[j, 0, 0], rot[j, 1, 0], rot[j, 2, 0],
                                                       rot[j, 0, 1], rot[j, 1, 1], rot[j, 2, 1],
                                                       rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2])
        o0, o1, o2 = offset[j, 0], offset[j, 1], offset[j, 2]
        for i in range(n):
            px, py, pz = xs[i], ys[i], zs[i]
            x = (r00 * px + r10 * py + r20 * pz) - o0
            y = (r01 * px + r11 * py + r21 * pz) - o1
            z = (r02 * px + r12 * py + r22 * pz) - o2
            box = (abs(x) <= box_x) & (abs(y) <= box_y) & (abs(z - half_z) <= half_z + margin)
            inside[j, i] = box
            # the nearest containing limb by loop.approximate_surface_distance (first on ties)
            zc = min(max(z, 0.0), length_j)
            dz = z - zc
            d = math.sqrt(x * x + y * y + dz * dz) - (zc * taper + r0)
            better = box & ((d < best[i]) | (nearest[i] < 0))
            best[i] = d if better else best[i]
            nearest[i] = j if better else nearest[i]
    m = 0
    for j in range(n_limbs):
        for i in range(n):
            m += inside[j, i]
    point = np.empty(m, dtype=np.int64)
    limb = np.empty(m, dtype=np.int64)
    m = 0
    if policy == EXCLUSIVE:
        for i in range(n):
            if nearest[i] >= 0:
                point[m], limb[m] = i, nearest[i]
                m += 1
    else:
        for j in range(n_limbs):
            for i in range(n):
                if inside[j, i] and (policy == SHARED or adjacent[j, nearest[i]]):
                    point[m], limb[m] = i, j
                    m += 1
    point, limb = point[:m], limb[:m]
    local = np.empty((m, 3))
    for k in range(m):  # the same arithmetic as the box test's
        i, j = point[k], limb[k]
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for c in range(3):
            local[k, c] = (rot[j, 0, c] * px + rot[j, 1, c] * py + rot[j, 2, c] * pz) - offset[j, c]
    return point, limb, local


@njit(**_JIT)
def near_surface(points, surface, radius):
    """(N,) bool: points within ``radius`` of any of the (S, 3) surface samples; the answer of
    loop.near_model_surface (Open3D's KD-tree), see :func:`near_surface_within`."""
    return near_surface_within(points, surface, np.full(len(points), radius))


@njit(**_JIT)
def near_surface_within(points, surface, radii):
    """(N,) bool: each point within its own ``radii`` (N,) of any of the (S, 3) surface
    samples; loop.near_model_surface's answer (Open3D's KD-tree) from a uniform grid of cells
    at least the largest radius wide, where a point's near samples lie in its own cell and the
    26 around it."""
    n, n_samples = len(points), len(surface)
    near = np.zeros(n, dtype=np.bool_)
    if n == 0 or n_samples == 0:
        return near
    reach = radii.max()
    lo = np.empty(3)
    shape = np.empty(3, dtype=np.int64)
    extent = 0.0
    for c in range(3):
        extent = max(extent, surface[:, c].max() - surface[:, c].min() + 2.0 * reach)
    # any cell at least the reach wide will do; at most ~128 cells a side keeps the grid small
    size = max(reach, extent / 128.0, 1e-9)
    for c in range(3):
        lo[c] = surface[:, c].min() - reach
        shape[c] = int((surface[:, c].max() + reach - lo[c]) / size) + 1
    cell_of = np.empty(n_samples, dtype=np.int64)
    for s in range(n_samples):
        cx = int((surface[s, 0] - lo[0]) / size)
        cy = int((surface[s, 1] - lo[1]) / size)
        cz = int((surface[s, 2] - lo[2]) / size)
        cell_of[s] = (cx * shape[1] + cy) * shape[2] + cz
    surface = surface[np.argsort(cell_of)]  # samples cell by cell
    start = np.zeros(shape[0] * shape[1] * shape[2] + 1, dtype=np.int64)
    for s in range(n_samples):
        start[cell_of[s] + 1] += 1
    start = np.cumsum(start)
    for i in range(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        r2 = radii[i] * radii[i]
        fx, fy, fz = (px - lo[0]) / size, (py - lo[1]) / size, (pz - lo[2]) / size
        if not (fx >= 0.0 and fy >= 0.0 and fz >= 0.0
                and fx < shape[0] and fy < shape[1] and fz < shape[2]):
            continue  # outside the samples' box grown by the reach
        cx, cy, cz = int(fx), int(fy), int(fz)
        found = False
        own = (cx * shape[1] + cy) * shape[2] + cz
        for k in range(start[own], start[own + 1]):  # the own cell first: most points end here
            s = k
            if (surface[s, 0] - px) ** 2 + (surface[s, 1] - py) ** 2 + (surface[s, 2] - pz) ** 2 <= r2:
                found = True
                break
        for x in range(max(cx - 1, 0), min(cx + 2, shape[0])):
            if found:
                break
            for y in range(max(cy - 1, 0), min(cy + 2, shape[1])):
                for z in range(max(cz - 1, 0), min(cz + 2, shape[2])):
                    cell = (x * shape[1] + y) * shape[2] + z
                    for k in range(start[cell], start[cell + 1]):
                        s = k
                        d2 = ((surface[s, 0] - px) ** 2 + (surface[s, 1] - py) ** 2
                              + (surface[s, 2] - pz) ** 2)
                        if d2 <= r2:
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                break
        near[i] = found
    return near


# --- the posed model surface (evidence) -----------------------------------------------------
@njit(**_JIT)
def posed_samples(rot, trans, limb, local, normal):
    """evidence.posed_surface_reference: the (S, 3) surface samples ``local`` and their unit
    normals ``normal`` of limbs ``limb`` (S,) in world at poses ``rot`` (L, 3, 3), ``trans``
    (L, 3); numpy's numbers to the bit (``einsum("mij,mj->mi")`` sums the three products x, y,
    z in vector lanes, (x + z) + y, as :func:`bin_offsets` says), without its (S, 3, 3) copy of
    the rotations."""
    n = limb.shape[0]
    world = np.empty((n, 3))
    world_normal = np.empty((n, 3))
    for s in range(n):
        j = limb[s]
        x, y, z = local[s, 0], local[s, 1], local[s, 2]
        nx, ny, nz = normal[s, 0], normal[s, 1], normal[s, 2]
        for i in range(3):
            world[s, i] = ((rot[j, i, 0] * x + rot[j, i, 2] * z) + rot[j, i, 1] * y) + trans[j, i]
            world_normal[s, i] = (rot[j, i, 0] * nx + rot[j, i, 2] * nz) + rot[j, i, 1] * ny
    return world, world_normal


@njit(**_JIT)
def facing_samples(world, world_normal, origin, cos):
    """evidence.facing_reference: (S,) bool, the samples whose normal's dot product with the
    ray to ``origin`` exceeds ``cos`` times the ray's length; numpy's numbers to the bit
    (``einsum`` sums (x + z) + y, ``np.linalg.norm`` (x + y) + z)."""
    n = world.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for s in range(n):
        t0, t1, t2 = origin[0] - world[s, 0], origin[1] - world[s, 1], origin[2] - world[s, 2]
        dot = (world_normal[s, 0] * t0 + world_normal[s, 2] * t2) + world_normal[s, 1] * t1
        out[s] = dot > cos * math.sqrt((t0 * t0 + t1 * t1) + t2 * t2)
    return out


@njit(**_JIT)
def view_marks(cell, offset, top, bottom, index, seen, beyond):
    """evidence.limb_in_view's marks of one view, in place: of the (K, 2) bins of the samples
    ``index`` (K,), those within the view's width (its A columns, one beyond either side) and
    within their column's elevation span ``bottom``..``top`` (A,), one bin beyond, are
    ``seen``; the others within its width ``beyond`` (unless seen)."""
    columns = top.shape[0]
    for k in range(cell.shape[0]):
        c0, c1 = cell[k, 0] - offset[0], cell[k, 1] - offset[1]
        if c0 < -1 or c0 > columns:
            continue
        column = min(max(c0, 0), columns - 1)
        if bottom[column] - 1 <= c1 <= top[column] + 1:
            seen[index[k]] = True
        else:
            beyond[index[k]] = True


@njit(**_JIT)
def limb_marks(limb, seen, beyond, faces, n_limbs):
    """evidence.limb_in_view's counts per limb (L,) int64 of the (S,) marks: seen, beyond and
    not seen, facing (``np.bincount``'s)."""
    inside = np.zeros(n_limbs, dtype=np.int64)
    outside = np.zeros(n_limbs, dtype=np.int64)
    facing = np.zeros(n_limbs, dtype=np.int64)
    for s in range(limb.shape[0]):
        j = limb[s]
        if seen[s]:
            inside[j] += 1
        elif beyond[s]:
            outside[j] += 1
        if faces[s]:
            facing[j] += 1
    return inside, outside, facing


# --- range images (evidence) -----------------------------------------------------------------
@njit(**_JIT)
def bin_offsets(points, origin):
    """evidence._bins before its trigonometry: of (N, 3) points seen from ``origin`` (3,), the
    offsets ``points - origin`` (N, 3), the ranges (N,) and the sines of the elevations (N,),
    clipped to [-1, 1]; numpy's numbers to the bit (the same operations in the same order:
    numpy's ``einsum`` sums the three squares x, y, z in vector lanes, (x + z) + y, on
    machines with AVX2 or AVX-512; NaN propagates as ``np.maximum`` and ``np.clip`` pass it;
    tests/test_tracker_kernels.py holds it to the numpy function)."""
    n = points.shape[0]
    d = np.empty((n, 3))
    rng = np.empty(n)
    sine = np.empty(n)
    for i in range(n):
        d0 = points[i, 0] - origin[0]
        d1 = points[i, 1] - origin[1]
        d2 = points[i, 2] - origin[2]
        d[i, 0], d[i, 1], d[i, 2] = d0, d1, d2
        r = math.sqrt((d0 * d0 + d2 * d2) + d1 * d1)
        rng[i] = r
        s = d2 / (r if (r >= 1e-12 or r != r) else 1e-12)
        sine[i] = -1.0 if s < -1.0 else (1.0 if s > 1.0 else s)
    return d, rng, sine


@njit(**_JIT)
def bin_cells(azimuth, elevation, bin_rad):
    """evidence._bins after its trigonometry: the (N, 2) int bins ``floor(angle / bin_rad)``
    of the (N,) azimuths and elevations (radians)."""
    n = azimuth.shape[0]
    cell = np.empty((n, 2), dtype=np.int64)
    for i in range(n):
        cell[i, 0] = np.int64(np.floor(azimuth[i] / bin_rad))
        cell[i, 1] = np.int64(np.floor(elevation[i] / bin_rad))
    return cell


@njit(**_JIT)
def range_grid(cell, rng, sigma, with_sigma):
    """evidence.RangeImage.of after the binning: of (N, 2) bins (N > 0) and (N,) ranges, the
    first bin (2,), the nearest range per bin (A, E) (inf: empty) and, ``with_sigma``, the mean
    of the (N,) ``sigma`` per bin (A, E) (else a (1, 1) zero); the same numbers as
    ``np.minimum.at`` and ``np.bincount`` give (NaN ranges propagate as np.minimum does)."""
    n = len(rng)
    offset = np.empty(2, dtype=np.int64)
    offset[0], offset[1] = cell[0, 0], cell[0, 1]
    top0, top1 = cell[0, 0], cell[0, 1]
    for i in range(1, n):
        offset[0] = min(offset[0], cell[i, 0])
        offset[1] = min(offset[1], cell[i, 1])
        top0 = max(top0, cell[i, 0])
        top1 = max(top1, cell[i, 1])
    s0, s1 = top0 - offset[0] + 1, top1 - offset[1] + 1
    grid = np.full((s0, s1), np.inf)
    total = np.zeros((s0, s1) if with_sigma else (1, 1))
    count = np.zeros((s0, s1) if with_sigma else (1, 1), dtype=np.int64)
    for i in range(n):
        c0, c1 = cell[i, 0] - offset[0], cell[i, 1] - offset[1]
        r = rng[i]
        if r < grid[c0, c1] or r != r:
            grid[c0, c1] = r
        if with_sigma:
            total[c0, c1] += sigma[i]
            count[c0, c1] += 1
    if with_sigma:
        for a in range(s0):
            for e in range(s1):
                total[a, e] = total[a, e] / max(count[a, e], 1)
    return offset, grid, total


@njit(**_JIT)
def range_lookup(cell, offset, grid, sigma, with_sigma):
    """evidence.RangeImage.lookup_with_sigma after the binning: the range image's range (N,)
    of each of the (N, 2) bins (NaN outside it or where the bin is empty) and its mean depth
    error (N,) (0 there, and without ``with_sigma``)."""
    n = len(cell)
    data = np.full(n, np.nan)
    out_sigma = np.zeros(n)
    s0, s1 = grid.shape
    for i in range(n):
        c0, c1 = cell[i, 0] - offset[0], cell[i, 1] - offset[1]
        if c0 < 0 or c1 < 0 or c0 >= s0 or c1 >= s1:
            continue
        v = grid[c0, c1]
        if not np.isinf(v):
            data[i] = v
        if with_sigma:
            out_sigma[i] = sigma[c0, c1]
    return data, out_sigma


@njit(**_JIT)
def downsample(limb, n_limbs, factor, min_points, max_points):
    """loop.downsample: (M,) bool, which assigned points to keep."""
    counts = np.zeros(n_limbs, dtype=np.int64)
    for j in limb:
        counts[j] += 1
    target = np.empty(n_limbs, dtype=np.int64)
    for j in range(n_limbs):
        target[j] = min(min(max(np.rint(counts[j] * factor), min_points), max_points), counts[j])
    rank = np.zeros(n_limbs, dtype=np.int64)
    keep = np.empty(len(limb), dtype=np.bool_)
    for i in range(len(limb)):
        j = limb[i]
        n, k, r = max(counts[j], 1), target[j], rank[j]
        keep[i] = (r + 1) * k // n > r * k // n
        rank[j] += 1
    return keep


@njit(**_JIT)
def _refilter(cloud, cloud_kind, alive, rot, trans, a0, b0, a1, b1, length, margin):
    """Step 1 of a later iteration: the whole-body box again on the survivors (in place)."""
    lo, hi = body_box(rot, trans, a0, b0, a1, b1, length, margin)
    c0, c1, c2 = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])
    h0, h1, h2 = 0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1]), 0.5 * (hi[2] - lo[2])
    for i in range(len(cloud)):
        if alive[i] and cloud_kind[i] != _BODY:
            alive[i] = (abs(cloud[i, 0] - c0) <= h0 and abs(cloud[i, 1] - c1) <= h1
                        and abs(cloud[i, 2] - c2) <= h2)


@njit(**_JIT)
def correspond(cloud, cloud_w, cloud_kind, alive, refilter, rot, trans, a0, b0, a1, b1, length,
               adjacent, body_margin, limb_margin, policy, limb_points, limb_w, limb_limb,
               factor, min_points, max_points, max_distance):
    """Steps 1-4 of one iteration; the data correspondences (data (M, 3) world, model (M, 3)
    closest points in their limb's frame, weight (M,), kind (M,), limb (M,)).

    ``alive`` (N,) marks the cloud points that passed every earlier whole-body box of the
    frame; with ``refilter`` the box is tested again (in place; body points always pass).
    ``limb_points`` (K, 3) world with their weights and limbs join after the assignment.
    """
    if refilter:
        _refilter(cloud, cloud_kind, alive, rot, trans, a0, b0, a1, b1, length, body_margin)
    index = np.nonzero(alive)[0]
    point, limb, local = assign_to_limbs(cloud[index], rot, trans, a0, b0, a1, b1, length,
                                         adjacent, limb_margin, policy)
    n_free, n_given = len(point), len(limb_limb)
    all_limb = np.concatenate((limb, limb_limb))
    keep = downsample(all_limb, len(rot), factor, min_points, max_points)
    m = n_free + n_given
    data = np.empty((m, 3))
    model = np.empty((m, 3))
    weight = np.empty(m)
    kind = np.empty(m, dtype=np.int64)
    out_limb = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(m):
        if not keep[i]:
            continue
        j = all_limb[i]
        if i < n_free:
            src = index[point[i]]
            px, py, pz = cloud[src, 0], cloud[src, 1], cloud[src, 2]
            x, y, z = local[i, 0], local[i, 1], local[i, 2]
            w, kd = cloud_w[src], cloud_kind[src]
        else:  # a limb point: R^T (p - t)
            g = i - n_free
            px, py, pz = limb_points[g, 0], limb_points[g, 1], limb_points[g, 2]
            e0, e1, e2 = px - trans[j, 0], py - trans[j, 1], pz - trans[j, 2]
            x = rot[j, 0, 0] * e0 + rot[j, 1, 0] * e1 + rot[j, 2, 0] * e2
            y = rot[j, 0, 1] * e0 + rot[j, 1, 1] * e1 + rot[j, 2, 1] * e2
            z = rot[j, 0, 2] * e0 + rot[j, 1, 2] * e1 + rot[j, 2, 2] * e2
            w, kd = limb_w[g], 2  # loop.LIMB
        cx, cy, cz, d = closest_point(x, y, z, a0[j], b0[j], a1[j], b1[j], length[j])
        if not d <= max_distance:
            continue
        data[k, 0], data[k, 1], data[k, 2] = px, py, pz
        model[k, 0], model[k, 1], model[k, 2] = cx, cy, cz
        weight[k], kind[k], out_limb[k] = w, kd, j
        k += 1
    return data[:k], model[:k], weight[:k], kind[:k], out_limb[:k]


@njit(**_JIT)
def frame_filter(points, weights, rot, trans, a0, b0, a1, b1, length, margin, floor_height,
                 prune, surface_local, surface_limb, radius):
    """The frame's first step 1 on the (N, 3) world points and their (N,) weights: those in
    the enlarged whole-body box, above the floor height and, with ``prune``, within ``radius``
    of the model surface samples (``surface_local`` (S, 3) in the frames of their
    ``surface_limb``). Returns the kept points (K, 3) and weights (K,)."""
    lo, hi = body_box(rot, trans, a0, b0, a1, b1, length, margin)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    keep = np.empty(len(points), dtype=np.bool_)
    for i in range(len(points)):
        keep[i] = _in_box(points, i, centre, half) and points[i, 2] > floor_height
    if prune:
        index = np.nonzero(keep)[0]
        surface = np.empty((len(surface_limb), 3))
        for s in range(len(surface_limb)):
            surface[s, 0], surface[s, 1], surface[s, 2] = _world(rot, trans, surface_limb[s],
                                                                 surface_local, s)
        keep[index] = near_surface(points[index], surface, radius)
    index = np.nonzero(keep)[0]
    return points[index], weights[index]


# --- steps 5 and 7 -----------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _world(rot, trans, j, p, i):
    """Point i of the (N, 3) ``p``, in the frame of limb j, in world: (x, y, z)."""
    x, y, z = p[i, 0], p[i, 1], p[i, 2]
    return (rot[j, 0, 0] * x + rot[j, 0, 1] * y + rot[j, 0, 2] * z + trans[j, 0],
            rot[j, 1, 0] * x + rot[j, 1, 1] * y + rot[j, 1, 2] * z + trans[j, 1],
            rot[j, 2, 0] * x + rot[j, 2, 1] * y + rot[j, 2, 2] * z + trans[j, 2])


@njit(**_JIT)
def _mean_squared(rot, trans, model, data, weight, limb, n):
    """The quality measure of section III-B over the first n correspondences."""
    total, sum_w = 0.0, 0.0
    for i in range(n):
        x, y, z = _world(rot, trans, limb[i], model, i)
        total += weight[i] * ((x - data[i, 0]) ** 2 + (y - data[i, 1]) ** 2
                              + (z - data[i, 2]) ** 2)
        sum_w += weight[i]
    return total / max(sum_w, 1e-12)


@njit(**_JIT)
def _largest_eigenvector(a):
    """The two largest eigenvalues of the symmetric 4 x 4 ``a`` (overwritten) and the unit
    eigenvector of the largest, by cyclic Jacobi rotations (Golub & Van Loan 8.5): accurate
    to rounding, and much quicker to compile than LAPACK's eigh through numba."""
    v = np.eye(4)
    for _ in range(50):
        off = 0.0
        for p in range(3):
            for q in range(p + 1, 4):
                off += a[p, q] * a[p, q]
        if off == 0.0 or off < 1e-36 * (a[0, 0] ** 2 + a[1, 1] ** 2 + a[2, 2] ** 2 + a[3, 3] ** 2):
            break
        for p in range(3):
            for q in range(p + 1, 4):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(4):  # a <- a J
                    akp, akq = a[k, p], a[k, q]
                    a[k, p], a[k, q] = c * akp - s * akq, s * akp + c * akq
                for k in range(4):  # a <- J^T a
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k], a[q, k] = c * apk - s * aqk, s * apk + c * aqk
                for k in range(4):
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p], v[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    first, second = -np.inf, -np.inf
    best = 0
    for k in range(4):
        if a[k, k] > first:
            first, second, best = a[k, k], first, k
        elif a[k, k] > second:
            second = a[k, k]
    return first, second, v[:, best].copy()


@njit(**_JIT)
def horn_batch(model, data, weights, group, n_groups):
    """geometry.horn_batch: (R (G, 3, 3), t (G, 3), valid (G,)), the same sums in the same
    order (exact group means first, then the centred products: geometry.horn_sums)."""
    total, count, m_mean, d_mean, sums = horn_sums(model, data, weights, group, n_groups)
    safe = np.where(total > 0, total, 1.0)
    rotation = np.empty((n_groups, 3, 3))
    translation = np.empty((n_groups, 3))
    valid = np.empty(n_groups, dtype=np.bool_)
    horn = np.empty((4, 4))
    for g in range(n_groups):
        sxx, sxy, sxz = sums[g, 0], sums[g, 1], sums[g, 2]
        syx, syy, syz = sums[g, 3], sums[g, 4], sums[g, 5]
        szx, szy, szz = sums[g, 6], sums[g, 7], sums[g, 8]
        horn[0, 0], horn[0, 1], horn[0, 2], horn[0, 3] = sxx + syy + szz, syz - szy, szx - sxz, sxy - syx
        horn[1, 0], horn[1, 1], horn[1, 2], horn[1, 3] = syz - szy, sxx - syy - szz, sxy + syx, szx + sxz
        horn[2, 0], horn[2, 1], horn[2, 2], horn[2, 3] = szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy
        horn[3, 0], horn[3, 1], horn[3, 2], horn[3, 3] = sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz
        largest, second, q = _largest_eigenvector(horn)
        sigma_m = math.sqrt(sums[g, 9] / safe[g])
        sigma_d = math.sqrt(sums[g, 10] / safe[g])
        m_norm = math.sqrt(m_mean[g, 0] ** 2 + m_mean[g, 1] ** 2 + m_mean[g, 2] ** 2)
        d_norm = math.sqrt(d_mean[g, 0] ** 2 + d_mean[g, 1] ** 2 + d_mean[g, 2] ** 2)
        valid[g] = (count[g] >= 3 and total[g] > 0
                    and sigma_m > RANK_TOLERANCE * m_norm and sigma_d > RANK_TOLERANCE * d_norm
                    and largest - second > RANK_TOLERANCE * total[g] * sigma_m * sigma_d)
        if valid[g]:
            w, x, y, z = q[0], q[1], q[2], q[3]
            r = rotation[g]
            r[0, 0], r[0, 1], r[0, 2] = w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)
            r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)
            r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z
        else:
            rotation[g] = np.eye(3)
        for k in range(3):
            translation[g, k] = d_mean[g, k] - (rotation[g, k, 0] * m_mean[g, 0] + rotation[g, k, 1] * m_mean[g, 1]
                                                + rotation[g, k, 2] * m_mean[g, 2])
    return rotation, translation, valid


@njit(**_JIT)
def fit(corr_data, corr_model, corr_weight, corr_limb, fixed_model, fixed_limb, fixed_weight,
        relation_points, ray_origins, ray_directions, band_midpoints, n_anchors, rot, trans):
    """Steps 5 and 7 of one iteration and the poses' update.

    The correspondences are the data ones of :func:`correspond` followed by the frame's fixed
    ones: ``fixed_model`` (F, 3) in their limb's frame, in the order point relations, rays,
    bands, the prior's ``n_anchors`` anchors. Their data side is built here: the relations'
    points, each ray's closest point to its model point, ``band_midpoints``, each anchor where
    it is now. Returns (rotation (L, 3, 3), translation (L, 3), quality before, quality after,
    fixed data (F, 3)); limbs whose rotation Horn cannot determine keep their pose.
    """
    n_rel, n_ray, n_band = len(relation_points), len(ray_origins), len(band_midpoints)
    n_fixed = len(fixed_limb)
    fixed_data = np.empty((n_fixed, 3))
    fixed_data[:n_rel] = relation_points
    for r in range(n_ray):
        i = n_rel + r
        x, y, z = _world(rot, trans, fixed_limb[i], fixed_model, i)
        o, d = ray_origins, ray_directions
        along = (x - o[r, 0]) * d[r, 0] + (y - o[r, 1]) * d[r, 1] + (z - o[r, 2]) * d[r, 2]
        for k in range(3):
            fixed_data[i, k] = o[r, k] + along * d[r, k]
    fixed_data[n_rel + n_ray:n_rel + n_ray + n_band] = band_midpoints
    for i in range(n_fixed - n_anchors, n_fixed):
        fixed_data[i, 0], fixed_data[i, 1], fixed_data[i, 2] = _world(rot, trans, fixed_limb[i],
                                                                      fixed_model, i)
    model = np.concatenate((corr_model, fixed_model))
    data = np.concatenate((corr_data, fixed_data))
    weight = np.concatenate((corr_weight, fixed_weight))
    limb = np.concatenate((corr_limb, fixed_limb))
    n_quality = len(limb) - n_anchors
    before = _mean_squared(rot, trans, model, data, weight, limb, n_quality)
    new_rot, new_trans, valid = horn_batch(model, data, weight, limb, len(rot))
    rot_out, trans_out = rot.copy(), trans.copy()
    for j in range(len(rot)):
        if valid[j]:
            rot_out[j] = new_rot[j]
            trans_out[j] = new_trans[j]
    after = _mean_squared(rot_out, trans_out, model, data, weight, limb, n_quality)
    return rot_out, trans_out, before, after, fixed_data


# --- step 6: bands and joint limits ---------------------------------------------------------
@njit(inline="always", **_JIT)
def _apply(r, j, v0, v1, v2, i):
    """Component i of the (L, 3, 3) rotation r[j] applied to (v0, v1, v2)."""
    return r[j, i, 0] * v0 + r[j, i, 1] * v1 + r[j, i, 2] * v2


@njit(**_JIT)
def band_targets(rot, trans, parent, child, parent_points, child_points, weight, limit_parent,
                 limit_child, limit_rest, limit_centre, limit_axis, limit_lo, limit_hi,
                 cone_axis, cone_angle, limit_weight, limit_points):
    """joints.Bands.targets: the data side (2B + J*P, 3) world and the weights (2B + J*P,) of
    the bands (both ends pulled to the midpoint) and the joint limits (each limited child's
    axis points turned about the joint point into its range; weight 0 within it)."""
    n_bands, n_limits, n_points = len(parent), len(limit_parent), limit_points.shape[1]
    data = np.empty((2 * n_bands + n_limits * n_points, 3))
    out_weight = np.empty(2 * n_bands + n_limits * n_points)
    for b in range(n_bands):
        p, c = parent[b], child[b]
        for i in range(3):
            pe = _apply(rot, p, parent_points[b, 0], parent_points[b, 1], parent_points[b, 2], i) + trans[p, i]
            ce = _apply(rot, c, child_points[b, 0], child_points[b, 1], child_points[b, 2], i) + trans[c, i]
            data[b, i] = data[n_bands + b, i] = 0.5 * (pe + ce)
        out_weight[b] = out_weight[n_bands + b] = weight[b]
    rel = np.empty(3)
    z_rest = np.empty(3)
    z_parent = np.empty(3)
    turn = np.empty(3)
    centre = np.empty(3)
    turned = np.empty((3, 3))
    kx = np.empty((3, 3))
    for j in range(n_limits):
        p, c = limit_parent[j], limit_child[j]
        # the child's z in its rest frame on the parent: rest^T rp^T (rc e_z)
        for k in range(3):
            rel[k] = rot[p, 0, k] * rot[c, 0, 2] + rot[p, 1, k] * rot[c, 1, 2] + rot[p, 2, k] * rot[c, 2, 2]
        for i in range(3):
            z_rest[i] = limit_rest[j, 0, i] * rel[0] + limit_rest[j, 1, i] * rel[1] + limit_rest[j, 2, i] * rel[2]
        a0, a1, a2 = limit_axis[j, 0], limit_axis[j, 1], limit_axis[j, 2]
        theta = math.atan2(-z_rest[1] * a0 + z_rest[0] * a1, z_rest[2])
        excess = min(max(theta, limit_lo[j]), limit_hi[j]) - theta
        for i in range(3):
            turn[i] = _apply(rot, c, a0, a1, a2, i) * excess
            z_parent[i] = (limit_rest[j, i, 0] * z_rest[0] + limit_rest[j, i, 1] * z_rest[1]
                           + limit_rest[j, i, 2] * z_rest[2])
        x0, x1, x2 = cone_axis[j, 0], cone_axis[j, 1], cone_axis[j, 2]
        cosine = min(max(z_parent[0] * x0 + z_parent[1] * x1 + z_parent[2] * x2, -1.0), 1.0)
        outside = math.acos(cosine) - cone_angle[j]
        n0 = z_parent[1] * x2 - z_parent[2] * x1
        n1 = z_parent[2] * x0 - z_parent[0] * x2
        n2 = z_parent[0] * x1 - z_parent[1] * x0
        norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if outside > 0.0 and norm > 1e-9:
            scale = 1.0 / max(norm, 1e-12)
            n0, n1, n2 = n0 * scale, n1 * scale, n2 * scale
            for i in range(3):
                turn[i] += _apply(rot, p, n0, n1, n2, i) * outside
        # Rodrigues' formula of the turn (model.rotations_from_vectors)
        angle = math.sqrt(turn[0] * turn[0] + turn[1] * turn[1] + turn[2] * turn[2])
        inv = 1.0 / max(angle, 1e-300)
        k0, k1, k2 = turn[0] * inv, turn[1] * inv, turn[2] * inv
        sn, cs = math.sin(angle), 1.0 - math.cos(angle)
        kx[0, 0], kx[0, 1], kx[0, 2] = 0.0, -k2, k1
        kx[1, 0], kx[1, 1], kx[1, 2] = k2, 0.0, -k0
        kx[2, 0], kx[2, 1], kx[2, 2] = -k1, k0, 0.0
        for r in range(3):
            for q in range(3):
                kk = kx[r, 0] * kx[0, q] + kx[r, 1] * kx[1, q] + kx[r, 2] * kx[2, q]
                turned[r, q] = (1.0 if r == q else 0.0) + sn * kx[r, q] + cs * kk
        for i in range(3):
            centre[i] = _apply(rot, c, limit_centre[j, 0], limit_centre[j, 1], limit_centre[j, 2], i) + trans[c, i]
        active = angle > 1e-9
        for q in range(n_points):
            row = 2 * n_bands + j * n_points + q
            lp = limit_points[j, q]
            d0 = _apply(rot, c, lp[0], lp[1], lp[2], 0) + trans[c, 0] - centre[0]
            d1 = _apply(rot, c, lp[0], lp[1], lp[2], 1) + trans[c, 1] - centre[1]
            d2 = _apply(rot, c, lp[0], lp[1], lp[2], 2) + trans[c, 2] - centre[2]
            for i in range(3):
                data[row, i] = turned[i, 0] * d0 + turned[i, 1] * d1 + turned[i, 2] * d2 + centre[i]
            out_weight[row] = limit_weight[j] if active else 0.0
    return data, out_weight


@njit(**_JIT)
def twist_targets(rot, trans, twist_parent, twist_child, twist_rest, twist_centre, twist_lo,
                  twist_hi, twist_weight, twist_points, cos_max_swing):
    """joints.Bands._twist_targets: the data side (T*2, 3) world and the weights (T*2,) of
    the twist limits (each twist-limited child's two off-axis points turned about its axis
    through the joint point into its range; weight 0 within it or past the largest swing)."""
    n = len(twist_child)
    data = np.empty((2 * n, 3))
    out_weight = np.empty(2 * n)
    rpc = np.empty((3, 3))
    rel = np.empty((3, 3))
    for t in range(n):
        p, c = twist_parent[t], twist_child[t]
        # relative = rest^T (rp^T rc): the child in its rest frame on the parent
        for m in range(3):
            for k in range(3):
                rpc[m, k] = rot[p, 0, m] * rot[c, 0, k] + rot[p, 1, m] * rot[c, 1, k] + rot[p, 2, m] * rot[c, 2, k]
        for i in range(3):
            for k in range(3):
                acc = 0.0
                for m in range(3):
                    acc += twist_rest[t, m, i] * rpc[m, k]
                rel[i, k] = acc
        c0, c1, c2 = rel[0, 2], rel[1, 2], rel[2, 2]
        x0, x1, x2 = rel[0, 0], rel[1, 0], rel[2, 0]
        excess = 0.0
        if c2 > cos_max_swing:
            d = 1.0 + c2
            theta = math.atan2(x0 * (-c0 * c1 / d) + x1 * (1.0 - c1 * c1 / d) - x2 * c1,
                               x0 * (1.0 - c0 * c0 / d) + x1 * (-c0 * c1 / d) - x2 * c0)
            excess = min(max(theta, twist_lo[t]), twist_hi[t]) - theta
        cs, sn = math.cos(excess), math.sin(excess)
        for q in range(2):
            row = 2 * t + q
            l0 = twist_points[t, q, 0] - twist_centre[t, 0]
            l1 = twist_points[t, q, 1] - twist_centre[t, 1]
            v0 = cs * l0 - sn * l1 + twist_centre[t, 0]
            v1 = sn * l0 + cs * l1 + twist_centre[t, 1]
            v2 = twist_points[t, q, 2]
            for i in range(3):
                data[row, i] = _apply(rot, c, v0, v1, v2, i) + trans[c, i]
            out_weight[row] = twist_weight[t] if excess != 0.0 else 0.0
    return data, out_weight


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel on a tiny problem; seconds taken."""
    import time

    start = time.perf_counter()
    rng = np.random.default_rng(0)
    n_limbs = 2
    rot = np.stack([np.eye(3)] * n_limbs)
    trans = np.zeros((n_limbs, 3))
    size = np.full(n_limbs, 0.1)
    length = np.full(n_limbs, 0.4)
    cloud = rng.uniform(-0.2, 0.5, (20, 3))
    adjacent = np.ones((n_limbs, n_limbs), dtype=np.bool_)
    frame_filter(cloud, np.ones(20), rot, trans, size, size, size, size, length, 0.2, 0.1, True,
                 cloud[:5].copy(), np.zeros(5, dtype=np.int64), 0.1)
    for policy in (SHARED, EXCLUSIVE, ADJACENT):
        out = correspond(cloud, np.ones(20), np.zeros(20, dtype=np.int64), np.ones(20, dtype=np.bool_),
                         True, rot, trans, size, size, size, size, length, adjacent, 0.2, 0.05,
                         policy, np.zeros((1, 3)), np.ones(1), np.zeros(1, dtype=np.int64), 0.5, 3, 10, 0.1)
    anchors = rng.uniform(-0.1, 0.1, (6, 3))
    fit(out[0], out[1], out[2], out[4], anchors, np.zeros(6, dtype=np.int64), np.ones(6),
        np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), 6, rot, trans)
    world, world_normal = posed_samples(rot, trans, np.zeros(5, dtype=np.int64), cloud[:5].copy(),
                                        cloud[5:10].copy())
    facing = facing_samples(world, world_normal, np.zeros(3), 0.5)
    marks = np.zeros(5, dtype=np.bool_)
    view_marks(np.zeros((5, 2), dtype=np.int64), np.zeros(2, dtype=np.int64), np.zeros(3, dtype=np.int64),
               np.zeros(3, dtype=np.int64), np.arange(5), marks, marks.copy())
    limb_marks(np.zeros(5, dtype=np.int64), marks, marks, facing, 2)
    d, _, sine = bin_offsets(cloud, np.zeros(3))
    bin_cells(np.arctan2(d[:, 1], d[:, 0]), np.arcsin(sine), 0.01)
    cells = rng.integers(0, 3, (20, 2))
    offset, grid, sigma = range_grid(cells, np.ones(20), np.ones(20), True)
    range_lookup(cells, offset, grid, sigma, True)
    near_surface_within(cloud, cloud[:5].copy(), np.full(20, 0.1))
    one = np.zeros(1, dtype=np.int64)
    band_targets(rot, trans, one, one + 1, cloud[:1].copy(), cloud[1:2].copy(), np.ones(1), one,
                 one + 1, rot[:1].copy(), cloud[:1].copy(), cloud[:1].copy(), -np.ones(1),
                 np.ones(1), cloud[:1].copy(), np.ones(1), np.ones(1), cloud[:2].reshape(1, 2, 3))
    twist_targets(rot, trans, one, one + 1, rot[:1].copy(), cloud[:1].copy(), -np.ones(1),
                  np.ones(1), np.ones(1), cloud[:2].reshape(1, 2, 3), -0.7)
    return time.perf_counter() - start

"""The tracker's geometry: closest points on the limbs' degenerate cylinders, weighted Horn.

Each limb of the body model is a "degenerate cylinder" (paper section III-C): two parallel,
unrotated ellipses joined by straight lines, i.e. an elliptic frustum whose semi-axes vary
linearly along its axis. The ICP loop (section IV-B.4, the most time-consuming step) asks, for
every data point of every limb at once, for the closest point on that limb's closed surface;
section III-B then needs the rigid motion that best moves the model points onto the data
points (Horn 1987, with weights), for every limb at once; section IV-B.5 needs the closest
point on the viewing line of a 2D measurement. All functions are vectorised over points and
limbs: every limb parameter may be a scalar or one value per point, and no function loops in
Python over points.

How the frustum's closest point is found (all in the frustum frame, axis z):

* The frustum is symmetric to the planes x = 0 and y = 0, so each point is folded into the
  quadrant x, y >= 0, solved there (a surface point in another quadrant can always be mirrored
  nearer), and unfolded.
* Lateral surface X(theta, s) = ((a0 + s da) cos theta, (b0 + s db) sin theta, s length). For
  a fixed theta the surface is a straight line segment (a ruling), whose closest point is closed
  form, so the squared distance reduces to one smooth function g(theta) on [0, pi/2] with
  g'(0) <= 0 <= g'(pi/2). Its stationary point is found by Newton steps on g' (the exact
  reduced second derivative), capped in length and safeguarded by bisection of that bracket,
  from a start that solves the point's cross-section ellipse approximately. The angle is
  carried as a unit vector (cos, sin) so that no iteration calls a trigonometric function.
  g' is strictly negative at 0 unless y = 0 and strictly positive at pi/2 unless x = 0, so
  only a point on the axis can have its minimum at an end: it takes the better end ruling.
* g can have more than one minimum in the quadrant, because the lateral surface is not convex
  unless both ends have the same aspect ratio: far points then see a minimum near each rim,
  and where a and b taper at clearly different rates the rulings in the planes x = 0 and
  y = 0 lean differently enough for a minimum near either end of the quadrant. So points a
  rim could serve also search from the rim's nearest angle (on one rim ellipse the distance
  has a single minimum per quadrant: Eberly, "Distance from a point to an ellipse", Geometric
  Tools); points of frustums beyond LEAN_TOLERANCE, and points further than FAR_SIZES times
  the frustum's size, also search from both ends of the quadrant; the nearest answer stays.
* Caps: a cap's rim is the lateral surface's edge (s = 0 or 1), already covered above, so a
  cap only adds its inner part: a point over the cap's ellipse projects onto the cap.

Global optimality is therefore not proven for every frustum. It was checked against a refined
dense brute force (tests/test_tracker_geometry.py) for circular, limb-like, very elongated,
cone-like, flat and cross-tapered frustums, and while developing for several hundred random
ones (semi-axes 1-20 cm, tapers up to 1.5 per unit length, axes turning from x to y), with no
miss larger than 1e-12 m after the measures above.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse

#: Iteration cap of the default mode; bisection alone would shrink the bracket below 1e-12 rad.
MAX_NEWTON_STEPS = 40

#: The default mode stops a point once its accepted Newton step is below NEWTON_TOLERANCE
#: (radians; Newton converges quadratically, so the remaining error is of the order of the
#: step's square) or its bracket, which holds the solution, is below BRACKET_TOLERANCE.
NEWTON_TOLERANCE = 1e-5
BRACKET_TOLERANCE = 1e-10

#: Largest Newton step (tangent of the angle turned), about 14 degrees.
MAX_STEP = 0.25

#: Frustums whose semi-axes a and b change along the axis at rates (per unit length) further
#: apart than this get two more searches, from both ends of the quadrant (see _lateral). Body
#: limbs stay well below it (0.06 at most in configs/default.yaml), so they do not pay for it;
#: random frustums below it never needed those searches (see the module docstring).
LEAN_TOLERANCE = 0.1

#: Points further from a frustum than this many times its largest dimension also get the
#: searches from both ends of the quadrant (ICP correspondences are much nearer).
FAR_SIZES = 2.0

#: Points per block of the frustum computation. Blocks keep numpy's temporaries small: they
#: stay in cache and below glibc's mmap threshold (128 KiB), beyond which temporaries cost
#: fresh page faults; on 20k-point arrays that made each operation several times slower.
BLOCK_POINTS = 8192


def _take(value: np.ndarray, keep) -> np.ndarray:
    """The kept entries (a mask, an index array or a slice) of a per-point array; a scalar
    limb parameter stays a scalar."""
    return value if value.ndim == 0 else value[keep]


def _blocks(n: int):
    """Slices of BLOCK_POINTS covering range(n)."""
    return (slice(start, start + BLOCK_POINTS) for start in range(0, n, BLOCK_POINTS))


def _ruling_s(qx, qy, pzl, a0, b0, da, db, l2, c, sn):
    """Parameter s in [0, 1] of the closest point on the ruling at angle (c, sn) (unit vector),
    the unclamped value, and the ruling's direction (dx, dy, length) with its squared length
    dx^2 + dy^2 + l2 (all (N,))."""
    dx = da * c
    dy = db * sn
    squared_length = dx * dx + dy * dy + l2
    raw = ((qx - a0 * c) * dx + (qy - b0 * sn) * dy + pzl) / squared_length
    return np.clip(raw, 0.0, 1.0), raw, dx, dy, squared_length


def _ruling_point(qx, qy, pz, a0, b0, da, db, length, c, sn):
    """Closest point (x, y, z) on the ruling at angle (c, sn) and its squared distance."""
    s = _ruling_s(qx, qy, pz * length, a0, b0, da, db, length * length, c, sn)[0]
    x = (a0 + s * da) * c
    y = (b0 + s * db) * sn
    z = s * length
    return x, y, z, (x - qx) ** 2 + (y - qy) ** 2 + (z - pz) ** 2


def _initial_angle(qx, qy, pz, a0, b0, da, db, length):
    """Start of the search, a unit vector (c, sn) in the quadrant.

    The closest point of an ellipse (a, b) to q is (a^2 qx / (a^2 + t), b^2 qy / (b^2 + t)) for
    some t > -min(a, b)^2, with t = r d for a circle of radius r at distance d. So the start
    solves the cross-section ellipse at the point's height with t estimated that way, from
    the distance along the ray through the centre and r = sqrt(a b): exact for circular
    frustums, on the surface and far away, good in between. It is kept off the quadrant's ends:
    for a point in the plane y = 0 (or x = 0) the end is stationary but may be the farthest."""
    s0 = np.clip(pz / length, 0.0, 1.0)
    a = a0 + s0 * da
    b = b0 + s0 * db
    scaled = np.sqrt((qx / a) ** 2 + (qy / b) ** 2)  # 1 on the ellipse
    ray = np.sqrt(qx * qx + qy * qy) / np.where(scaled > 0.0, scaled, 1.0)  # centre to ellipse
    t = np.maximum((scaled - 1.0) * ray * np.sqrt(a * b), -0.5 * np.minimum(a, b) ** 2)
    gc = a * qx * (b * b + t)
    gs = b * qy * (a * a + t)
    gc, gs = np.maximum(gc, 1e-12 * gs), np.maximum(gs, 1e-12 * gc)
    on_axis = gc == 0.0  # the answer is then one of the ends (see _closest_in_block)
    gc[on_axis] = 1.0
    gs[on_axis] = 1.0
    norm = 1.0 / np.sqrt(gc * gc + gs * gs)
    return gc * norm, gs * norm


def ruling_derivatives(qx, qy, a0, b0, da, db, c, sn, s, dx, dy):
    """Half derivatives f_t, f_tt, f_ts of f = |X(theta, s) - p|^2 at the ruling's closest
    point s (angle (c, sn), ruling direction (dx, dy, length)). Plain arithmetic: numpy arrays
    here, scalars in the compiled kernels (``kernels`` compiles this very function)."""
    a = a0 + s * da
    b = b0 + s * db
    x = a * c  # the surface point X(theta, s) is (x, y, s length)
    y = b * sn
    x_theta = a * sn  # dX/dtheta is (-x_theta, y_theta, 0)
    y_theta = b * c
    ex = x - qx
    ey = y - qy
    f_t = ey * y_theta - ex * x_theta
    f_tt = x_theta * x_theta + y_theta * y_theta - ex * x - ey * y
    f_ts = dy * y_theta - dx * x_theta + ey * (db * c) - ex * (da * sn)
    return f_t, f_tt, f_ts


def _newton_step(qx, qy, pzl, a0, b0, da, db, l2, c, sn, lo_c, lo_s, hi_c, hi_s):
    """One safeguarded Newton step on g'(theta) = 0 for the angle (c, sn) in the bracket
    [lo, hi] (unit vectors, g' <= 0 at lo, >= 0 at hi).

    Returns the new angle, the new bracket and whether the point has converged: an accepted
    Newton step below NEWTON_TOLERANCE or the bracket below BRACKET_TOLERANCE."""
    s, raw, dx, dy, squared_length = _ruling_s(qx, qy, pzl, a0, b0, da, db, l2, c, sn)
    f_t, f_tt, f_ts = ruling_derivatives(qx, qy, a0, b0, da, db, c, sn, s, dx, dy)
    # Exact second derivative of g(theta) = min_s f: the s-coupling counts where s is free.
    g_tt = f_tt - (s == raw) * (f_ts * f_ts / squared_length)
    below = f_t < 0.0
    lo_c = np.where(below, c, lo_c)
    lo_s = np.where(below, sn, lo_s)
    hi_c = np.where(below, hi_c, c)
    hi_s = np.where(below, hi_s, sn)
    with np.errstate(divide="ignore", invalid="ignore"):
        # At most MAX_STEP per step: a long Newton jump could leave the start's basin of g
        # (the searches from the quadrant's ends rely on staying in theirs).
        step = np.clip(f_t / g_tt, -MAX_STEP, MAX_STEP)
        norm = 1.0 / np.sqrt(1.0 + step * step)
        nc = (c + step * sn) * norm
        ns = (sn - step * c) * norm
    # Accept Newton where g is convex (it then leaves the bracket end it just moved into the
    # bracket) and stops short of the other end (cross products); else bisect the bracket.
    ok = (g_tt > 0.0) & np.where(below, nc * hi_s - ns * hi_c >= 0.0, lo_c * ns - lo_s * nc >= 0.0)
    bc = lo_c + hi_c
    bs = lo_s + hi_s
    norm = 1.0 / np.sqrt(bc * bc + bs * bs)
    c = np.where(ok, nc, bc * norm)
    sn = np.where(ok, ns, bs * norm)
    done = (ok & (np.abs(step) < NEWTON_TOLERANCE)) | (lo_c * hi_s - lo_s * hi_c < BRACKET_TOLERANCE)
    return c, sn, lo_c, lo_s, hi_c, hi_s, done


def _search_angles(problem: list, c: np.ndarray, sn: np.ndarray, newton_steps: int | None) -> None:
    """Safeguarded Newton on the angle of every point, in place on c and sn.

    ``problem`` is (qx, qy, pzl, a0, b0, da, db, l2), scalars or (N,). A fixed number of steps
    runs on all points. The default mode keeps each point's angle from the step at which it
    converged (so a point's answer does not depend on the others in the call) and drops
    converged points from the working set once they are many, so that the few slow ones do
    not cost full-size steps."""
    n = len(c)
    state = [c.copy(), sn.copy(), np.ones(n), np.zeros(n), np.zeros(n), np.ones(n)]
    active = np.arange(n)  # working set: indices into c and sn
    saved = np.zeros(n, dtype=bool)  # working-set points whose angle is already in c and sn
    for _ in range(MAX_NEWTON_STEPS if newton_steps is None else newton_steps):
        done = np.empty(len(active), dtype=bool)
        for block in _blocks(len(active)):
            *new, done[block] = _newton_step(*(_take(v, block) for v in problem + state))
            for array, value in zip(state, new):
                array[block] = value
        if newton_steps is not None:
            continue
        newly = done & ~saved
        c[active[newly]] = state[0][newly]
        sn[active[newly]] = state[1][newly]
        saved |= newly
        n_saved = np.count_nonzero(saved)
        if n_saved == len(saved):
            return
        if n_saved > len(saved) // 4:
            keep = ~saved
            active, saved = active[keep], saved[keep]
            problem = [_take(v, keep) for v in problem]
            state = [v[keep] for v in state]
    c[active[~saved]] = state[0][~saved]
    sn[active[~saved]] = state[1][~saved]


def closest_points_on_frustum(
    points, a0, b0, a1, b1, length, newton_steps: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the closed surface of elliptic frustums (lateral surface + both caps).

    points: (N, 3) in the frustum frame: axis z, bottom ellipse (a0 along x, b0 along y) at
    z = 0, top ellipse (a1, b1) at z = length. a0, b0, a1, b1, length: scalars or (N,) arrays,
    metres, all > 0. Returns (closest (N, 3), distance (N,)); points inside the solid map to the
    nearest surface point too.

    ``newton_steps=None`` (default) iterates each point until it has converged (see
    NEWTON_TOLERANCE; at most MAX_NEWTON_STEPS); the distances then agree with a refined
    brute force to 1e-12 m (tests/test_tracker_geometry.py). ``newton_steps=k`` does exactly k
    steps for every point, the cheaper mode: the returned point always lies on the surface and
    the distance is its true distance, so fewer steps only overestimate the distance
    (scripts/bench_geometry.py prints the speed and the error for each k).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    a0, b0, a1, b1, length = (np.asarray(v, dtype=np.float64) for v in (a0, b0, a1, b1, length))
    for v in (a0, b0, a1, b1, length):
        if v.ndim > 1 or (v.ndim == 1 and len(v) != n):
            raise ValueError(f"frustum parameters must be scalars or ({n},) arrays, not {v.shape}")
    px, py, pz = p[:, 0], p[:, 1], np.ascontiguousarray(p[:, 2])
    qx, qy = np.abs(px), np.abs(py)  # folded into the quadrant x, y >= 0
    lateral = _lateral(qx, qy, pz, a0, b0, a1, b1, length, newton_steps)
    closest = np.empty_like(p)
    distance = np.empty(n)
    for block in _blocks(n):
        _with_caps(*(_take(v, block) for v in (px, py, pz, a0, b0, a1, b1, length, *lateral)),
                   closest[block], distance[block])
    return closest, distance


def _lateral(qx, qy, pz, a0, b0, a1, b1, length, newton_steps) -> list:
    """Nearest point of the lateral surface (rims included) to folded points:
    [x, y, z, squared distance], each (N,)."""
    n = len(qx)
    da, db = a1 - a0, b1 - b0
    c, sn = np.empty(n), np.empty(n)
    for block in _blocks(n):
        c[block], sn[block] = _initial_angle(*(_take(v, block) for v in (qx, qy, pz, a0, b0, da, db, length)))
    problem = [qx, qy, pz * length, a0, b0, da, db, length * length]
    _search_angles(problem, c, sn, newton_steps)
    lateral = [np.empty(n) for _ in range(4)]
    for block in _blocks(n):
        point = _lateral_point(*(_take(v, block) for v in (qx, qy, pz, a0, b0, da, db, length, c, sn)))
        for array, value in zip(lateral, point):
            array[block] = value
    point_args = (qx, qy, pz, a0, b0, da, db, length)

    def search_again(where: np.ndarray, c_start: np.ndarray, sn_start: np.ndarray) -> None:
        # The lateral search once more for the points ``where`` from other starts; the nearer
        # answer stays.
        _search_angles([_take(v, where) for v in problem], c_start, sn_start, newton_steps)
        point = _lateral_point(*(_take(v, where) for v in point_args), c_start, sn_start)
        nearer = point[3] < lateral[3][where]
        for array, value in zip(lateral, point):
            array[where[nearer]] = value[nearer]

    # Where the rulings in the planes x = 0 and y = 0 lean very differently (a and b taper at
    # rates apart by more than LEAN_TOLERANCE), g can have a second minimum near either end of
    # the quadrant, and so it can for points far from a frustum whose ends differ in aspect:
    # those search from both ends as well.
    size = np.maximum.reduce([a0, b0, a1, b1, length])
    far = lateral[3] > (FAR_SIZES * size) ** 2
    leaning = np.nonzero((np.abs(da - db) > LEAN_TOLERANCE * length) | far)[0]
    if len(leaning):
        for start in ((1.0, 1e-6), (1e-6, 1.0)):
            c_end, sn_end = (np.full(len(leaning), v / np.hypot(*start)) for v in start)
            search_again(leaning, c_end, sn_end)
    # Where the ends' aspect ratios differ the surface is not convex and a far point can see a
    # minimum near each rim: the points a rim could serve also search from that rim's nearest
    # angle.
    for rim_a, rim_b, rim_z in ((a0, b0, np.float64(0.0)), (a1, b1, length)):
        searched, c_rim, sn_rim = _nearer_rim(qx, qy, pz, rim_a, rim_b, rim_z, lateral, newton_steps)
        if len(searched):
            search_again(searched, c_rim, sn_rim)
    return lateral


def _lateral_point(qx, qy, pz, a0, b0, da, db, length, c, sn):
    """The lateral surface point (x, y, z) at angle (c, sn) and its squared distance."""
    x, y, z, d2 = _ruling_point(qx, qy, pz, a0, b0, da, db, length, c, sn)
    on_axis = (qx == 0.0) & (qy == 0.0)
    if np.any(on_axis):
        # On the axis g is stationary at both ends of the quadrant and the better one is the
        # answer: the ruling in the plane y = 0 or the one in x = 0.
        axis = [_take(v, on_axis) for v in (qx, qy, pz, a0, b0, da, db, length)]
        zero, one = np.zeros(np.count_nonzero(on_axis)), np.ones(np.count_nonzero(on_axis))
        along_x = _ruling_point(*axis, one, zero)
        along_y = _ruling_point(*axis, zero, one)
        nearer = along_x[3] <= along_y[3]
        for full, ax, ay in zip((x, y, z, d2), along_x, along_y):
            full[on_axis] = np.where(nearer, ax, ay)
    return x, y, z, d2


def _nearer_rim(qx, qy, pz, rim_a, rim_b, rim_z, lateral: list, newton_steps):
    """Replace the lateral answer (x, y, z, squared distance; in place) by the nearest point of
    one rim ellipse (semi-axes rim_a, rim_b at height rim_z) where that is nearer; returns
    the indices of the points searched and their rim angles (c, sn).

    Where the two ends' aspect ratios differ the lateral surface is not convex and g may have
    a second local minimum on a rim, e.g. for far points of a frustum whose major axis turns
    from x to y. On one rim the distance has a single minimum per quadrant (Eberly), found by
    the same search with s held at 0. Only points that the rim could serve are searched: the
    rim is at least |z - rim_z| away vertically and, in the plane, at least as far as the gap
    between the point and the ring between the ellipse's inner and outer circles."""
    x, y, z, d2 = lateral
    radius = np.sqrt(qx * qx + qy * qy)
    ring_gap = np.maximum.reduce([np.zeros_like(radius), radius - np.maximum(rim_a, rim_b),
                                  np.minimum(rim_a, rim_b) - radius])
    dz = pz - rim_z
    candidates = np.nonzero(dz * dz + ring_gap * ring_gap < d2)[0]
    if len(candidates) == 0:
        return candidates, np.empty(0), np.empty(0)
    qx_c, qy_c, dz_c, a_c, b_c = (_take(v, candidates) for v in (qx, qy, dz, rim_a, rim_b))
    zero, one = np.float64(0.0), np.float64(1.0)
    c, sn = _initial_angle(qx_c, qy_c, zero, a_c, b_c, zero, zero, one)
    # pzl = 0, da = db = 0, l2 = 1: every ruling's closest parameter is s = 0, the rim itself.
    _search_angles([qx_c, qy_c, zero, a_c, b_c, zero, zero, one], c, sn, newton_steps)
    rim_x, rim_y = a_c * c, b_c * sn
    rim_d2 = (rim_x - qx_c) ** 2 + (rim_y - qy_c) ** 2 + dz_c * dz_c
    nearer = rim_d2 < d2[candidates]
    chosen = candidates[nearer]
    x[chosen] = rim_x[nearer]
    y[chosen] = rim_y[nearer]
    z[chosen] = _take(rim_z, chosen) if rim_z.ndim else rim_z
    d2[chosen] = rim_d2[nearer]
    return candidates, c, sn


def _with_caps(px, py, pz, a0, b0, a1, b1, length, x, y, z, d2, closest, distance) -> None:
    """The answer for one block given its lateral answer (folded x, y, z, squared distance):
    the caps added, unfolded, written into closest (B, 3) and distance (B,)."""
    qx, qy = np.abs(px), np.abs(py)
    # A cap's rim belongs to the lateral surface (s = 0 or 1), so only its inner part is left:
    # a point over the cap's ellipse projects onto it.
    bottom = np.where((qx / a0) ** 2 + (qy / b0) ** 2 <= 1.0, pz * pz, np.inf)
    top = np.where((qx / a1) ** 2 + (qy / b1) ** 2 <= 1.0, (length - pz) ** 2, np.inf)
    cap = np.minimum(bottom, top)
    on_cap = cap < d2
    closest[:, 0] = np.copysign(np.where(on_cap, qx, x), px)
    closest[:, 1] = np.copysign(np.where(on_cap, qy, y), py)
    closest[:, 2] = np.where(on_cap, np.where(bottom <= top, 0.0, length), z)
    distance[:] = np.sqrt(np.minimum(cap, d2))


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (G, 3, 3) of unit quaternions q (G, 4) = (w, x, y, z)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
        ],
        axis=1,
    )


#: A group's rotation counts as determined when the gap between the two largest eigenvalues of
#: Horn's 4x4 matrix exceeds this fraction of its bound W sigma_model sigma_data (the gap is zero
#: for fewer than three points and for collinear points) and both spreads sigma exceed this
#: fraction of their centroid's distance from the origin (points all at one place).
RANK_TOLERANCE = 1e-9


def horn_batch(
    model, data, weights, group, n_groups: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """horn() for many limbs at once: group (N,) int in [0, n_groups) says which limb each
    correspondence belongs to. Returns R (n_groups, 3, 3), t (n_groups, 3); a group with fewer
    than 3 non-degenerate correspondences or zero weight gets the identity (and a group with
    points all at one place gets the pure translation), with a boolean `valid` mask as a third
    return value: (R, t, valid).

    Precisely: ``valid[g]`` is True when group g's rotation is determined (at least three
    correspondences with positive weight, model points not all on one line, neither model nor
    data points all at one place; see RANK_TOLERANCE). An invalid group gets R = identity and
    the translation that is best without rotation, t = weighted mean of data - weighted mean of
    model (t = 0 when its total weight is zero). Units are those of the points; weights are
    relative. The cost grows with N + n_groups, so thousands of small groups are fine too.
    """
    m = np.ascontiguousarray(model, dtype=np.float64).reshape(-1, 3)
    d = np.ascontiguousarray(data, dtype=np.float64).reshape(-1, 3)
    w = np.ascontiguousarray(weights, dtype=np.float64).reshape(-1)
    g = np.ascontiguousarray(group, dtype=np.intp).reshape(-1)
    if len(g) and (g.min() < 0 or g.max() >= n_groups):  # the kernel does not check its indices
        raise ValueError(f"horn_batch: groups must lie in [0, {n_groups})")
    total, count, m_mean, d_mean, sums = horn_sums(m, d, w, g, n_groups)
    safe = np.where(total > 0, total, 1.0)[:, None]
    sxx, sxy, sxz, syx, syy, syz, szx, szy, szz = sums[:, :9].T
    n = np.stack(
        [
            np.stack([sxx + syy + szz, syz - szy, szx - sxz, sxy - syx], -1),
            np.stack([syz - szy, sxx - syy - szz, sxy + syx, szx + sxz], -1),
            np.stack([szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy], -1),
            np.stack([sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz], -1),
        ],
        axis=1,
    )
    eigenvalues, eigenvectors = np.linalg.eigh(n)
    sigma_m = np.sqrt(sums[:, 9] / safe[:, 0])
    sigma_d = np.sqrt(sums[:, 10] / safe[:, 0])
    valid = (
        (count >= 3)
        & (total > 0)
        & (sigma_m > RANK_TOLERANCE * np.linalg.norm(m_mean, axis=1))
        & (sigma_d > RANK_TOLERANCE * np.linalg.norm(d_mean, axis=1))
        & (eigenvalues[:, 3] - eigenvalues[:, 2] > RANK_TOLERANCE * total * sigma_m * sigma_d)
    )
    rotation = _quaternion_matrix(eigenvectors[:, :, 3])
    rotation[~valid] = np.eye(3)
    translation = d_mean - np.einsum("gij,gj->gi", rotation, m_mean)
    return rotation, translation, valid


def horn_sums_reference(model, data, weights, group, n_groups: int):
    """The sums of :func:`horn_batch` by sparse products: the reference of :func:`horn_sums`.

    Returns total (G,) weight, count (G,) correspondences of positive weight, the weighted
    means m_mean and d_mean (G, 3) and sums (G, 11): the nine weighted sums of m_j d_k of the
    centred points, then those of |m|^2 and |d|^2.
    """
    m = np.asarray(model, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(data, dtype=np.float64).reshape(-1, 3)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    g = np.asarray(group, dtype=np.intp).reshape(-1)
    n = len(g)
    # Sparse (group x correspondence) weight matrix: one product sums any columns per group.
    weight_matrix = scipy.sparse.csc_matrix((w, g, np.arange(n + 1)), shape=(n_groups, n))
    total = weight_matrix @ np.ones(n)
    count = np.bincount(g[w > 0], minlength=n_groups)
    safe = np.where(total > 0, total, 1.0)[:, None]
    m_mean = weight_matrix @ m / safe
    d_mean = weight_matrix @ d / safe
    # Centred on the exact group means, so that degenerate groups give exact zeros. Rows of
    # (3, N) keep numpy on long contiguous loops.
    mc = np.ascontiguousarray(m.T) - np.take(m_mean.T, g, axis=1)
    dc = np.ascontiguousarray(d.T) - np.take(d_mean.T, g, axis=1)
    products = np.empty((11, n))  # the nine m_j d_k, then |m|^2 and |d|^2
    for j in range(3):
        np.multiply(mc[j], dc, out=products[3 * j : 3 * j + 3])
    np.einsum("jn,jn->n", mc, mc, out=products[9])
    np.einsum("jn,jn->n", dc, dc, out=products[10])
    sums = weight_matrix @ products.T
    return total, count, m_mean, d_mean, sums


@numba.njit(cache=True, nogil=True)
def horn_sums(model, data, weights, group, n_groups):
    """:func:`horn_sums_reference` in two passes over the correspondences: every sum in the
    order of the sparse products (correspondence by correspondence, from zero), every product
    as numpy forms it, so the same numbers to the bit (tested)."""
    total = np.zeros(n_groups)
    count = np.zeros(n_groups, dtype=np.int64)
    m_mean = np.zeros((n_groups, 3))
    d_mean = np.zeros((n_groups, 3))
    for i in range(len(group)):
        g, w = group[i], weights[i]
        total[g] += w
        if w > 0:
            count[g] += 1
        for k in range(3):
            m_mean[g, k] += w * model[i, k]
            d_mean[g, k] += w * data[i, k]
    for g in range(n_groups):
        safe = total[g] if total[g] > 0 else 1.0
        for k in range(3):
            m_mean[g, k] = m_mean[g, k] / safe
            d_mean[g, k] = d_mean[g, k] / safe
    sums = np.zeros((n_groups, 11))
    mc = np.empty(3)
    dc = np.empty(3)
    for i in range(len(group)):
        g, w = group[i], weights[i]
        for k in range(3):
            mc[k] = model[i, k] - m_mean[g, k]
            dc[k] = data[i, k] - d_mean[g, k]
        for j in range(3):
            for k in range(3):
                sums[g, 3 * j + k] += w * (mc[j] * dc[k])
        sums[g, 9] += w * (mc[0] * mc[0] + mc[1] * mc[1] + mc[2] * mc[2])
        sums[g, 10] += w * (dc[0] * dc[0] + dc[1] * dc[1] + dc[2] * dc[2])
    return total, count, m_mean, d_mean, sums


def horn(model, data, weights) -> tuple[np.ndarray, np.ndarray]:
    """Weighted absolute orientation (Horn 1987, unit quaternions, closed form).

    model, data: (N, 3); weights: (N,) >= 0. Returns (R (3, 3), t (3,)) minimising
    sum_i w_i |R model_i + t - data_i|^2 (so R, t move the model onto the data).
    When the rotation is not determined (see horn_batch) R is the identity and t the best
    translation.
    """
    m = np.asarray(model, dtype=np.float64).reshape(-1, 3)
    rotation, translation, _ = horn_batch(m, data, weights, np.zeros(len(m), dtype=np.intp), 1)
    return rotation[0], translation[0]


def closest_points_on_lines(points, origins, directions) -> np.ndarray:
    """(N, 3) closest point on each line (origin (N,3), unit direction (N,3)) to points (N,3)."""
    p = np.asarray(points, dtype=np.float64)
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    return o + np.einsum("ij,ij->i", p - o, d)[:, None] * d


def segment_plane(points: np.ndarray, distance: float, iterations: int,
                  seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC: the plane ``(a, b, c, d)`` (unit normal, ``a x + b y + c z + d = 0``) through
    three of the (N, 3) ``points`` that has the most points within ``distance`` metres, and
    the indices of those inliers (M,).

    Open3D's ``segment_plane`` draws its samples in parallel threads, so the same cloud and
    seed gave different planes from run to run (and so different floors and tracks); this one
    draws all ``iterations`` samples from one seeded generator and counts inliers in numpy.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(p), size=(iterations, 3))
    a = p[pick[:, 0]]
    normal = np.cross(p[pick[:, 1]] - a, p[pick[:, 2]] - a)
    norm = np.linalg.norm(normal, axis=1)
    good = norm > 1e-12
    normal = normal[good] / norm[good, None]
    offset = -np.einsum("ij,ij->i", normal, a[good])
    best, best_count = np.array([0.0, 0.0, 1.0, 0.0]), -1
    for start in range(0, len(normal), 32):  # (N, 32) distances at a time: bounded memory
        n, d = normal[start:start + 32], offset[start:start + 32]
        counts = np.count_nonzero(np.abs(p @ n.T + d) <= distance, axis=0)
        k = int(np.argmax(counts))
        if counts[k] > best_count:  # the first of equal counts: deterministic
            best_count, best = int(counts[k]), np.append(n[k], d[k])
    inliers = np.nonzero(np.abs(p @ best[:3] + best[3]) <= distance)[0]
    return best, inliers

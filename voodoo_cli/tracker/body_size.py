"""Body-size estimation: the person's own proportions from the tracked frames (paper, VII).

The tracker's model starts as the default proportions scaled to the person's height (the prior).
After each fit, :meth:`BodySizeEstimator.observe` reads what the frame's correspondences say
about each dimension, in the limb frames, with every held limb first settled on its data alone
by a trimmed ICP (:func:`data_poses`): the bands hold a limb part of the way to the model's joint,
and one least-squares step from there still measures mostly the model's own joint (the estimate
then crept towards the person by a fraction of the gap per frame); data of a neighbour that a
misplaced joint let into the limb's box are left out:

- where a joint's elastic bands pull: the mean gap between a band's child end and its parent end,
  in the parent's frame, is where the data put the child's joint point against where the model
  has it: the shoulders' and the hips' spacing, vc7, the elbows and knees (the upper limbs'
  share of the arm and leg); only the part of a gap across the child's axis counts (along it a
  cylinder's data leave it free);
- how far a limb's data reach along its axis (:func:`data_end`: where data spread evenly end,
  not a quantile short of it): the finger tips (the whole arm, measured in the upper arm's
  frame, so a straight arm whose split is unknown still gives its length), the crown above the
  torso's base (torso and head together: the split at vc7, along the head's axis, is what a
  head's data place least, so the two keep the prior's proportion), only where a sensor sees
  the background above the head's data (:func:`seen_above`: a head cut by the view's top edge
  ends there, short of its crown); for the legs the floor
  (z = 0) under the standing foot gives the whole leg, only in a frame that sees the crown
  (the fit's hip height is the crown's less torso and head);

A frame supports a dimension only where it shows it: the limb (and its neighbour) held by enough
correspondences with a small residual; widths only where the torso faces the sensor (its data
span most of its width); the upper limbs' share only with the elbow or knee bent; the leg's
length only with the lower leg upright and straight. Left and right are tied (the arm's reach is
the longer arm's: a hidden hand only shortens it). Each dimension keeps the
values of its last ``window_frames`` supporting frames; their median, shrunk towards the prior
with a weight that grows with the number of supporting frames (``prior_frames`` of evidence for
the prior), clipped to the human range, is the estimate. When some dimension moved by
``min_change`` metres (or 5 % for a ratio), the estimate is applied to the model: a new
:class:`BodyModel` for the tracker's ``model`` setter.

Dimensions are kept at the model's scale 1, so a new global scale (a re-initialisation) keeps
the proportions learnt.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from voodoo_cli.tracker import geometry, kernels
from voodoo_cli.tracker.config import BodySizeConfig
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.loop import BODY, FREE, LIMB, LoopResult
from voodoo_cli.tracker.model import BodyModel

_POINT_KINDS = (FREE, BODY, LIMB)

#: Dimensions (metres at scale 1; shares as fractions) and the kind of range each keeps to.
LENGTHS = ("torso_length", "head_length", "arm_length", "leg_length")
WIDTHS = ("shoulder_width", "hip_width")
SHARES = ("upper_arm_share", "upper_leg_share")
DIMENSIONS = LENGTHS + WIDTHS + SHARES
#: The limbs whose lengths the dimensions set; their sections (semi-axes) are the prior's.
SECTIONS = ("torso", "head", "upper_arm", "lower_arm", "upper_leg", "lower_leg")

#: A gap's component along a direction counts only where the child's axis is further than this
#: (cosine) from that direction: along its axis a cylinder's data leave it free.
AXIAL = 0.7
#: Quantile of a limb's data along its axis taken as the limb's end (robust to a stray point).
END_QUANTILE = 0.98
#: A limb's end counts where a sensor sees past it 1, 2 and 4 times this far along the limb, m.
END_STEP = 0.05

#: ``seen_past(point (3,), step (3,)) -> bool``: a sensor sees past the world point that way.
SeenPast = Callable[[np.ndarray, np.ndarray], bool]
#: ``seen_above(point (3,)) -> bool``: a sensor sees past the world point upwards in its image.
SeenAbove = Callable[[np.ndarray], bool]


def seen_above(point: np.ndarray, views, behind: float) -> bool:
    """Whether a range image of ``views`` (``evidence.RangeImage``) has data above the world
    ``point`` (3,) in its column (or a neighbour's: a thinned image leaves holes) at least
    ``behind`` metres further than the point: the background past the top of a head, whatever
    the bins between (the head's own top, where the point is the highest of a few of its data,
    is no further than the point). None (the view's top edge above the head, or nothing to
    see there) says the head may go on above the view. A probe a fixed distance above a crown
    2-3 cm below the view's top edge falls outside the image, and the frames whose crown came
    out low are those where it does not."""
    point = np.asarray(point, dtype=np.float64)
    for view in views:
        cell, rng = view.bins(point[None, :])
        a, e = cell[0] - view.offset
        if not (0 <= a < view.grid.shape[0] and e < view.grid.shape[1] - 1):
            continue  # beside the image, or at its top row: nothing above is in view
        above = view.grid[max(a - 1, 0):a + 2, max(e + 1, 0):]
        if np.any(np.isfinite(above) & (above >= rng[0] + behind)):
            return True
    return False


def quantile(values: np.ndarray, q: float) -> float:
    """``np.quantile(values, q)`` (its default, linear method) of (N,) finite values, the same
    number to the bit, without numpy's general machinery (a frame asks for a few quantiles of
    a few hundred values; there the machinery is most of the cost)."""
    n = len(values)
    if n == 0 or not np.isfinite(values).all():
        return float(np.quantile(values, q))
    virtual = (n - 1) * q
    if virtual >= n - 1:
        return float(np.max(values))
    if virtual < 0:
        return float(np.min(values))
    below = int(np.floor(virtual))
    part = np.partition(values, (below, below + 1))
    a, b, t = float(part[below]), float(part[below + 1]), virtual - below
    if t >= 0.5:  # numpy's lerp, from the nearer end
        return b - (b - a) * (1 - t)
    return a + (b - a) * t


def data_end(z: np.ndarray) -> float:
    """Where a limb's data (N,) end along its axis (metres): their :data:`END_QUANTILE` q,
    robust to a stray point, moved out by the share of the data that lies beyond it. For data
    spread evenly over [a, b] the q-quantile is (1 - q)(b - a) short of b and the span between
    the (1 - q)- and q-quantiles is (2q - 1)(b - a), so b = Q(q) + (1 - q) / (2q - 1) times
    that span."""
    q = END_QUANTILE
    top, bottom = quantile(z, q), quantile(z, 1.0 - q)
    return top + (1.0 - q) / (2.0 * q - 1.0) * (top - bottom)


def median(values) -> float:
    """``np.median`` of a few finite values (a dimension's window), the same number."""
    ordered = sorted(values)
    n = len(ordered)
    if n % 2:
        return float(ordered[n // 2])
    return (ordered[n // 2 - 1] + ordered[n // 2]) / 2.0


def _sides(kind: str) -> tuple[str, str]:
    return f"l_{kind}", f"r_{kind}"


@dataclass
class _Track:
    """One dimension's prior (at scale 1), its recent values and how many frames supported it."""

    prior: float
    values: deque
    count: int = 0
    median: float | None = None  #: of ``values``, kept until a value is added (None: not yet)

    def add(self, value: float) -> None:
        self.values.append(value)
        self.count += 1
        self.median = None

    def value_median(self) -> float:
        if self.median is None:
            self.median = median(self.values)
        return self.median


class BodySizeEstimator:
    """Accumulates the frames' evidence on the body's dimensions; see the module docstring."""

    def __init__(self, config: BodySizeConfig):
        self.config = config
        self._tracks: dict[str, _Track] | None = None
        self._prior_model: BodyModel | None = None  #: the model the prior came from, scale 1
        self._applied: dict[str, float] = {}

    # --- the interface ------------------------------------------------------------------------
    def observe(self, model: BodyModel, bands: Bands, result: LoopResult,
                seen_past: SeenPast | None = None,
                seen_above: SeenAbove | None = None) -> BodyModel | None:
        """Take one fitted frame (``result`` of the loop on ``model`` with ``bands``); a resized
        model when the estimate changed enough, else None.

        Uses the fitted world <- limb poses and the frame's point correspondences (free, body
        and limb points; not bands, relations or rays), with each limb's count and residual.
        ``seen_past(point, step)`` says whether a sensor sees past a world point (3,) in the
        direction ``step`` (3,): where a limb's data end there is the limb's end; where it does
        not (the image border, something in front) the data end short of it, and the frame
        says nothing of that length (None: every end counts). ``seen_above(point)`` says the
        same of the highest point of the head's data, upwards in the sensor's image (None:
        every crown counts).
        """
        if not self.config.enabled or not self._has_limbs(model):
            return None
        if self._tracks is None:
            self._start(model)
        if len(model.limbs) != len(self._prior_model.limbs):  # a held object: leave the model be
            return None
        s = model.scale
        with np.errstate(invalid="ignore"):
            held = ((result.n_points >= self.config.min_points)
                    & (result.residual <= self.config.max_residual))
        rot, trans, data, limb = data_poses(result, held, model, self.config.data_iterations,
                                             self.config.data_trim)
        local = np.einsum("mji,mj->mi", rot[limb], data - trans[limb]) / s
        samples = self._samples(model, bands, rot, trans, local, limb, held, seen_past,
                                seen_above, data)
        for name, value in samples.items():
            if np.isfinite(value):
                self._tracks[name].add(float(value))
        estimate = self.estimate()
        if all(abs(estimate[k] - self._applied[k]) < self._threshold(k) for k in estimate):
            return None
        self._applied = estimate
        return self.model_of(model, estimate)

    def estimate(self) -> dict[str, float]:
        """The current estimate of every dimension (metres at scale 1, or factors)."""
        if self._tracks is None:
            return {}
        c = self.config
        out = {}
        for name, track in self._tracks.items():
            value = track.prior
            if track.values:
                evidence = track.count / (track.count + c.prior_frames)
                value = track.prior + evidence * (track.value_median() - track.prior)
            lo, hi = self._range(name)
            out[name] = float(np.clip(value, lo * track.prior, hi * track.prior))
        return out

    # --- the dimensions of a model and a model of dimensions ----------------------------------
    @staticmethod
    def _has_limbs(model: BodyModel) -> bool:
        need = ["torso", "head", *_sides("upper_arm"), *_sides("lower_arm"),
                *_sides("upper_leg"), *_sides("lower_leg")]
        return all(n in model.index for n in need)

    def _start(self, model: BodyModel) -> None:
        prior = model.scaled(1.0)
        self._prior_model = prior
        dims = dimensions_of(prior)
        self._tracks = {k: _Track(v, deque(maxlen=self.config.window_frames))
                        for k, v in dims.items()}
        self._applied = dict(dims)

    def model_of(self, model: BodyModel, estimate: dict[str, float]) -> BodyModel:
        """The prior resized to the dimensions ``estimate`` (at scale 1), at ``model``'s scale."""
        return resized(self._prior_model, estimate).scaled(model.scale)

    def _range(self, name: str) -> tuple[float, float]:
        c = self.config
        if name in WIDTHS:
            return c.width_range
        if name in SHARES:
            return c.share_range
        return c.length_range

    def _threshold(self, name: str) -> float:
        if name in SHARES:
            return 0.05 * self._tracks[name].prior
        return self.config.min_change

    # --- one frame's samples ------------------------------------------------------------------
    def _samples(self, model: BodyModel, bands: Bands, rot, trans, local, limb, held,
                 seen_past: SeenPast | None = None, seen_above: SeenAbove | None = None,
                 data: np.ndarray | None = None):
        c = self.config
        ix = model.index
        s = model.scale
        gaps = joint_gaps(model, bands, rot, trans)  # (3,) parent frame per joint name, metres
        samples: dict[str, float] = {}

        def points_of(name: str) -> np.ndarray:
            return local[limb == ix[name]]

        def seen_end(i: int, end: float) -> bool:
            """Whether limb ``i``'s data end ``end`` (metres along its axis, scale 1) is its
            end: a sensor sees past it, along the axis."""
            if seen_past is None:
                return True
            axis = rot[i][:, 2]
            return seen_past(rot[i] @ np.array([0.0, 0.0, end * s]) + trans[i], END_STEP * axis)

        def crown_in_view() -> bool:
            """Whether a sensor sees past the highest of the head's data, upwards."""
            if seen_above is None or data is None:
                return True
            world = data[limb == ix["head"]]
            return seen_above(world[np.argmax(world[:, 2])])

        def tied(values: list[float]) -> float:
            return float(np.mean(values)) if values else float("nan")

        torso = points_of("torso")
        facing = False
        if held[ix["torso"]] and len(torso) >= c.min_points:
            spread = quantile(torso[:, 1], 0.95) - quantile(torso[:, 1], 0.05)
            facing = spread >= c.facing_spread * 2.0 * max(model.b0[0], model.b1[0]) / s

        # torso and head: the top of the head's data (its crown) above the torso's base, where
        # the head's bands put vc7 on the torso and then along the head's axis. Along its own
        # axis a head's data hardly place it (a frustum's cap sits where the crown's points
        # are, the neck goes on into the torso): the crown's height is measured, the split
        # at vc7 is not, so the two keep the prior's proportion. Only where a sensor sees past
        # the crown: a head cut by the view's top edge (a tall person near the robot, one
        # walking toward it) ends there, short of its crown, and read as the crown it shrank
        # torso and head by the part out of view
        head = points_of("head")
        crown_seen = (held[ix["torso"]] and held[ix["head"]] and "vc7" in gaps
                      and len(head) >= c.min_points and crown_in_view())
        if crown_seen:
            crown = model.length[0] / s + gaps["vc7"][2] / s + data_end(head[:, 2])
            torso_share = self._tracks["torso_length"].prior / (
                self._tracks["torso_length"].prior + self._tracks["head_length"].prior)
            samples["torso_length"] = torso_share * crown
            samples["head_length"] = (1.0 - torso_share) * crown

        widths = []
        hips = []
        arms, arm_shares, legs, leg_shares = [], [], [], []
        for side, sign in (("l", 1.0), ("r", -1.0)):
            upper, lower = ix[f"{side}_upper_arm"], ix[f"{side}_lower_arm"]
            shoulder = gaps.get(f"{side}_shoulder")
            if facing and held[upper] and shoulder is not None:
                # along its own axis a limb's data do not place it: only the gap across it counts
                across, axis = _across(shoulder, rot[0].T @ rot[upper][:, 2])
                place = model.placement_translation[upper] + across
                if abs(axis[1]) < AXIAL:
                    widths.append(sign * place[1] / s)
            bend = _bend(rot[upper], rot[lower])
            elbow = gaps.get(f"{side}_elbow")
            tip = local[limb == lower]
            if held[upper] and held[lower] and len(tip) >= c.min_points and elbow is not None:
                # the arm's reach: the elbow where its bands put it, then the lower arm's data
                upper_length = model.length[upper] / s + elbow[2] / s
                end = data_end(tip[:, 2])
                if seen_end(lower, end):  # a hand below the view is no shorter arm
                    arms.append(upper_length + end)
                if bend >= c.min_bend:  # a bent arm's hand is often hidden: the model's reach
                    arm_shares.append(upper_length * s / (model.length[upper] + model.length[lower]))
            thigh, shin = ix[f"{side}_upper_leg"], ix[f"{side}_lower_leg"]
            hip = gaps.get(f"{side}_hip")
            if facing and held[thigh] and hip is not None:
                across, axis = _across(hip, rot[0].T @ rot[thigh][:, 2])
                if abs(axis[1]) < AXIAL:
                    hips.append(sign * (model.placement_translation[thigh][1] + across[1]) / s)
            knee = gaps.get(f"{side}_knee")
            if held[thigh] and held[shin] and knee is not None:
                thigh_length = model.length[thigh] / s + knee[2] / s
                if _bend(rot[thigh], rot[shin]) >= c.min_bend:
                    leg_shares.append(thigh_length / (thigh_length + model.length[shin] / s))
                tilt = float(np.arccos(np.clip(rot[shin][:, 2] @ np.array([0, 0, -1.0]), -1, 1)))
                # the hip's height the fit gives is the crown's less the torso and head above
                # it: with no crown in view only the legs themselves hold it (the torso's data
                # go on along its axis), and the sole's height above the floor then measures
                # the model's own leg, or drifts with the fit (a walker's leg samples fell 16 % in
                # 2 s once the head left the view, and the model sank with it)
                if (crown_seen and tilt <= c.max_standing_tilt
                        and _bend(rot[thigh], rot[shin]) < c.min_bend):
                    sole = rot[shin] @ np.array([0.0, 0.0, model.length[shin]]) + trans[shin]
                    # the sole's height above the floor is what the leg lacks (along its tilt)
                    legs.append((thigh_length + model.length[shin] / s
                                 + sole[2] / np.cos(tilt) / s, sole[2]))
        samples["shoulder_width"] = tied(widths)
        samples["hip_width"] = tied(hips)
        # an occluded hand or one taken by a neighbour only shortens the reach: the longer arm
        samples["arm_length"] = max(arms) if arms else float("nan")
        samples["upper_arm_share"] = tied(arm_shares)
        samples["upper_leg_share"] = tied(leg_shares)
        if legs:  # the standing foot is the lower one: the other may be lifted
            samples["leg_length"] = min(legs, key=lambda x: x[1])[0]

        return samples


def data_poses(result: LoopResult, held: np.ndarray, model: BodyModel | None = None,
               iterations: int = 1, trim: float = np.inf):
    """Where the frame's data alone put each limb: the fit's poses moved by least-squares steps
    on the last iteration's point correspondences without the bands (the bands hold a limb
    part of the way to its joint, which hides the gap the data would leave).

    One step (the default) is Horn's solution on those correspondences as the loop left them.
    More ``iterations`` (with ``model``) make it an ICP of each limb alone on its own data,
    closest points on its frustum found anew each step (the compiled kernel, converged), so that
    the limb settles where its data are rather than one step from where its bands held it; data
    further than ``trim`` metres from the limb are left out (a misplaced joint lets the limb's
    box take in its neighbour's surface), except beyond a free end (:func:`_beyond_end`). Limbs
    not ``held`` keep the fitted pose. Returns rot (L, 3, 3), trans (L, 3), and the data points
    (M, 3) world with their limbs (M,) (those kept in the last step)."""
    rot, trans = result.rotation, result.translation
    corr = result.correspondences
    points = np.isin(corr.kind, _POINT_KINDS)
    data, limb, weight = corr.data[points], corr.limb[points], corr.weight[points]
    local = np.einsum("mji,mj->mi", rot[limb], corr.model[points] - trans[limb])
    distance = np.linalg.norm(corr.data[points] - corr.model[points], axis=1)
    keep = np.ones(len(data), dtype=bool)
    steps = max(1, iterations) if model is not None else 1
    trimmed = np.isfinite(trim) and model is not None
    for step in range(steps):
        if step > 0 or trimmed:  # the data in their limb's frame at its current pose
            seen = np.einsum("mji,mj->mi", rot[limb], data - trans[limb])
        if step > 0:  # the closest points on the limb's surface at its new pose
            local, distance = kernels.closest_points_on_frustums(
                np.ascontiguousarray(seen), limb, model.a0, model.b0, model.a1, model.b1,
                model.length)
        if trimmed:
            keep = (distance <= trim) | _beyond_end(seen, model, limb, trim)
        # numpy's Horn, not the compiled one: the kernel's differences in the last bits move an
        # estimate across min_change now and then, and the track with it
        new_rot, new_trans, valid = geometry.horn_batch(local, data, np.where(keep, weight, 0.0),
                                                        limb, len(rot))
        use = valid & held
        rot = np.where(use[:, None, None], new_rot, rot)
        trans = np.where(use[:, None], new_trans, trans)
    return rot, trans, data[keep], limb[keep]


def _beyond_end(local: np.ndarray, model: BodyModel, limb: np.ndarray, trim: float) -> np.ndarray:
    """(M,) True for points (M, 3) in their limb's frame beyond one of its end caps but within
    its end's ellipse enlarged by ``trim``: a limb longer than the model goes on there (the
    finger tips, the top of the head, an upper arm's data past the model's elbow), so the data
    the fit gave the limb there are kept however far beyond the cap they lie."""
    top = local[:, 2] > model.length[limb]
    a = np.where(top, model.a1[limb], model.a0[limb]) + trim
    b = np.where(top, model.b1[limb], model.b0[limb]) + trim
    inside = (local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0
    return inside & (top | (local[:, 2] < 0.0))


def _across(gap: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The part of a joint's ``gap`` (3,) across the child's unit ``axis`` (3,) (both in the
    parent's frame), and the axis."""
    return gap - np.dot(gap, axis) * axis, axis


def _bend(parent_rot: np.ndarray, child_rot: np.ndarray) -> float:
    """Angle (radians) between a limb's axis and its child's."""
    return float(np.arccos(np.clip(parent_rot[:, 2] @ child_rot[:, 2], -1.0, 1.0)))


def joint_gaps(model: BodyModel, bands: Bands, rot, trans) -> dict[str, np.ndarray]:
    """Per joint name, the mean of its bands' (child end - parent end) in the parent's frame."""
    p, c = bands.ends_world(rot, trans)
    out = {}
    for k, name in enumerate(bands.names):
        rows = bands.joint == k
        if rows.any():
            parent = bands.parent[rows][0]
            out[name] = rot[parent].T @ (c[rows] - p[rows]).mean(axis=0)
    return out


# --- dimensions <-> model ------------------------------------------------------------------------
def dimensions_of(model: BodyModel) -> dict[str, float]:
    """The :data:`DIMENSIONS` of a model with the ten default limbs (metres at its scale; the
    left side's where left and right are tied)."""
    ix = model.index
    length = model.length
    out = {
        "torso_length": float(length[0]),
        "head_length": float(length[ix["head"]]),
        "arm_length": float(length[ix["l_upper_arm"]] + length[ix["l_lower_arm"]]),
        "leg_length": float(length[ix["l_upper_leg"]] + length[ix["l_lower_leg"]]),
        "shoulder_width": float(model.placement_translation[ix["l_upper_arm"]][1]),
        "hip_width": float(model.placement_translation[ix["l_upper_leg"]][1]),
        "upper_arm_share": float(length[ix["l_upper_arm"]]
                                 / (length[ix["l_upper_arm"]] + length[ix["l_lower_arm"]])),
        "upper_leg_share": float(length[ix["l_upper_leg"]]
                                 / (length[ix["l_upper_leg"]] + length[ix["l_lower_leg"]])),
    }
    return out


def resized(prior: BodyModel, dims: dict[str, float]) -> BodyModel:
    """The ``prior`` model (ten default limbs) with the dimensions ``dims`` (at its scale):
    the limbs' lengths, the shoulders' and hips' places on the torso (left and right
    mirrored)."""
    m = prior
    sizes = {}  # resizing a limb leaves the others' sections as they are
    for section in SECTIONS:
        names = [section] if section in ("torso", "head") else list(_sides(section))
        if section == "torso":
            length = dims["torso_length"]
        elif section == "head":
            length = dims["head_length"]
        else:
            whole = dims["arm_length"] if "arm" in section else dims["leg_length"]
            share = dims["upper_arm_share"] if "arm" in section else dims["upper_leg_share"]
            length = whole * (share if section.startswith("upper") else 1.0 - share)
        for name in names:
            i = m.index[name]
            sizes[name] = ((m.a0[i], m.b0[i]), (m.a1[i], m.b1[i]), length)
    # the shoulders' and hips' places: forward and up where the resized torso has them, the
    # widths across
    across = {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        across[f"{side}_upper_arm"] = sign * dims["shoulder_width"]
        across[f"{side}_upper_leg"] = sign * dims["hip_width"]
    return prior.with_changes(sizes=sizes, across=across)


def body_record(model: BodyModel) -> dict[str, str]:
    """The ``voodoo.body`` metadata record of a model: its global scale, standing height and
    :data:`DIMENSIONS` (metres; shares as fractions), strings as MCAP metadata wants them;
    empty for a model without the ten default limbs."""
    if not BodySizeEstimator._has_limbs(model):
        return {}
    out = {"scale": f"{model.scale:.4f}", "height_m": f"{model.height():.3f}"}
    for name, value in dimensions_of(model).items():
        out[name if name in SHARES else f"{name}_m"] = f"{value:.4f}"
    return out

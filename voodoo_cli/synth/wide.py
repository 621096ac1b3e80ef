"""The wide set: sequences whose sensor head, camera, room, distance, view, start and company
are drawn per sequence, so that the tracker meets more than the default set's one world.

Sequence ``i`` of a set with seed ``s`` depends only on (s, i) and the ``synth.wide`` settings
(not on the set's size: a set of 24 is the first 24 of a set of 40): category entries are dealt from seeded shuffles of their decks
(:class:`config.WideSetConfig`), the rest is drawn from a generator of its own. A standing
movement's view (full, head out, legs out, upper body only) is met by drawing the head height,
pitch and distance until the ground-truth joints show that view; what they really show is
measured and written into the metadata in every case (:func:`plan.view_flags`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.library import START_POSES, walk_line_travel_s
from voodoo_cli.motion.movements import MOVEMENTS
from voodoo_cli.synth.config import DepthCameraSpec, SynthConfig
from voodoo_cli.synth.plan import CAST, SecondPerson, SequencePlan, person_motion, place, view_flags, cast
from voodoo_cli.synth.room import ROOM_KINDS

#: Movements of the wide set beyond the library's ten: straight walks.
WALKS = {"walk_toward": "toward", "walk_in": "from_side"}
VIEWS = ("full", "head_out", "legs_out", "upper_body")
#: Draws of head height, pitch and distance per sequence before a view is given up.
VIEW_TRIES = 400
#: Walkers toward the robot stop no nearer than this (m).
NEAREST_WALK_M = 1.2
#: The ToF camera's range: nobody is placed farther.
FARTHEST_M = 6.8
#: Tags of the set's random streams.
_DECK, _DRAW = 7100, 7200


def deal(options: list, count: int, rng: np.random.Generator) -> list:
    """``count`` entries of ``options`` in rounds, each round a fresh shuffle of all of them."""
    out: list = []
    while len(out) < count:
        out += [options[k] for k in rng.permutation(len(options))]
    return out[:count]


def _check(config: SynthConfig) -> None:
    wide = config.wide
    if wide.sequences < 1:
        raise VoodooError(f"the wide set needs at least one sequence, not {wide.sequences}")
    known = {"movements": set(MOVEMENTS) | set(WALKS), "views": set(VIEWS), "rooms": set(ROOM_KINDS),
             "start_poses": set(START_POSES)}
    for key, allowed in known.items():
        values = getattr(wide, key)
        if not values:
            raise VoodooError(f"synth.wide.{key} must not be empty")
        for v in values:
            if v not in allowed:
                raise VoodooError(f"unknown synth.wide.{key} entry {v!r}: choose among {', '.join(sorted(allowed))}")
    if not wide.cameras or not wide.second_person:
        raise VoodooError("synth.wide.cameras and synth.wide.second_person must not be empty")
    for camera in wide.cameras:
        if camera.width < 8 or camera.height < 8 or not 10.0 <= camera.fov_x_deg <= 120.0 or not camera.rates_hz:
            raise VoodooError(f"camera {camera.name!r}: needs a size of at least 8 x 8, a field of view of "
                              "10 to 120 degrees and at least one rate")
    if any(not 0 <= s < CAST for s in wide.subjects):
        raise VoodooError(f"synth.wide.subjects are indices 0 to {CAST - 1}")
    subjects = wide.subjects or list(range(CAST))
    if any(wide.second_person) and len(set(subjects)) < 2:
        raise VoodooError("a second person needs at least two subjects in synth.wide.subjects")


def wide_plans(config: SynthConfig) -> list[SequencePlan]:
    """The ``config.wide.sequences`` plans of the wide set of seed ``config.seed``."""
    _check(config)
    wide = config.wide
    n = wide.sequences
    decks = {
        "movement": wide.movements, "view": wide.views, "room": wide.rooms, "start_pose": wide.start_poses,
        "second_person": wide.second_person, "camera": wide.cameras,
        "subject": wide.subjects or list(range(CAST)),
    }
    dealt = {key: deal(list(options), n, np.random.default_rng([config.seed, _DECK, k]))
             for k, (key, options) in enumerate(decks.items())}
    return [draw_plan(i, config, {key: cards[i] for key, cards in dealt.items()}) for i in range(n)]


def stereo_rate(tof_rate_hz: float, max_rate_hz: float) -> float:
    """The ToF rate divided by the smallest whole number that brings it to ``max_rate_hz`` or
    below."""
    return tof_rate_hz / max(1, math.ceil(tof_rate_hz / max_rate_hz - 1e-9))


def _view_holds(view: str, flags: dict) -> bool:
    head, legs, upper = flags["head_out_of_view"], flags["legs_out_of_view"], flags["upper_body_only"]
    if view == "full":
        return not (head or legs or upper) and flags["all_in_view_fraction"] >= 0.9
    if view == "head_out":
        return head and flags["in_view_fraction"] >= 0.9
    if view == "legs_out":
        return legs and not head and not upper
    return upper and not head


def _view_distance(view: str, config: SynthConfig) -> tuple[float, float]:
    lo, hi = config.wide.distance_m
    limits = {"full": (max(lo, 2.0), hi), "head_out": (lo, min(hi, 3.0)), "legs_out": (lo, min(hi, 3.5)),
              "upper_body": tuple(config.wide.close_range_m)}
    low, high = limits[view]
    return low, max(low, high)


def draw_plan(index: int, config: SynthConfig, cards: dict) -> SequencePlan:
    """Plan ``index`` of the wide set from its dealt ``cards`` (movement, view, room, start pose,
    second person, camera, subject) and its own generator."""
    wide = config.wide
    rng = np.random.default_rng([config.seed, _DRAW, index])
    camera: DepthCameraSpec = cards["camera"]
    rate = float(camera.rates_hz[int(rng.integers(len(camera.rates_hz)))])
    key = cards["movement"]
    walk_path = WALKS.get(key, "loop" if key == "walk" else "none")
    standing = walk_path == "none"
    # The motion library takes a captured clip for odd seeds where it has one (and the start
    # pose is arms down): three in four of those movements come from motion capture.
    seed = 2 * (1000 * config.seed + index) + int(rng.random() < 0.75)
    plan = SequencePlan(
        name=f"wide_{index:03d}_{key}", set_name="wide", index=index, seed=seed,
        movement="walk" if key in WALKS else key, motion="walk_line" if key in WALKS else key,
        walk_path=walk_path, subject_index=int(cards["subject"]), duration_s=wide.duration_s,
        camera=camera.name, tof_width=camera.width, tof_height=camera.height, tof_fov_x_deg=camera.fov_x_deg,
        tof_rate_hz=rate, stereo_rate_hz=stereo_rate(rate, wide.stereo_max_rate_hz),
        head_height_m=float(rng.uniform(*wide.head_height_m)), head_pitch_deg=float(rng.uniform(*wide.pitch_deg)),
        distance_m=0.0, lateral_m=0.0, yaw_deg=180.0, room=cards["room"], room_seed=int(rng.integers(2**31)),
        view=cards["view"] if standing else "walking", start_pose=cards["start_pose"],
        start_hold_s=float(rng.uniform(0.8, 1.6)),
    )
    lo, hi = wide.distance_m
    speed = float(rng.uniform(*wide.walk_speed_m_s))
    walk_start = float(rng.uniform(0.3, 1.0))
    travel = walk_line_travel_s(plan.duration_s, rate, walk_start)
    if walk_path == "toward":
        start = float(rng.uniform(max(lo, hi - 1.0), hi))
        speed = min(speed, (start - max(lo, NEAREST_WALK_M)) / travel)
        plan = dataclasses.replace(plan, distance_m=start, lateral_m=float(rng.uniform(-0.4, 0.4)),
                                   yaw_deg=180.0 + float(rng.uniform(-10.0, 10.0)), walk_speed_m_s=speed,
                                   walk_start_s=walk_start)
    elif walk_path == "from_side":
        depth = float(rng.uniform(max(lo, 1.5), max(max(lo, 1.5), min(hi, 4.5))))
        side = 1.0 if rng.random() < 0.5 else -1.0
        fov = max(camera.fov_x_deg, config.stereo.fov_x_deg)
        half_width = depth * np.tan(np.radians(fov) / 2.0)
        margin = float(rng.uniform(0.4, 0.9))
        length = half_width + margin + float(rng.uniform(-0.5, 0.5)) * half_width
        plan = dataclasses.replace(plan, distance_m=depth, lateral_m=side * (half_width + margin),
                                   yaw_deg=-side * 90.0 + float(rng.uniform(-10.0, 10.0)),
                                   walk_speed_m_s=float(np.clip(length / travel, 0.6, 1.6)),
                                   walk_start_s=walk_start)
    elif walk_path == "loop":
        plan = _fit_loop(plan, config, rng)
    else:
        plan = _fit_view(plan, config, rng)
    if cards["second_person"]:
        plan = _with_second_person(plan, config, rng)
    return plan


def _fit_view(plan: SequencePlan, config: SynthConfig, rng: np.random.Generator) -> SequencePlan:
    """``plan`` with a head height, pitch, distance, lateral offset and yaw under which its
    person shows ``plan.view``; after :data:`VIEW_TRIES` draws, the last one (the metadata
    then says what it shows)."""
    wide = config.wide
    motion, _ = person_motion(plan, cast(plan.set_name)[plan.subject_index], plan.tof_rate_hz)
    frames = slice(None, None, max(1, int(round(plan.tof_rate_hz / 5))))
    low, high = _view_distance(plan.view, config)
    for _ in range(VIEW_TRIES):
        plan = dataclasses.replace(
            plan, head_height_m=float(rng.uniform(*wide.head_height_m)),
            head_pitch_deg=float(rng.uniform(*wide.pitch_deg)), distance_m=float(rng.uniform(low, high)),
            lateral_m=float(rng.uniform(-0.3, 0.3)),
            yaw_deg=180.0 + float(rng.uniform(-wide.yaw_jitter_deg, wide.yaw_jitter_deg)),
        )
        placed = place(motion, plan.distance_m, plan.lateral_m, plan.yaw_deg)
        if _view_holds(plan.view, view_flags(placed.joints[frames], plan.head(config).tof)):
            break
    return plan


def _fit_loop(plan: SequencePlan, config: SynthConfig, rng: np.random.Generator) -> SequencePlan:
    """``plan`` (a walk of the library: a loop, or a captured walk going wherever it went) with
    its path's bounding box centred at a drawn distance, no nearer than NEAREST_WALK_M."""
    lo, hi = config.wide.distance_m
    yaw = 180.0 + float(rng.uniform(-15.0, 15.0))
    centre, lateral = float(rng.uniform(lo, hi)), float(rng.uniform(-0.3, 0.3))
    motion, _ = person_motion(plan, cast(plan.set_name)[plan.subject_index], plan.tof_rate_hz)
    path = place(motion, 0.0, 0.0, yaw).joints[:, 0, :2]
    mid = 0.5 * (path.min(axis=0) + path.max(axis=0))
    shift = np.array([centre, lateral]) - mid
    shift[0] += max(0.0, max(lo, NEAREST_WALK_M) - (path[:, 0] + shift[0]).min())
    shift[0] -= max(0.0, (path[:, 0] + shift[0]).max() - FARTHEST_M + 1.0)
    return dataclasses.replace(plan, distance_m=float(shift[0]), lateral_m=float(shift[1]), yaw_deg=yaw)


def _with_second_person(plan: SequencePlan, config: SynthConfig, rng: np.random.Generator) -> SequencePlan:
    """``plan`` with another subject of the set walking across behind the first person."""
    subjects = [s for s in (config.wide.subjects or range(CAST)) if s != plan.subject_index]
    motion, _ = person_motion(plan, cast(plan.set_name)[plan.subject_index], plan.tof_rate_hz)
    farthest = float(place(motion, plan.distance_m, plan.lateral_m, plan.yaw_deg).joints[:, :, 0].max())
    behind = farthest + float(rng.uniform(*config.wide.second_person_behind_m))
    other = SecondPerson(
        subject_index=int(subjects[int(rng.integers(len(subjects)))]),
        distance_m=float(np.clip(behind, farthest + 0.6, max(FARTHEST_M, farthest + 0.6))),
        start_s=float(rng.uniform(0.0, 1.5)), speed_m_s=float(rng.uniform(1.0, 1.5)),
        side=1.0 if rng.random() < 0.5 else -1.0,
    )
    return dataclasses.replace(plan, second_person=other)

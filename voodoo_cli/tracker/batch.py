"""Use the batch: a recording is tracked offline, so frames before the person is found (or
after a loss, before they are found again) can be tracked backwards from the first confident
frame after them.

``backward_filled`` wraps any per-frame stream of tracked steps (objects with ``measurements``,
``posture`` and ``model``, replaced with ``dataclasses.replace``). It holds the steps whose
posture is empty (no person yet, or lost) and those that follow them until a confident one: a
posture whose whole-body score (``Posture.score``) reaches ``init_min_score``. From that frame a
second tracker, started on its poses, steps back through the held measurements, newest first;
in each held frame the better explained of the forward and backward postures is kept
(``preference``: what moved in the frame, the body points in front of the session's
background, where there are any; else the whole-body score), and the backward track stops
where it loses the person.

A track given up for a person nearer the sensor (``nearer_person``: the start before took
whoever was there) has its steps not yet passed on, those that explain none of what moved,
emptied, and held like frames before the first confident one: a track on none of what moved,
before the person came into view, was on the room, and a lost person gives no joints rather
than a track of the room; the backward pass from the person fills the frames in which they
walked in.

A loss can end a track that was never on the person: a start on a person-sized piece of the
room before anybody walked in, held until the person walks in front of it. So the steps of a
track that explains none of what moved (fewer body points than ``lost_min_weight``) are passed
on only ``backward_max_frames`` frames late (a step on what moved passes them all on: the track
is on the person), and a backward track that
starts after a loss goes on back through the frames of the track before the loss, until it
meets that track (their joints within ``backward_agree_m`` of each other on average: the same
person, nothing more to choose) or loses the person; it takes over the newest run of those
frames it explains better in sum. At most ``backward_max_frames`` steps are held (the oldest is
passed on as it was tracked): memory stays bounded however long nobody is found or only the
room is tracked, at about 10 MB a frame for a 640 x 480 depth camera and its stereo pair.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

import numpy as np

from voodoo_cli.tracker import kernels
from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.evidence import ErrorModel, posed_surface, thinned
from voodoo_cli.tracker.initialise import Start
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import BodyModel
from voodoo_cli.tracker.tracker import Posture, Tracker

Step = TypeVar("Step")


def confident(posture: Posture, config: TrackerConfig) -> bool:
    """A frame to track backwards from: initialised and scoring as well as a start must."""
    return posture.initialised and bool(posture.score >= config.init_min_score)


def better(candidate: Posture, current: Posture, config: TrackerConfig) -> bool:
    """Whether ``candidate`` explains its frame better than ``current``: it must pass the
    whole-body check itself (a backward track running out of view does not), and an empty
    posture explains nothing."""
    if not candidate.initialised or not candidate.score >= config.loss_min_score:
        return False
    if not current.initialised:
        return True
    return float(np.nan_to_num(candidate.score)) > float(np.nan_to_num(current.score))


def foreground(posture: Posture, model: BodyModel, measurements: Measurements,
               config: TrackerConfig) -> float:
    """The weight of the frame's body points (those in front of the session's background: what
    moved) within the fit distance of the posture's model surface; 0 for an empty posture or a
    frame without body points. The nearness is ``kernels.near_surface_within``'s, the answer
    of Open3D's KD-tree (``loop.near_model_surface``, the tests' reference) without building
    a tree for every posture."""
    if not posture.initialised or not measurements.body:
        return 0.0
    points, weights, surface, radii = _foreground_inputs(posture, model, measurements, config)
    near = kernels.near_surface_within(np.ascontiguousarray(points, dtype=np.float64), surface,
                                       np.ascontiguousarray(radii, dtype=np.float64))
    return float(weights[near].sum())


def _foreground_inputs(posture: Posture, model: BodyModel, measurements: Measurements,
                       config: TrackerConfig):
    """The thinned body points (N, 3), their weights (N,), the posed model surface (S, 3)
    and each point's fit distance (N,) of :func:`foreground`."""
    cap = config.loss_check_points
    points = thinned(np.concatenate([m.points for m in measurements.body]), cap)
    weights = thinned(np.concatenate([m.weights for m in measurements.body]), cap)
    rot = np.stack([posture.limb_poses[n].rotation for n in model.names])
    trans = np.stack([posture.limb_poses[n].translation for n in model.names])
    surface = posed_surface(model, rot, trans, config.kdtree_spacing)
    errors = ErrorModel.of(config)
    return points, weights, surface, errors.fit(errors.sigma(weights))


def preference(candidate: Posture, candidate_model: BodyModel, current: Posture,
               current_model: BodyModel, measurements: Measurements, config: TrackerConfig) -> float:
    """How much better ``candidate`` explains its frame than ``current``, in [-1, 1] where
    either explains what moved in the frame (at least ``lost_min_weight`` of body points, what
    holds a limb): the difference of the body point weights they explain over the larger. A
    person half out of view at the side explains what moved there, though too little of the
    model has data to pass the whole-body check; a track on a piece of the room explains none
    of it. Elsewhere the whole-body scores decide (``better``): 1 or -1."""
    mine = foreground(candidate, candidate_model, measurements, config)
    theirs = foreground(current, current_model, measurements, config)
    if max(mine, theirs) >= config.lost_min_weight:
        return (mine - theirs) / max(mine, theirs)
    return 1.0 if better(candidate, current, config) else -1.0


def agree(a: Posture, b: Posture, distance: float) -> bool:
    """Both postures place the person: their common joints within ``distance`` metres of each
    other on average."""
    names = [n for n in a.joints if n in b.joints]
    if not names:
        return False
    gaps = [float(np.linalg.norm(a.joints[n] - b.joints[n])) for n in names]
    return float(np.mean(gaps)) < distance


def backward_filled(steps: Iterable[Step], make_tracker: Callable[[], Tracker],
                    config: TrackerConfig) -> Iterator[Step]:
    """The same steps in the same order, held ones (and, after a loss, those of the track
    before it) improved by the backward pass."""
    window = config.backward_max_frames
    recent: deque = deque()  # steps already decided, passed on ``window`` frames late
    held: deque = deque()
    after_loss = False  # the held run began where a track was lost (not at the first frames)
    for step in steps:
        posture = step.posture
        if posture.took_over and recent:
            # the track before was given up for a person: its steps on none of what moved are
            # held empty, for the backward pass from the person to fill where it can
            held.extendleft(reversed([_on_what_moved_or_empty(s, config) for s in recent]))
            recent.clear()
            after_loss = False
        if confident(posture, config):
            if held:
                earlier = list(recent) if after_loss else []
                filled = _track_back(earlier + list(held), len(earlier), step, make_tracker, config)
                if after_loss:  # the earlier frames come back revised
                    recent.clear()
                recent.extend(filled)
                held.clear()
            recent.append(step)
            if foreground(posture, step.model, step.measurements, config) >= config.lost_min_weight:
                yield from recent  # on what moved: no track before it needs revising
                recent.clear()
        elif held or not posture.initialised:
            if not held:
                after_loss = any(s.posture.initialised for s in recent)
            held.append(step)
        else:
            recent.append(step)
        while len(recent) + len(held) > window:  # memory bound: the oldest is passed on
            yield recent.popleft() if recent else held.popleft()
    yield from recent
    yield from held


def _on_what_moved_or_empty(step: Step, config: TrackerConfig) -> Step:
    """The step as it is where its posture explains what moved in its frame (at least
    ``lost_min_weight`` of body points); else with an empty posture: a track given up for a
    person nearer the sensor that explained none of what moved was on the room (or a person
    the background took in), not on the person who came into view."""
    posture = step.posture
    if not posture.initialised or foreground(posture, step.model, step.measurements,
                                             config) >= config.lost_min_weight:
        return step
    return dataclasses.replace(step, posture=Posture(stamp=posture.stamp))


def _track_back(out: list, earlier: int, anchor, make_tracker: Callable[[], Tracker],
                config: TrackerConfig) -> list:
    """The steps ``out``, each with the better of its forward and backward posture, tracked
    back from ``anchor``; the first ``earlier`` of them are the frames of the track before a
    loss, where the backward track stops once it meets that track.

    In those frames the two tracks may be on different things (one on the person, one on the
    room), and the person does not jump between them from frame to frame: the backward track
    takes over the newest run of them whose summed ``preference`` over the earlier track is
    the largest (none where it gains nothing), rather than each frame it explains better."""
    tracker = make_tracker()
    model = anchor.model
    poses = anchor.posture.limb_poses
    tracker.start(Start(model, np.stack([poses[n].rotation for n in model.names]),
                        np.stack([poses[n].translation for n in model.names])))
    revised: dict[int, tuple[Posture, BodyModel, float]] = {}  # posture, model, gain
    for i in range(len(out) - 1, -1, -1):
        backward = tracker.step(out[i].measurements)
        if not backward.initialised:
            break  # lost going back: the frames before stay as the forward pass left them
        if i < earlier and agree(backward, out[i].posture, config.backward_agree_m):
            break  # the two tracks are on the same person from here back
        gain = preference(backward, tracker.model, out[i].posture, out[i].model,
                          out[i].measurements, config)
        if i >= earlier:
            if gain > 0.0:
                out[i] = dataclasses.replace(out[i], posture=backward, model=tracker.model)
        else:
            revised[i] = (backward, tracker.model, gain)
    total, best, start = 0.0, 0.0, earlier
    for i in range(earlier - 1, -1, -1):
        if i not in revised:
            break
        total += revised[i][2]
        if total > best:
            best, start = total, i
    for i in range(start, earlier):
        out[i] = dataclasses.replace(out[i], posture=revised[i][0], model=revised[i][1])
    return out

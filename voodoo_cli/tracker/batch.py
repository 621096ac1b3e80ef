"""Use the batch: a recording is tracked offline, so frames before the person is found (or
after a loss, before they are found again) can be tracked backwards from the first confident
frame after them.

``backward_filled`` wraps any per-frame stream of tracked steps (objects with ``measurements``,
``posture`` and ``model``, replaced with ``dataclasses.replace``). It holds the steps whose
posture is empty (no person yet, or lost) and those that follow them until a confident one: a
posture whose whole-body score (``Posture.score``) reaches ``init_min_score``. From that frame a
second tracker, started on its poses, steps back through the held measurements, newest first;
in each held frame the better explained of the forward and backward postures is kept, and the
backward track stops where it loses the person. At most ``backward_max_frames`` steps are held
(the oldest is passed on as it was tracked): memory stays bounded however long nobody is found.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

import numpy as np

from voodoo_cli.tracker.config import TrackerConfig
from voodoo_cli.tracker.initialise import Start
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


def backward_filled(steps: Iterable[Step], make_tracker: Callable[[], Tracker],
                    config: TrackerConfig) -> Iterator[Step]:
    """The same steps in the same order, held ones improved by the backward pass."""
    held: deque = deque()
    for step in steps:
        posture = step.posture
        if confident(posture, config):
            if held:
                yield from _track_back(held, step, make_tracker, config)
                held.clear()
            yield step
        elif held or not posture.initialised:
            held.append(step)
            if len(held) > config.backward_max_frames:
                yield held.popleft()
        else:
            yield step
    yield from held


def _track_back(held: deque, anchor, make_tracker: Callable[[], Tracker],
                config: TrackerConfig) -> list:
    """The held steps, each with the better of its forward and backward posture."""
    tracker = make_tracker()
    model = anchor.model
    poses = anchor.posture.limb_poses
    tracker.start(Start(model, np.stack([poses[n].rotation for n in model.names]),
                        np.stack([poses[n].translation for n in model.names])))
    out = list(held)
    for i in range(len(out) - 1, -1, -1):
        backward = tracker.step(out[i].measurements)
        if not backward.initialised:
            break  # lost going back: the frames before stay as the forward pass left them
        if better(backward, out[i].posture, config):
            out[i] = dataclasses.replace(out[i], posture=backward, model=tracker.model)
    return out

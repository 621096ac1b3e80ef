"""Scoring one tracked sequence against its ground truth: the class 0/1/2 of the paper's Table I.

Follows ``evaluation-protocol.md``; where the protocol leaves a choice open, this module decides:

* **Frame period** T: the median step between distinct track stamps (the truth's when the track
  has a single frame; with neither, only equal stamps pair).
* **Pairing**: each tracked frame takes the ground-truth message of nearest stamp, kept when
  ``|dt| <= T / 2``; other frames are not scored. Several truth messages at one stamp: the first.
* **Grace**: a frame is scored only from ``t0 + grace_s`` on, t0 = the first tracked stamp.
* **Joints**: a joint enters a frame's score when the paired truth carries it (not NaN). A joint
  the tracker did not output (NaN) while the truth carries it is lost in that frame; it has no
  distance, so it is left out of MPJPE, and it counts in PCK as a miss. A paired frame whose
  truth carries no joint at all is not scored (there is nothing to compare).
* **Episode**: a maximal run of consecutive scored frames (unpaired frames between them are
  skipped, not a break) with at least one lost joint. Its duration runs from the stamp of its
  first frame to the stamp of the first scored frame after it, i.e. until tracking is seen to
  have recovered; an episode still running at the last scored frame lasts until one period
  after its last frame. On regular frames both read ``number of frames * T``.
* **Class**: 0 when an episode lasts longer than ``recover_s`` or is still running at the last
  scored frame, 1 when there are episodes and all recovered in time, 2 without episodes.
* **MPJPE** (mm): the mean of all joint distances over scored frames and joints that both carry.
  **PCK**: the fraction of scored (frame, joint) pairs with distance ``<= pck_m``.

Comparisons against the time thresholds allow a microsecond of slack: stamps of epoch times in
float seconds resolve only to about 0.2 us, which must not flip a class at its boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.config import EvaluationConfig
from voodoo_cli.skeleton import JOINT_NAMES

#: Slack of every comparison of stamps against a time threshold, in seconds.
STAMP_SLACK_S = 1e-6

#: Where a :class:`SequenceScore` comes from.
SOURCE_GROUND_TRUTH = "ground_truth"
SOURCE_LABELS = "labels"


def _joint_array(name: str, stamps: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check and convert ``stamps`` (N,) and ``joints`` (N, 16, 3) to float64, or VoodooError."""
    stamps = np.asarray(stamps, dtype=np.float64)
    joints = np.asarray(joints, dtype=np.float64)
    if stamps.ndim != 1:
        raise VoodooError(f"{name} stamps must be one value per frame, not shape {stamps.shape}")
    if joints.shape != (stamps.shape[0], len(JOINT_NAMES), 3):
        raise VoodooError(
            f"{name} joints must have shape ({stamps.shape[0]}, {len(JOINT_NAMES)}, 3), "
            f"not {joints.shape}"
        )
    if not np.all(np.isfinite(stamps)):
        raise VoodooError(f"{name} has a stamp that is not a finite number")
    if np.any(np.isinf(joints)):
        raise VoodooError(f"{name} has an infinite joint coordinate")
    return stamps, joints


@dataclass
class Track:
    """What ``voodoo track`` produced for one session.

    ``stamps`` (F,) in seconds; ``joints`` (F, 16, 3) in metres in ``world``, in
    :data:`~voodoo_cli.skeleton.JOINT_NAMES` order, NaN where the tracker did not output a joint.
    """

    stamps: np.ndarray
    joints: np.ndarray

    def __post_init__(self) -> None:
        self.stamps, self.joints = _joint_array("track", self.stamps, self.joints)


@dataclass
class GroundTruth:
    """The ``/ground_truth/tf`` joints of one session.

    ``stamps`` (G,) in seconds; ``joints`` (G, 16, 3) in metres in ``world``, JOINT_NAMES order,
    NaN where the truth lacks a joint.
    """

    stamps: np.ndarray
    joints: np.ndarray

    def __post_init__(self) -> None:
        self.stamps, self.joints = _joint_array("ground truth", self.stamps, self.joints)


@dataclass
class SequenceScore:
    """The evaluation of one sequence under one input configuration (one row of the reports).

    ``klass`` is 0/1/2, or None when the session failed (``error`` then says why in one line).
    Figures that were not measured (a class from a labels file, a failed session) are NaN, and
    ``episodes`` and ``scored_frames`` are 0; ``source`` tells measured from rated classes.
    """

    sequence: str
    movement: str
    subject: str
    inputs: str
    klass: int | None
    mpjpe_mm: float
    pck: float
    episodes: int
    longest_episode_s: float
    scored_frames: int
    error: str | None = None
    source: str = SOURCE_GROUND_TRUTH


def failed_score(
    *, sequence: str, movement: str, subject: str, inputs: str, error: str, source: str = SOURCE_GROUND_TRUTH
) -> SequenceScore:
    """The row of a session that could not be tracked or scored; ``error`` is its one-line reason."""
    return SequenceScore(
        sequence=sequence,
        movement=movement,
        subject=subject,
        inputs=inputs,
        klass=None,
        mpjpe_mm=float("nan"),
        pck=float("nan"),
        episodes=0,
        longest_episode_s=float("nan"),
        scored_frames=0,
        error=" ".join(str(error).split()),
        source=source,
    )


def frame_period(stamps: np.ndarray) -> float:
    """Median step (s) between the distinct values of ``stamps`` (N,); 0.0 with fewer than two."""
    steps = np.diff(np.unique(stamps))
    return float(np.median(steps)) if steps.size else 0.0


def pair_with_truth(track_stamps: np.ndarray, truth_stamps: np.ndarray, period_s: float) -> np.ndarray:
    """For each tracked stamp (F,), the index of the nearest truth stamp in ``truth_stamps`` (G,).

    ``truth_stamps`` must be sorted ascending. Returns (F,) int, -1 where the nearest truth is
    further than half of ``period_s`` (or there is no truth at all).
    """
    if truth_stamps.size == 0:
        return np.full(track_stamps.shape, -1, dtype=np.intp)
    right = np.clip(np.searchsorted(truth_stamps, track_stamps, side="left"), 0, truth_stamps.size - 1)
    left = np.clip(right - 1, 0, truth_stamps.size - 1)
    # Ties go to the earlier message, so a burst of duplicates at one stamp pairs with its first.
    take_left = np.abs(track_stamps - truth_stamps[left]) <= np.abs(truth_stamps[right] - track_stamps)
    nearest = np.where(take_left, left, right)
    # The first of several truth messages sharing the nearest stamp.
    nearest = np.searchsorted(truth_stamps, truth_stamps[nearest], side="left")
    within = np.abs(truth_stamps[nearest] - track_stamps) <= period_s / 2 + STAMP_SLACK_S
    return np.where(within, nearest, -1)


def loss_episodes(lost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximal runs of True in ``lost`` (S,): (start, end) index arrays (K,), ``end`` exclusive."""
    edges = np.diff(np.concatenate(([0], lost.astype(np.int8), [0])))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def episode_durations(
    stamps: np.ndarray, starts: np.ndarray, ends: np.ndarray, period_s: float
) -> np.ndarray:
    """Duration (K,) in seconds of each episode ``[starts, ends)`` over scored ``stamps`` (S,).

    An episode lasts from its first frame to the first scored frame after it; one still running
    at the last frame lasts until one ``period_s`` after its last frame.
    """
    after = np.append(stamps, stamps[-1] + period_s) if stamps.size else stamps
    return after[ends] - stamps[starts]


def classify(durations_s: np.ndarray, still_running: bool, recover_s: float) -> int:
    """Class 0/1/2 of a sequence from its episode durations (K,) in seconds."""
    if still_running or np.any(durations_s > recover_s + STAMP_SLACK_S):
        return 0
    return 1 if durations_s.size else 2


def score_sequence(
    track: Track,
    truth: GroundTruth,
    config: EvaluationConfig,
    *,
    sequence: str,
    movement: str,
    subject: str,
    inputs: str,
) -> SequenceScore:
    """Score ``track`` against ``truth`` by the protocol (see the module docstring for the choices).

    A track with no frame to score (no frames, none paired with truth, all in the grace period)
    gives a failed row (``klass`` None) whose ``error`` says which.
    """
    names = dict(sequence=sequence, movement=movement, subject=subject, inputs=inputs)
    if track.stamps.size == 0:
        return failed_score(**names, error="the track has no frames")
    if truth.stamps.size == 0:
        return failed_score(**names, error="the ground truth has no messages")

    order = np.argsort(track.stamps, kind="stable")
    stamps, tracked = track.stamps[order], track.joints[order]
    truth_order = np.argsort(truth.stamps, kind="stable")
    truth_stamps, truth_joints = truth.stamps[truth_order], truth.joints[truth_order]

    period = frame_period(stamps) if stamps.size > 1 else frame_period(truth_stamps)
    partner = pair_with_truth(stamps, truth_stamps, period)
    after_grace = stamps >= stamps[0] + config.grace_s - STAMP_SLACK_S
    paired = (partner >= 0) & after_grace
    if not np.any(partner >= 0):
        return failed_score(
            **names,
            error=f"no tracked frame lies within half a frame period ({period / 2:.4g} s) of a "
            f"ground-truth stamp (track {stamps[0]:.3f}..{stamps[-1]:.3f} s, truth "
            f"{truth_stamps[0]:.3f}..{truth_stamps[-1]:.3f} s)",
        )

    if not np.any(paired):
        return failed_score(
            **names, error=f"every paired frame lies within the grace period of {config.grace_s:g} s"
        )
    true_joints = truth_joints[partner[paired]]  # (P, 16, 3)
    tracked = tracked[paired]
    carried = ~np.any(np.isnan(true_joints), axis=2)  # (P, 16) the truth has the joint
    scored = np.any(carried, axis=1)  # (P,)
    if not np.any(scored):
        return failed_score(**names, error="no scored frame: the paired ground truth carries no joint")
    scored_stamps = stamps[paired][scored]  # (S,)
    carried = carried[scored]  # (S, 16)
    error_m = np.linalg.norm(tracked[scored] - true_joints[scored], axis=2)  # (S, 16), NaN = not output
    output = ~np.isnan(error_m)
    measured = carried & output  # distances that enter MPJPE

    lost = carried & (~output | (error_m > config.lost_m))  # (S, 16)
    starts, ends = loss_episodes(np.any(lost, axis=1))
    durations = episode_durations(scored_stamps, starts, ends, period)
    still_running = bool(ends.size) and ends[-1] == scored_stamps.size

    hits = measured & (np.where(measured, error_m, np.inf) <= config.pck_m)
    return SequenceScore(
        **names,
        klass=classify(durations, still_running, config.recover_s),
        mpjpe_mm=float(1000.0 * error_m[measured].mean()) if np.any(measured) else float("nan"),
        pck=float(hits.sum() / carried.sum()),
        episodes=int(starts.size),
        longest_episode_s=float(durations.max()) if durations.size else 0.0,
        scored_frames=int(scored_stamps.size),
    )

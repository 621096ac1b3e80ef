"""Scoring a track against ground truth: every rule of evaluation-protocol.md with a known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.config import EvaluationConfig
from voodoo_cli.evaluation.scoring import (
    GroundTruth,
    Track,
    episode_durations,
    loss_episodes,
    pair_with_truth,
    score_sequence,
)
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES

RATE = 30.0
CONFIG = EvaluationConfig()  # grace 0.5 s, lost 0.20 m, recover 2.0 s, PCK 0.10 m
WRIST = JOINT_INDEX["r_wrist"]
GRACE_FRAMES = 15  # 0.5 s at 30 Hz


def moving_person(seconds: float = 10.0, rate: float = RATE, seed: int = 0) -> GroundTruth:
    """A ground truth of a person swaying about: (F, 16, 3) joints at ``rate``."""
    stamps = 100.0 + np.arange(int(round(seconds * rate))) / rate
    rng = np.random.default_rng(seed)
    rest = rng.uniform(-0.5, 0.5, size=(1, len(JOINT_NAMES), 3)) + [0.0, 0.0, 1.0]
    sway = 0.3 * np.sin(2 * np.pi * 0.4 * (stamps - stamps[0]))[:, None, None]
    return GroundTruth(stamps, rest + sway * np.array([1.0, 0.5, 0.0]))


def close_track(truth: GroundTruth, noise_m: float = 0.02, seed: int = 1) -> Track:
    """A track that follows ``truth`` within ``noise_m`` per axis (never lost)."""
    rng = np.random.default_rng(seed)
    return Track(truth.stamps.copy(), truth.joints + rng.uniform(-noise_m, noise_m, truth.joints.shape))


def displace(track: Track, start_s: float, seconds: float, joint: int = WRIST, by_m: float = 0.5) -> Track:
    """``track`` with ``joint`` moved ``by_m`` away for ``seconds``, ``start_s`` after its start."""
    t = track.stamps - track.stamps[0]
    window = (t >= start_s - 1e-9) & (t < start_s + seconds - 1e-9)
    joints = track.joints.copy()
    joints[window, joint, 0] += by_m
    return Track(track.stamps.copy(), joints)


def score(track: Track, truth: GroundTruth, config: EvaluationConfig = CONFIG):
    return score_sequence(track, truth, config, sequence="s", movement="wave", subject="p", inputs="fused")


def test_clean_track_is_class_2():
    truth = moving_person()
    result = score(close_track(truth), truth)
    assert (result.klass, result.episodes, result.longest_episode_s) == (2, 0, 0.0)
    assert result.scored_frames == 300 - GRACE_FRAMES
    assert result.pck == 1.0
    assert 0.0 < result.mpjpe_mm < 0.02 * math.sqrt(3) * 1000
    assert result.error is None


def test_recovered_one_second_wrist_loss_is_class_1():
    truth = moving_person()
    result = score(displace(close_track(truth), 3.0, 1.0), truth)
    assert (result.klass, result.episodes) == (1, 1)
    assert result.longest_episode_s == pytest.approx(1.0)


def test_three_second_loss_is_class_0():
    truth = moving_person()
    result = score(displace(close_track(truth), 3.0, 3.0), truth)
    assert (result.klass, result.episodes) == (0, 1)
    assert result.longest_episode_s == pytest.approx(3.0)


def test_loss_still_running_at_the_end_is_class_0_however_short():
    truth = moving_person()
    result = score(displace(close_track(truth), 9.8, 1.0), truth)  # the last 6 frames
    assert (result.klass, result.episodes) == (0, 1)
    # it lasts until one period after its last frame
    assert result.longest_episode_s == pytest.approx(6 / RATE)


def test_loss_inside_the_grace_period_is_not_scored():
    truth = moving_person()
    assert score(displace(close_track(truth), 0.0, 0.5), truth).klass == 2
    # the same loss half a second later counts
    assert score(displace(close_track(truth), 0.5, 0.5), truth).klass == 1
    # a loss straddling the end of the grace period counts from the first scored frame
    straddling = score(displace(close_track(truth), 0.2, 0.5), truth)
    assert straddling.klass == 1
    assert straddling.longest_episode_s == pytest.approx(0.2)


def test_grace_starts_at_the_first_tracked_frame():
    truth = moving_person()
    track = close_track(truth)
    late = Track(track.stamps[60:], track.joints[60:])  # tracking started 2 s into the truth
    late = displace(late, 0.0, 0.4)
    assert score(late, truth).klass == 2
    assert score(late, truth).scored_frames == 240 - GRACE_FRAMES


def test_episode_of_exactly_recover_s_is_class_1_and_one_frame_more_is_class_0():
    truth = moving_person()
    exactly = score(displace(close_track(truth), 3.0, 2.0), truth)  # 60 frames
    assert exactly.longest_episode_s == pytest.approx(2.0)
    assert exactly.klass == 1
    longer = score(displace(close_track(truth), 3.0, 2.0 + 1 / RATE), truth)
    assert longer.klass == 0


def test_joint_not_output_counts_as_lost():
    truth = moving_person()
    track = close_track(truth)
    joints = track.joints.copy()
    joints[90:120, JOINT_INDEX["l_elbow"]] = np.nan  # 1 s without the left forearm
    result = score(Track(track.stamps, joints), truth)
    assert (result.klass, result.episodes) == (1, 1)
    assert result.longest_episode_s == pytest.approx(1.0)
    # left out of MPJPE, a miss in PCK
    assert result.pck == pytest.approx(1 - 30 / ((300 - GRACE_FRAMES) * 16))
    assert math.isfinite(result.mpjpe_mm)

    joints[:, JOINT_INDEX["l_elbow"]] = np.nan  # never output at all: lost throughout
    assert score(Track(track.stamps, joints), truth).klass == 0


def test_joint_the_truth_lacks_is_not_scored():
    truth = moving_person()
    track = displace(close_track(truth), 0.0, 10.0, joint=JOINT_INDEX["skull_vertex"], by_m=1.0)
    joints = truth.joints.copy()
    joints[:, JOINT_INDEX["skull_vertex"]] = np.nan
    result = score(track, GroundTruth(truth.stamps, joints))
    assert result.klass == 2
    assert result.pck == 1.0


def test_frames_without_a_truth_partner_are_not_scored():
    truth = moving_person()
    keep = ~((truth.stamps >= 103.0) & (truth.stamps < 106.0))  # truth missing for 3 s
    gappy = GroundTruth(truth.stamps[keep], truth.joints[keep])
    # the tracker is lost exactly while there is no truth: nothing of it is scored
    result = score(displace(close_track(truth), 3.0, 3.0), gappy)
    assert result.klass == 2
    # the 90 frames of the gap have their nearest truth 1/30 s away or more: over half a period
    assert result.scored_frames == 300 - GRACE_FRAMES - 90


def test_episodes_run_across_unpaired_frames():
    truth = moving_person()
    keep = ~((truth.stamps >= 103.5 - 1e-9) & (truth.stamps < 104.0 - 1e-9))  # 15 frames without truth
    gappy = GroundTruth(truth.stamps[keep], truth.joints[keep])
    # lost 3.0..5.0 s; scored lost frames are 3.0..3.5 and 4.0..5.0: one episode of 2 s
    result = score(displace(close_track(truth), 3.0, 2.0), gappy)
    assert (result.klass, result.episodes) == (1, 1)
    assert result.longest_episode_s == pytest.approx(2.0)


def test_two_episodes_are_counted_and_the_longest_reported():
    truth = moving_person()
    track = displace(displace(close_track(truth), 2.0, 0.5), 5.0, 1.5, joint=JOINT_INDEX["l_knee"])
    result = score(track, truth)
    assert (result.klass, result.episodes) == (1, 2)
    assert result.longest_episode_s == pytest.approx(1.5)


def test_thresholds_are_inclusive_where_the_protocol_says_at_most():
    stamps = np.arange(90) / RATE
    truth = GroundTruth(stamps, np.zeros((90, 16, 3)))
    joints = np.zeros((90, 16, 3))
    joints[:, 0, 0] = 0.20  # exactly lost_m: not lost
    joints[:, 1, 0] = 0.10  # exactly pck_m: a hit
    joints[:, 2, 0] = 0.15  # a miss in PCK, not lost
    result = score(Track(stamps, joints), truth)
    assert result.klass == 2
    assert result.pck == pytest.approx(14 / 16)
    assert result.mpjpe_mm == pytest.approx(1000 * (0.20 + 0.10 + 0.15) / 16)


def test_thresholds_come_from_the_config():
    truth = moving_person()
    track = displace(close_track(truth), 3.0, 1.0, by_m=0.3)
    assert score(track, truth).klass == 1
    assert score(track, truth, EvaluationConfig(lost_m=0.4)).klass == 2
    assert score(track, truth, EvaluationConfig(recover_s=0.5)).klass == 0
    assert score(displace(track, 0.0, 4.0), truth, EvaluationConfig(grace_s=4.0)).klass == 2


def test_pairing_by_nearest_stamp_within_half_a_period():
    truth = np.array([0.0, 0.1, 0.2, 0.3, 0.3, 1.0])
    track = np.array([-0.06, -0.04, 0.04, 0.06, 0.26, 0.31, 0.6, 0.96, 1.2])
    expected = [-1, 0, 0, 1, 3, 3, -1, 5, -1]  # ties of duplicates go to the first message
    assert pair_with_truth(track, truth, 0.1).tolist() == expected
    assert pair_with_truth(track, np.array([]), 0.1).tolist() == [-1] * track.size


def test_truth_shifted_by_more_than_half_a_period_pairs_with_its_neighbour():
    truth = moving_person()
    shifted = GroundTruth(truth.stamps + 0.6 / RATE, truth.joints)  # nearest is 0.4 period early
    result = score(close_track(truth), shifted)
    # each frame is compared with the truth of the previous frame: still close, all scored but one
    assert result.scored_frames == 300 - GRACE_FRAMES
    assert result.mpjpe_mm > score(close_track(truth), truth).mpjpe_mm


def test_run_length_and_durations():
    lost = np.array([True, True, False, False, True, False, True, True])
    starts, ends = loss_episodes(lost)
    assert starts.tolist() == [0, 4, 6] and ends.tolist() == [2, 5, 8]
    stamps = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.5, 6.0, 7.0])
    assert episode_durations(stamps, starts, ends, 1.0).tolist() == [2.0, 1.5, 2.0]
    empty = loss_episodes(np.zeros(4, dtype=bool))
    assert empty[0].size == 0 and empty[1].size == 0


def test_order_of_the_input_does_not_matter():
    truth = moving_person()
    track = displace(close_track(truth), 3.0, 1.0)
    order = np.random.default_rng(5).permutation(truth.stamps.size)
    shuffled = score(Track(track.stamps[order], track.joints[order]),
                     GroundTruth(truth.stamps[order[::-1]], truth.joints[order[::-1]]))
    assert shuffled == score(track, truth)


def test_unscorable_sessions_fail_with_a_reason():
    truth = moving_person()
    empty = score(Track(np.zeros(0), np.zeros((0, 16, 3))), truth)
    assert empty.klass is None and "no frames" in empty.error
    elsewhere = score(Track(truth.stamps + 1000.0, truth.joints), truth)
    assert elsewhere.klass is None and "half a frame period" in elsewhere.error
    only_grace = score(Track(truth.stamps[:10], truth.joints[:10]), truth)
    assert only_grace.klass is None and "grace" in only_grace.error
    no_joints = score(close_track(truth), GroundTruth(truth.stamps, np.full_like(truth.joints, np.nan)))
    assert no_joints.klass is None and no_joints.scored_frames == 0


def test_bad_arrays_are_one_line_errors():
    with pytest.raises(VoodooError, match=r"shape \(3, 16, 3\)"):
        Track(np.zeros(3), np.zeros((3, 15, 3)))
    with pytest.raises(VoodooError, match="finite"):
        GroundTruth(np.array([0.0, np.nan]), np.zeros((2, 16, 3)))
    with pytest.raises(VoodooError, match="one value per frame"):
        Track(np.zeros((2, 2)), np.zeros((2, 16, 3)))


def brute_force(track: Track, truth: GroundTruth, config: EvaluationConfig) -> dict:
    """The protocol read literally, one frame and one joint at a time."""
    frames = sorted(zip(track.stamps.tolist(), track.joints))
    messages = sorted(zip(truth.stamps.tolist(), truth.joints), key=lambda m: m[0])
    steps = sorted({b - a for (a, _), (b, _) in zip(frames, frames[1:]) if b > a})
    half = len(steps) // 2
    period = steps[half] if len(steps) % 2 else (steps[half - 1] + steps[half]) / 2
    t0 = frames[0][0]
    errors, hits, total, scored_stamps, lost_flags = [], 0, 0, [], []
    for stamp, joints in frames:
        if stamp < t0 + config.grace_s:
            continue
        best = min(messages, key=lambda m: abs(m[0] - stamp))
        if abs(best[0] - stamp) > period / 2:
            continue
        any_joint, any_lost = False, False
        for j in range(16):
            if np.isnan(best[1][j]).any():
                continue
            any_joint = True
            total += 1
            if np.isnan(joints[j]).any():
                any_lost = True
                continue
            e = math.dist(joints[j], best[1][j])
            errors.append(e)
            hits += e <= config.pck_m
            any_lost |= e > config.lost_m
        if any_joint:
            scored_stamps.append(stamp)
            lost_flags.append(any_lost)
    episodes, i = [], 0
    while i < len(lost_flags):
        if lost_flags[i]:
            k = i
            while k < len(lost_flags) and lost_flags[k]:
                k += 1
            end = scored_stamps[k] if k < len(lost_flags) else scored_stamps[-1] + period
            episodes.append((end - scored_stamps[i], k == len(lost_flags)))
            i = k
        else:
            i += 1
    if any(d > config.recover_s or running for d, running in episodes):
        klass = 0
    else:
        klass = 1 if episodes else 2
    return {
        "klass": klass,
        "mpjpe_mm": 1000 * sum(errors) / len(errors),
        "pck": hits / total,
        "episodes": len(episodes),
        "longest_episode_s": max((d for d, _ in episodes), default=0.0),
        "scored_frames": len(scored_stamps),
    }


@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_a_brute_force_reading_of_the_protocol(seed):
    rng = np.random.default_rng(seed)
    frames = 80
    stamps = 5.0 + np.cumsum(rng.uniform(0.8, 1.2, frames)) / 20.0  # jittered 20 Hz
    truth_stamps = np.sort(rng.uniform(stamps[0] - 0.2, stamps[-1] + 0.2, 120))
    truth_joints = rng.normal(size=(120, 16, 3))
    truth_joints[rng.random((120, 16)) < 0.05] = np.nan
    truth = GroundTruth(truth_stamps, truth_joints)
    nearest = np.abs(truth_stamps[None, :] - stamps[:, None]).argmin(axis=1)
    joints = truth_joints[nearest] + rng.normal(scale=0.08, size=(frames, 16, 3))
    joints[rng.random((frames, 16)) < 0.03] = np.nan
    track = Track(stamps, joints)
    config = EvaluationConfig(grace_s=0.3, lost_m=0.25, recover_s=0.3, pck_m=0.12)
    result = score(track, truth, config)
    expected = brute_force(track, truth, config)
    assert result.klass == expected["klass"]
    assert result.episodes == expected["episodes"]
    assert result.scored_frames == expected["scored_frames"]
    assert result.mpjpe_mm == pytest.approx(expected["mpjpe_mm"], rel=1e-12)
    assert result.pck == pytest.approx(expected["pck"], rel=1e-12)
    assert result.longest_episode_s == pytest.approx(expected["longest_episode_s"], abs=1e-12)

"""The walking direction, known answers: the velocity now of a torso's path (``path_velocity``)
on curves, straight walks and a batch stepped backwards, and the facing a walk leaves behind
when the walker stops (test_tracker_walk has the walk itself)."""

from __future__ import annotations

import numpy as np
from test_tracker_walk import RATE_HZ, walk_away_with_a_face_ray_on_the_back_of_the_head

from voodoo_cli.tracker.tracker import path_velocity


def arc(speed: float, radius: float, span_s: float, rate_hz: float = RATE_HZ) -> np.ndarray:
    """(P, 3) stamp, x, y of a walker on a circle (centre the origin, counter-clockwise) at
    ``speed`` m/s over the last ``span_s`` s, the newest sample at angle 0 and stamp 0."""
    stamps = np.arange(-round(span_s * rate_hz), 1) / rate_hz
    angle = speed / radius * stamps
    return np.stack([stamps, radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def direction_deg(v: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(v[1], v[0])))


def test_the_velocity_now_of_a_walker_on_a_curve_has_no_lag():
    """1 m/s round a 1 m radius (57 degrees a second) over half a second: the true velocity
    at the newest sample is (0, 1). The parabola's derivative there is within 1 degree and 3 %
    of it; the mean over the path (order 1) points where the walker went a quarter second
    ago, 14 degrees behind."""
    path = arc(1.0, 1.0, 0.5)
    now = path_velocity(path, 2)
    mean = path_velocity(path, 1)
    print("now", now, "mean", mean)
    assert abs(direction_deg(now) - 90.0) < 1.0
    assert abs(np.linalg.norm(now) - 1.0) < 0.03
    assert abs(direction_deg(mean) - (90.0 - np.degrees(0.25))) < 1.0


def test_a_straight_walk_gives_its_velocity_in_either_time_direction():
    """A walker at (0.8, -0.6) m/s: both orders give it exactly; the same path with its
    samples newest first (a tracker stepping backwards through the batch, its newest sample
    the oldest in time) gives the same velocity along real time."""
    stamps = np.arange(8) / RATE_HZ
    path = np.stack([stamps, 1.0 + 0.8 * stamps, 2.0 - 0.6 * stamps], axis=1)
    for order in (1, 2):
        assert np.allclose(path_velocity(path, order), [0.8, -0.6], atol=1e-9)
        assert np.allclose(path_velocity(path[::-1], order), [0.8, -0.6], atol=1e-9)
    # too few samples for a parabola: the ends' difference
    assert np.allclose(path_velocity(path[:3], 2), [0.8, -0.6], atol=1e-9)


def test_a_walker_who_stops_keeps_facing_where_they_walked():
    """A second of walking away, then a second standing: the model faces away from the
    sensor (within 30 degrees of +y) in every frame from the walk's being known to the end,
    although the skin on the back of the head would turn a model that never walked round
    (test_tracker_walk's negative control: standing from the start, it faces the sensor)."""
    headings = walk_away_with_a_face_ray_on_the_back_of_the_head(1.0, frames=30, walk_frames=15)
    print("headings", np.round(headings).astype(int).tolist())
    assert all(abs(h - 90.0) < 30.0 for h in headings[10:])

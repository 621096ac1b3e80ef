"""MeasuredFrames: the same frames in order, hints exactly one frame older, errors passed on."""

from __future__ import annotations

import threading

import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.prefetch import MeasuredFrames


def _run(n: int, prefetch: bool):
    """Frames 0..n-1 measured by a recorder; the hint told after frame k is k."""
    seen = []

    def measure(frame, previous, person):
        seen.append((frame, previous, person, threading.current_thread().name))
        return f"m{frame}"

    out = []
    with MeasuredFrames(iter(range(n)), measure, prefetch) as measured:
        for frame, measurements in measured:
            out.append((frame, measurements))
            measured.tell({"p": frame}, frame)
    return out, seen


@pytest.mark.parametrize("prefetch", [False, True])
def test_every_frame_comes_once_in_order_with_its_own_measurements(prefetch):
    out, _ = _run(50, prefetch)
    assert out == [(k, f"m{k}") for k in range(50)]


def test_without_prefetching_a_frame_gets_the_last_frames_hints():
    _, seen = _run(6, prefetch=False)
    assert [s[2] for s in seen] == [None, 0, 1, 2, 3, 4]


def test_prefetched_frames_get_the_hints_of_the_frame_before_the_last_on_every_run():
    for _ in range(20):  # whatever the threads' timing
        _, seen = _run(30, prefetch=True)
        assert [s[2] for s in seen] == [None, None] + list(range(28))
        assert [s[1] for s in seen][2:] == [{"p": k} for k in range(28)]
        assert {s[3] for s in seen} == {"voodoo-prefetch"}


def test_an_error_while_measuring_reaches_the_consumer_at_its_frame():
    def measure(frame, previous, person):
        if frame == 3:
            raise VoodooError("bad frame 3")
        return frame

    got = []
    with pytest.raises(VoodooError, match="bad frame 3"):
        with MeasuredFrames(iter(range(10)), measure, True) as measured:
            for frame, _ in measured:
                got.append(frame)
                measured.tell(None, None)
    assert got == [0, 1, 2]


def test_a_consumer_that_stops_early_stops_the_second_thread():
    read = []

    def frames():
        for k in range(1000):
            read.append(k)
            yield k

    with MeasuredFrames(frames(), lambda f, a, b: f, True) as measured:
        for frame, _ in measured:
            measured.tell(None, None)
            if frame == 4:
                break
    assert not any(t.name == "voodoo-prefetch" for t in threading.enumerate())
    assert len(read) <= 8  # at most two frames ahead of the consumer

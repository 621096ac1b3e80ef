"""MeasuredFrames: the same frames in order, hints exactly one frame older, errors passed on."""

from __future__ import annotations

import os
import threading

import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.prefetch import MeasuredFrames, can_fork, without_images
from voodoo_cli.recording.frames import Frame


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


def _run_in_process(n: int):
    """As _run, with the measuring in a child process: its measurements carry what it saw."""

    def measure(frame, previous, person):
        return (previous, person, os.getpid())

    out = []
    with MeasuredFrames(iter(range(n)), measure, True, in_process=True) as measured:
        for frame, measurements in measured:
            out.append((frame, measurements))
            measured.tell({"p": frame}, frame)
    return out


needs_fork = pytest.mark.skipif(not can_fork(), reason="no fork here")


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


@pytest.mark.parametrize("in_process", [False, pytest.param(True, marks=needs_fork)])
def test_an_error_while_measuring_reaches_the_consumer_at_its_frame(in_process):
    def measure(frame, previous, person):
        if frame == 3:
            raise VoodooError("bad frame 3")
        return frame

    got = []
    with pytest.raises(VoodooError, match="bad frame 3"):
        with MeasuredFrames(iter(range(10)), measure, True, in_process=in_process) as measured:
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


@needs_fork
def test_a_child_process_measures_in_order_with_the_hints_of_the_frame_before_the_last():
    for _ in range(5):  # whatever the processes' timing
        out = _run_in_process(40)
        assert [frame for frame, _ in out] == list(range(40))
        assert [m[1] for _, m in out] == [None, None] + list(range(38))
        assert [m[0] for _, m in out][2:] == [{"p": k} for k in range(38)]
        assert {m[2] for _, m in out} != {os.getpid()}  # measured elsewhere


@needs_fork
def test_a_consumer_that_stops_early_ends_the_child_process():
    import multiprocessing

    with MeasuredFrames(iter(range(10_000)), lambda f, a, b: f, True, in_process=True) as measured:
        for frame, _ in measured:
            measured.tell(None, None)
            if frame == 4:
                break
    assert not multiprocessing.active_children()


@needs_fork
def test_frames_from_the_child_process_come_without_images_where_asked():
    import numpy as np

    from voodoo_cli.recording.frames import CameraModel, DepthImage

    camera = CameraModel("tof", 2, 2, np.eye(3), np.zeros(5), np.eye(3), np.zeros((3, 4)))
    frames = [Frame(k, 0.05 * k, depth=DepthImage(0.05 * k, "tof", np.ones((2, 2), np.float32), camera),
                    stamp_ns=50_000_000 * k) for k in range(3)]
    with MeasuredFrames(iter(frames), lambda f, a, b: f.depth.depth.sum(), True, in_process=True,
                        keep_images=False) as measured:
        out = []
        for frame, m in measured:
            out.append((frame, m))
            measured.tell(None, None)
    assert [(f.index, f.stamp_ns, f.depth, m) for f, m in out] == [(k, 50_000_000 * k, None, 4.0) for k in range(3)]
    assert without_images(frames[0]).depth is None and frames[0].depth is not None


_AFTER_OPENCV_POOL = """
import time
import cv2, numpy as np
from voodoo_cli.prefetch import MeasuredFrames
cv2.setNumThreads(2)
image = np.random.default_rng(0).integers(0, 255, (1200, 1600), dtype=np.uint8)
cv2.GaussianBlur(image, (31, 31), 5)  # the parent's OpenCV thread pool has run ...
time.sleep(1.0)  # ... and its threads sleep on their condition: a forked child touching it hung
def measure(frame, previous, person):
    return float(cv2.GaussianBlur(image, (31, 31), 5).mean())
with MeasuredFrames(iter(range(3)), measure, True, in_process=True) as measured:
    for frame, m in measured:
        measured.tell(None, None)
assert cv2.getNumThreads() == 2  # given back
print("done")
"""


@needs_fork
def test_a_child_process_after_opencvs_thread_pool_ran_does_not_hang():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _AFTER_OPENCV_POOL], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "done"

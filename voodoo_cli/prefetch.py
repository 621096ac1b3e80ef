"""Both cores busy: the next frame is read and measured in a second thread while the tracker
fits this one.

The front-ends take hints from the tracker (the last posture keeps the skin labels on the face
and hands; a well-tracked person bounds the stereo window). Measured a frame ahead, frame k+1
gets the hints of frame k-1, the frame before the last: its measuring starts as soon as frame
k-1's posture is known, so the order of work, and therefore every result, is the same on every
run. Without prefetching (``frontends.prefetch: false``) frame k+1 gets frame k's hints, as
before.

A thread overlaps only what releases the GIL (OpenCV's matcher and colour conversions, numpy on
whole images, the tracker's compiled kernels); most of a frame's front-end work and of the
tracker's step is Python that holds it, so the two threads took turns (measured: the same
frames/s as one thread). With ``in_process`` (``frontends.prefetch_process``) the reading and
measuring run in a forked child process instead: a core of their own. The child sends each
frame (its images left out where the consumer does not need them) with its measurements; the
parent sends the hints back. The order of work, and so every result, is that of the thread.
Where no child process can be forked (a platform without ``fork``, a daemonic worker process),
the thread is used.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import queue
import sys
import threading
from typing import Callable, Iterator

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import Frame
from voodoo_cli.tracker.measurements import Measurements

#: The front-ends' hints: world points of the last posture by name (None: no posture) and the
#: points of a well-tracked person (None: none).
Hints = tuple["dict[str, np.ndarray] | None", "np.ndarray | None"]
Measure = Callable[[Frame, "dict[str, np.ndarray] | None", "np.ndarray | None"], Measurements]


class MeasuredFrames:
    """Iterate (frame, measurements) in order; tell the hints of each frame once it is fitted.

    ``with MeasuredFrames(frames, measure, prefetch) as measured:`` then ``for frame, m in
    measured: ...; measured.tell(previous_points, person_points)``. Leaving the block early
    (an exception, a consumer that stops) stops the second thread; an exception raised while
    reading or measuring reaches the consumer at the frame where it happened.
    """

    def __init__(self, frames: Iterator[Frame], measure: Measure, prefetch: bool = True,
                 in_process: bool = False, keep_images: bool = True):
        self._frames = frames
        self._measure = measure
        self._prefetch = prefetch
        self._in_process = prefetch and in_process and can_fork()
        self._keep_images = keep_images
        self._child: "multiprocessing.process.BaseProcess | None" = None
        self._cv_threads: int | None = None
        self._results = None  # the parent's ends of the pipes from and to the child
        self._hints_out = None
        self._hints: Hints = (None, None)  # of the last frame told
        self._told: list[Hints] = []  # the hints of every frame told, older ones dropped (None)
        self._ready: queue.Queue = queue.Queue()  # (frame, measurements) or an exception, or None
        self._hinted = threading.Condition()
        self._stop = False
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "MeasuredFrames":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the second thread (it finishes the frame it is measuring) or the child process."""
        if self._child is not None:
            self._results.close()  # the child's next send or receive fails: it ends
            self._hints_out.close()
            self._child.join(timeout=5.0)
            if self._child.is_alive():
                self._child.terminate()
                self._child.join()
            self._child = None
            _opencv_threads(self._cv_threads)
        with self._hinted:
            self._stop = True
            self._hinted.notify_all()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def tell(self, previous_points, person_points) -> None:
        """The hints of the frame just fitted, for the frames still to be measured."""
        if self._child is not None:
            try:
                self._hints_out.send((previous_points, person_points))
            except (BrokenPipeError, ConnectionResetError):
                pass  # the child has measured every frame and ended: no frame needs them
            return
        with self._hinted:
            self._hints = (previous_points, person_points)
            self._told.append(self._hints)
            if len(self._told) > 3:
                self._told[-4] = None  # no frame will ask for it any more
            self._hinted.notify_all()

    def __iter__(self) -> Iterator[tuple[Frame, Measurements]]:
        if not self._prefetch:
            for frame in self._frames:
                yield frame, self._measure(frame, *self._hints)
            return
        if self._in_process:
            yield from self._from_child()
            return
        self._thread = threading.Thread(target=self._work, name="voodoo-prefetch", daemon=True)
        self._thread.start()
        while True:
            item = self._ready.get()
            if item is None:
                return
            if isinstance(item, BaseException):
                raise item
            yield item

    def _work(self) -> None:
        """Frame k (from 0) is measured once the hints of frame k - 2 are told."""
        try:
            for k, frame in enumerate(self._frames):
                with self._hinted:
                    while not self._stop and len(self._told) < k - 1:
                        self._hinted.wait()
                    if self._stop:
                        return
                    hints = self._told[k - 2] if k >= 2 else (None, None)
                self._ready.put((frame, self._measure(frame, *hints)))
        except BaseException as error:  # noqa: BLE001 - handed to the consumer, raised there
            self._ready.put(error)
            return
        self._ready.put(None)

    def _from_child(self) -> Iterator[tuple[Frame, Measurements]]:
        context = multiprocessing.get_context("fork")
        # one-way pipes: a frame's measurements (megabytes of points) pass in a few writes
        # through a pipe widened to the system's limit, not in 64 KiB steps of a socket
        self._results, results_in = context.Pipe(duplex=False)
        hints_in, self._hints_out = context.Pipe(duplex=False)
        _widen(results_in)
        parent_ends = (self._results, self._hints_out)
        # OpenCV's thread pool does not survive a fork: a child that touches it (even to set
        # its size) waits for pool threads that do not exist. One OpenCV thread from here on,
        # set in the parent, where the pool is whole; given back when the child is done.
        self._cv_threads = _opencv_threads(1)
        self._child = context.Process(target=_child_work, name="voodoo-frontends", daemon=True,
                                      args=(hints_in, results_in, parent_ends, self._frames, self._measure,
                                            self._keep_images))
        self._child.start()
        results_in.close()
        hints_in.close()
        while True:
            try:
                item = self._results.recv()
            except EOFError:
                self._child.join(timeout=5.0)
                raise VoodooError(f"the front-end process ended unexpectedly (exit code "
                                  f"{self._child.exitcode})") from None
            if item is None:
                return
            if isinstance(item, BaseException):
                raise item
            yield item


def _opencv_threads(count: int | None) -> int | None:
    """Set OpenCV's thread count where OpenCV is loaded (None: leave it); the count before."""
    cv2 = sys.modules.get("cv2")
    if cv2 is None or count is None:
        return None
    before = cv2.getNumThreads()
    cv2.setNumThreads(count)
    return before


def _widen(connection) -> None:
    """Make the pipe under ``connection`` as large as the system allows (Linux)."""
    try:
        import fcntl

        with open("/proc/sys/fs/pipe-max-size") as limit:
            size = int(limit.read())
        fcntl.fcntl(connection.fileno(), fcntl.F_SETPIPE_SZ, min(size, 1 << 24))
    except (ImportError, AttributeError, OSError, ValueError):
        pass  # the default size: slower, not wrong


def can_fork() -> bool:
    """Whether a child process can be forked here: Linux (fork is the safe default there) and
    not a daemonic process (which may have no children)."""
    return (sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon)


def without_images(frame: Frame) -> Frame:
    """The frame without its images and external messages (what tracking needs of it after
    the front-ends: index, stamps, camera poses, ground truth)."""
    return dataclasses.replace(frame, depth=None, left=None, right=None, external=[])


def _child_work(hints_in, results_out, parent_ends, frames: Iterator[Frame], measure: Measure,
                keep_images: bool) -> None:
    """The child process: frame k is measured once the hints of frame k - 2 have come."""
    for end in parent_ends:  # the parent's ends, copied by the fork: closed, so that EOF comes
        end.close()
    told: list[Hints] = []
    try:
        for k, frame in enumerate(frames):
            while len(told) < k - 1:
                told.append(hints_in.recv())
                if len(told) > 3:
                    told[-4] = None
            hints = told[k - 2] if k >= 2 else (None, None)
            measurements = measure(frame, *hints)
            results_out.send((frame if keep_images else without_images(frame), measurements))
        results_out.send(None)
    except (EOFError, BrokenPipeError, OSError):
        return  # the parent closed the pipes: it stopped early
    except BaseException as error:  # noqa: BLE001 - handed to the parent, raised there
        try:
            results_out.send(error)
        except Exception:  # noqa: BLE001 - an error that does not pickle: its message
            results_out.send(VoodooError(f"{type(error).__name__}: {error}"))

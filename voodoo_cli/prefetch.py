"""Both cores busy: the next frame is read and measured in a second thread while the tracker
fits this one.

The front-ends take hints from the tracker (the last posture keeps the skin labels on the face
and hands; a well-tracked person bounds the stereo window). Measured a frame ahead, frame k+1
gets the hints of frame k-1, the frame before the last: its measuring starts as soon as frame
k-1's posture is known, so the order of work, and therefore every result, is the same on every
run. Without prefetching (``frontends.prefetch: false``) frame k+1 gets frame k's hints, as
before.

The second thread pays off because the heavy calls release the GIL: OpenCV's matcher and
colour conversions, numpy on whole images, the tracker's compiled kernels (``nogil``).
"""

from __future__ import annotations

import queue
import threading
from typing import Callable, Iterator

import numpy as np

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

    def __init__(self, frames: Iterator[Frame], measure: Measure, prefetch: bool = True):
        self._frames = frames
        self._measure = measure
        self._prefetch = prefetch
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
        """Stop the second thread (it finishes the frame it is measuring)."""
        with self._hinted:
            self._stop = True
            self._hinted.notify_all()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def tell(self, previous_points, person_points) -> None:
        """The hints of the frame just fitted, for the frames still to be measured."""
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

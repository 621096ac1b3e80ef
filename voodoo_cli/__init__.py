"""voodoo: 3D human body tracking on recorded robot sensor sessions.

A re-implementation of the VooDoo tracker (Knoop, Vacek, Dillmann, ICRA 2006). The data flow is
the architecture: recording -> frames -> measurements -> tracker step -> posture -> writers.
"""

import os as _os

__version__ = "0.1.0"


def _tune_runtime() -> None:
    """Settings of the process that the per-frame work needs, applied before numpy loads.

    The loop's matrix products are small ((3L x 3) @ (3 x N)); a multi-threaded BLAS starts a
    thread per core for them, and on a busy machine (several workers of ``voodoo evaluate``) their
    spin-waits cost three times the work itself (measured: 17 s against 5 s of CPU for 60
    frames). A user's own setting of these variables wins.

    glibc returns each numpy temporary above 128 KiB to the kernel and faults it in again on the
    next frame; keeping them in the heap saves about a tenth of the CPU time of a frame.
    """
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        _os.environ.setdefault(name, "1")
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 1 << 30)  # M_MMAP_THRESHOLD: large blocks from the heap, not mmap
        libc.mallopt(-1, 1 << 26)  # M_TRIM_THRESHOLD: keep up to 64 MiB of freed heap
    except (OSError, AttributeError):  # not glibc: nothing to tune
        pass


def release_free_heap() -> None:
    """Give the pages of freed heap memory back to the kernel (glibc's ``malloc_trim``).

    With large blocks kept in the heap (above), the holes that a frame's temporaries of
    changing sizes leave between live blocks, and the freed memory each thread's arena keeps
    up to the trim threshold, add up over a long session. Called now and then
    (``pipeline.track_session``), it keeps the resident memory from creeping up with the
    session's length, for the cost of faulting those pages in once more.
    """
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to give back this way
        pass


_tune_runtime()

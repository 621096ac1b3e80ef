"""Independent tasks (one per session) run on this machine or on a Dask cluster.

``voodoo evaluate`` and ``voodoo synth`` hand a function and its tasks to :func:`run_tasks`; the
result is the same list, in task order, wherever the tasks ran:

- ``scheduler=None``: on this machine, in the calling process for one worker, else in a pool of
  spawned processes. The pool is lighter than a ``distributed.LocalCluster`` of the same size
  (``scripts/bench_cluster.py``, two workers that import the tracker: ready in 3.0-3.4 s
  against 4.1-5.6 s and stopped 0.7 s against 1.5-2.6 s later, 80-115 MiB less memory, at load
  2.5-3.1 on two cores), and tasks here are whole sessions, so nothing else of a cluster pays
  off on one machine.
- ``scheduler="tcp://host:8786"``: on the workers of a running ``dask scheduler``. The
  scheduler and every worker must run the same voodoo (:func:`voodoo_identity`); one that does
  not is refused before any task is submitted, and a worker that joins later refuses its tasks.

Faults. A task whose function raises is tried once more (Dask ``retries=1``; locally it is not,
since a local exception would only repeat). A task whose worker dies under it (killed, out of
memory) is rescheduled by the Dask scheduler on another worker until ``allowed-failures`` workers
have died under it (scheduler setting ``distributed.scheduler.allowed-failures``, default 3;
voodoo's README starts the scheduler with 1: one retry). Locally, a dead process breaks the
pool; the tasks it left unfinished get one more pool. Either way a task that never finishes
becomes ``failed(task, one_line_message)`` (a failed row of the evaluation), or a
:class:`VoodooError` where ``failed`` is None. On KeyboardInterrupt tasks not yet started are
cancelled; the writers of the tasks are atomic, so only complete outputs remain.
"""

from __future__ import annotations

import functools
import hashlib
import json
import multiprocessing
import os
import signal
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable, Sequence, TypeVar

from voodoo_cli import __version__
from voodoo_cli.atomic import write_text_atomically
from voodoo_cli.errors import VoodooError

T = TypeVar("T")
C = TypeVar("C")
R = TypeVar("R")

#: Seconds to reach the scheduler, and to wait for its first worker.
CONNECT_TIMEOUT_S = 10.0
WORKERS_TIMEOUT_S = 60.0
#: Extra tries of a task whose function raised (Dask ``retries``).
RETRIES = 1
#: Extra pools for the tasks a dead local worker process left unfinished.
LOCAL_RESTARTS = 1


@functools.cache
def voodoo_identity() -> str:
    """``<version>+<hash>``: the version and 12 hex digits of a SHA-256 over the installed
    package's Python sources, so that two checkouts of one version with other code differ."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return f"{__version__}+{digest.hexdigest()[:12]}"


class WorkerMismatch(VoodooError):
    """A worker runs another voodoo than the client."""


def one_line(error: BaseException) -> str:
    """The first line of an exception's message (its type's name where it has none)."""
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def run_tasks(
    function: Callable[[T, C], R],
    tasks: Sequence[T],
    names: Sequence[str],
    common: C = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    on_done: Callable[[int, R], None] | None = None,
    failed: Callable[[T, str], R] | None = None,
) -> list[R]:
    """``[function(task, common) for task in tasks]``, run in parallel here or on the cluster at
    ``scheduler``; ``on_done(index, result)`` as each task finishes (in finishing order).

    ``function``, the tasks and ``common`` must pickle (a module-level function, dataclasses).
    ``common`` is what every task needs (the settings): a cluster sends it to each worker once,
    not with each of 10,000 tasks. ``names`` are short unique names of the tasks
    (``3d/wave_s00``), for Dask's keys and for messages.
    ``workers`` caps the local processes (default: one per core); a cluster uses all its workers.
    """
    if len(names) != len(tasks):
        raise ValueError("one name per task")
    if not tasks:
        return []
    if scheduler:
        return _on_cluster(function, tasks, names, common, scheduler, on_done, failed)
    return _on_this_machine(function, tasks, names, common, workers, on_done, failed)


def _failure(task, name: str, message: str, failed):
    if failed is None:
        raise VoodooError(f"{name}: {message}")
    return failed(task, message)


def _one_thread() -> None:
    """One OpenCV thread per worker: one worker per core already uses every core."""
    import cv2

    cv2.setNumThreads(1)


_interrupted = False  #: a local pool worker was told to stop (Ctrl-C)


def _on_interrupt(signum, frame) -> None:
    """The first Ctrl-C stops a pool worker's task (its writers discard their temporaries while
    the exception unwinds) and every task after it; later ones are ignored so that the clean-up
    is not cut short."""
    global _interrupted
    if not _interrupted:
        _interrupted = True
        raise KeyboardInterrupt


def _pool_worker_start() -> None:
    _one_thread()
    signal.signal(signal.SIGINT, _on_interrupt)


def _in_pool(function, task, common):
    """``function(task, common)`` in a pool worker, unless a Ctrl-C has stopped it: then the tasks queued
    in it end at once instead of running to their end while the pool shuts down."""
    if _interrupted:
        raise KeyboardInterrupt
    return function(task, common)


def _on_this_machine(function, tasks, names, common, workers, on_done, failed) -> list:
    workers = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
    results: dict[int, object] = {}

    def finish(i: int, result) -> None:
        results[i] = result
        if on_done:
            on_done(i, result)

    if workers == 1:
        for i, task in enumerate(tasks):
            try:
                result = function(task, common)
            except Exception as error:
                if failed is None:
                    raise
                result = failed(task, one_line(error))
            finish(i, result)
        return [results[i] for i in range(len(tasks))]

    # spawn: threads of the parent (Open3D, ray casting) must not be forked into the workers.
    context = multiprocessing.get_context("spawn")
    pending = list(range(len(tasks)))
    for attempt in range(1 + LOCAL_RESTARTS):
        pool = ProcessPoolExecutor(min(workers, len(pending)), mp_context=context,
                                   initializer=_pool_worker_start)
        try:
            futures = {pool.submit(_in_pool, function, tasks[i], common): i for i in pending}
            broken = False
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    i = futures.pop(future)
                    error = future.exception()
                    if isinstance(error, BrokenProcessPool):
                        broken = True
                    elif isinstance(error, KeyboardInterrupt):  # a worker was told to stop
                        raise error
                    elif error is None:
                        finish(i, future.result())
                    elif failed is None:
                        raise error
                    else:
                        finish(i, failed(tasks[i], one_line(error)))
        except BaseException as error:
            if isinstance(error, KeyboardInterrupt):  # also where only this process was told
                for child in multiprocessing.active_children():
                    os.kill(child.pid, signal.SIGINT)
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        pending = [i for i in pending if i not in results]
        if not broken:
            break
    for i in pending:  # still unfinished after the last pool broke
        finish(i, _failure(tasks[i], names[i], "a worker process died while running it "
                                                "(killed, or out of memory?)", failed))
    return [results[i] for i in range(len(tasks))]


def _run_checked(function, task, common, expected: str):
    """``function(task, common)`` on a Dask worker, if that worker runs the client's voodoo."""
    mine = voodoo_identity()
    if mine != expected:
        raise WorkerMismatch(f"a worker runs voodoo {mine}, this is voodoo {expected}: "
                             "install the same voodoo on every worker")
    _one_thread()
    return function(task, common)


def connect(scheduler: str):
    """A ``distributed.Client`` of the scheduler at ``scheduler`` with at least one worker, all
    of them running this voodoo; one-line errors where that is not so."""
    from distributed import Client

    _probe(scheduler)
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise VoodooError(f"cannot reach the Dask scheduler at {scheduler}: {one_line(error)}") from None
    try:
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except TimeoutError:
            raise VoodooError(f"no worker joined the Dask scheduler at {scheduler} within "
                              f"{WORKERS_TIMEOUT_S:g} s: start some with `dask worker {scheduler}`") from None
        check_workers(client)
    except BaseException:
        client.close()
        raise
    return client


def _probe(scheduler: str) -> None:
    """A quick one-line error where nothing listens at a ``tcp://`` scheduler address (a Client
    that fails to connect would linger for twice its timeout when it is collected)."""
    import socket

    scheme, _, rest = scheduler.rpartition("://")
    if scheme not in ("", "tcp", "tls", "ws", "wss", "ucx"):
        raise VoodooError(f"not a Dask scheduler address: {scheduler} (give tcp://HOST:8786)")
    if scheme not in ("", "tcp"):
        return
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        host, port = rest, "8786"
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as error:
        raise VoodooError(f"cannot reach the Dask scheduler at {scheduler}: "
                          f"{error.strerror or one_line(error)}") from None


def check_workers(client) -> None:
    """Refuse (WorkerMismatch) when the scheduler or a worker of ``client`` runs another
    voodoo, or none."""
    mine = voodoo_identity()
    theirs = {f"worker {address}": identity
              for address, identity in client.run(voodoo_identity, on_error="return").items()}
    try:  # the scheduler unpickles the tasks: it too needs this voodoo
        theirs[f"the scheduler {client.scheduler.address}"] = client.run_on_scheduler(voodoo_identity)
    except Exception as error:
        theirs[f"the scheduler {client.scheduler.address}"] = error
    for address, identity in sorted(theirs.items()):
        if isinstance(identity, BaseException):
            raise WorkerMismatch(f"{address} cannot run voodoo ({one_line(identity)}): "
                                 f"install voodoo {mine} on the scheduler and every worker")
        if identity != mine:
            raise WorkerMismatch(f"{address} runs voodoo {identity}, this is voodoo {mine}: "
                                 "install the same voodoo on the scheduler and every worker")


def _same(value):
    return value


def _on_cluster(function, tasks, names, common, scheduler, on_done, failed) -> list:
    from distributed import KilledWorker, as_completed

    client = connect(scheduler)
    run = uuid.uuid4().hex[:8]  # keys stay unique when several runs share the scheduler
    expected = voodoo_identity()
    submitted = []
    try:
        # a task of its own rather than scattered data: the scheduler computes it again should
        # every worker that held it die
        shared = client.submit(_same, common, key=f"voodoo-common-{run}", pure=False)
        submitted.append(shared)
        futures = [client.submit(_run_checked, function, task, shared, expected, key=f"voodoo-{name}-{run}",
                                 retries=RETRIES, pure=False) for task, name in zip(tasks, names)]
        submitted += futures
        index = {future.key: i for i, future in enumerate(futures)}
        results: dict[int, object] = {}
        for future in as_completed(futures, loop=client.loop):  # not the default client's
            i = index[future.key]
            if future.status == "finished":
                result = future.result()
            else:
                error = future.exception() if future.status == "error" else None
                if isinstance(error, WorkerMismatch):
                    raise WorkerMismatch(one_line(error))
                if isinstance(error, KilledWorker):
                    message = (f"its worker died on each of {error.allowed_failures + 1} tries "
                               "(killed, or out of memory?)")
                elif error is not None and failed is None:
                    raise error
                else:
                    message = one_line(error) if error is not None else "cancelled on the cluster"
                result = _failure(tasks[i], names[i], message, failed)
            future.release()  # the result is here now; free it on the cluster
            results[i] = result
            if on_done:
                on_done(i, result)
        return [results[i] for i in range(len(tasks))]
    except BaseException:
        client.cancel(submitted)
        raise
    finally:
        client.close()


def _flat(tree, prefix: str = "") -> dict[str, object]:
    if not isinstance(tree, dict):
        return {prefix: tree}
    flat: dict[str, object] = {}
    for key, value in tree.items():
        flat.update(_flat(value, f"{prefix}.{key}" if prefix else str(key)))
    return flat


def resume_record(path: Path, settings: dict, *, fresh: bool) -> bool:
    """Whether the outputs beside ``path`` may be reused: they may where ``path`` records this
    voodoo and these ``settings`` (a JSON-able tree). A record of another voodoo or other
    settings is a one-line error naming what differs (unless ``fresh``). With ``fresh`` or
    without a record nothing may be reused, and the record is (re)written for the next run.
    """
    path = Path(path)
    record = json.loads(json.dumps({"voodoo": voodoo_identity(), "settings": settings}, default=str))
    if not fresh and path.is_file():
        try:
            before = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise VoodooError(f"cannot read {path} ({one_line(error)}): start over with --fresh") from None
        if before == record:
            return True
        old, new = _flat(before), _flat(record)
        key = next(k for k in sorted(old.keys() | new.keys()) if old.get(k) != new.get(k))
        raise VoodooError(f"{path.parent} was made with {key} = {old.get(key)}, not {new.get(key)}: "
                          "run with the same voodoo and settings to resume, or start over with --fresh")
    write_text_atomically(path, json.dumps(record, indent=1, sort_keys=True) + "\n", make_folder=True)
    return False

"""Where `voodoo evaluate` runs: a process pool against a Dask cluster, and the wall time of one
evaluation with 1 and 2 local workers and through a Dask scheduler with 2 workers.

    python scripts/bench_cluster.py SEQUENCES/ [--inputs 3d,tof] [--scheduler tcp://HOST:8786]

First the overhead of the two ways to run tasks on this machine: a spawned ProcessPoolExecutor
(voodoo's local path) and a LocalCluster (scheduler here, two nannies and workers), each started,
given one task per worker that imports the tracker, and stopped; with the memory of the whole
process tree. Then the same evaluation of SEQUENCES three times, each into a new folder (nothing
resumed): 1 local worker, 2 local workers, the scheduler at ``--scheduler`` (default: a
LocalCluster of 2 single-threaded workers started here). The machine may be shared: every row
prints the load average at its end.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import psutil

from voodoo_cli.config import Config
from voodoo_cli.evaluation.runner import evaluate_folder


def _warm(_) -> int:
    import voodoo_cli.evaluation.runner  # noqa: F401 - what a task imports first
    import voodoo_cli.pipeline  # noqa: F401

    return os.getpid()


def _tree_mib() -> float:
    me = psutil.Process()
    return sum(p.memory_info().rss for p in [me, *me.children(recursive=True)]) / 2**20


def _load() -> str:
    return "load %.1f %.1f %.1f" % os.getloadavg()


def overhead() -> None:
    start = time.perf_counter()
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_warm, range(2)))
        ready, memory = time.perf_counter() - start, _tree_mib()
    print(f"process pool of 2   ready {ready:5.2f} s  stopped {time.perf_counter() - start:5.2f} s  "
          f"tree {memory:5.0f} MiB  {_load()}")

    from distributed import Client, LocalCluster

    start = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        client.gather(client.map(_warm, range(2), pure=False))
        ready, memory = time.perf_counter() - start, _tree_mib()
    print(f"LocalCluster of 2   ready {ready:5.2f} s  stopped {time.perf_counter() - start:5.2f} s  "
          f"tree {memory:5.0f} MiB  {_load()}")


def evaluation(sequences: Path, inputs: list[str], label: str, **where) -> None:
    with tempfile.TemporaryDirectory(prefix="bench_cluster_") as out:
        start = time.perf_counter()
        scores = evaluate_folder(sequences, Config(), inputs, Path(out), **where)
        wall = time.perf_counter() - start
    failed = sum(s.klass is None for s in scores)
    print(f"{label:<26} {len(scores)} runs ({failed} failed)  wall {wall:6.1f} s  {_load()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sequences", type=Path)
    parser.add_argument("--inputs", default="3d,tof")
    parser.add_argument("--scheduler", default=None, help="a running dask scheduler (default: a LocalCluster of 2)")
    args = parser.parse_args()
    inputs = [i for i in args.inputs.split(",") if i]
    overhead()
    evaluation(args.sequences, inputs, "1 local worker", workers=1)
    evaluation(args.sequences, inputs, "2 local workers (pool)", workers=2)
    if args.scheduler:
        evaluation(args.sequences, inputs, f"Dask at {args.scheduler}", scheduler=args.scheduler)
        return
    import dask
    from distributed import LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.scheduler.worker-saturation": 1.0}):
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
            evaluation(args.sequences, inputs, "Dask LocalCluster of 2", scheduler=cluster.scheduler_address)


if __name__ == "__main__":
    main()

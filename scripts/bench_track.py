"""End-to-end speed of ``voodoo track``: frames/s per input selection, start-up apart.

Run: ``.venv/bin/python scripts/bench_track.py [SESSION ...] [--inputs fused,tof] [--repeat 2]``
(default session: recordings/demo.mcap). Each session is tracked by
``pipeline.track_session``, as ``voodoo track`` does it (the front-ends in their own process
or thread, the tracker, the writers), ``--repeat`` times per input selection, alternating, and
the best run is printed:

- ``frames/s``: frames over the wall time of the frames alone (the session's set-up, the
  background pre-pass over its depth frames, excluded); ``with set-up``: over the whole call;
- ``cpu ms/frame``: CPU time per frame (set-up excluded) of this process (``main``: the
  tracker, the writers; with the front-ends in a thread, those too) and of its children
  (``child``: the front-end process, where there is one);
- ``2-core bound``: the frames/s that two free cores would give, the busier process's CPU time
  per frame (``1000 / max(main, child)``): on a shared machine the wall time says more about
  the other jobs than about voodoo (Linux's autogroup scheduling gives all processes of one
  session one share of the CPUs, so a second process gains nothing while the machine is full).

Start-up is measured apart, in fresh interpreters (``--startup`` runs, median): the imports of
the ``track`` command's modules, and the loading (or compiling) of the numba kernels.

To compare two checkouts, run this script of either with ``PYTHONPATH`` set to each checkout in
turn (it uses only ``track_session``'s long-standing interface), in the same minutes: the machine
is shared and its speed drifts.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_STARTUP = """
import time
t0 = time.perf_counter()
import voodoo_cli.cli, voodoo_cli.pipeline, voodoo_cli.frontends.inputs, voodoo_cli.progress
t1 = time.perf_counter()
from voodoo_cli.tracker import kernels
kernels.warm_up()
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def startup(runs: int) -> tuple[float, float]:
    """Median seconds of the imports and of the kernels' loading, each in a fresh interpreter."""
    imports, kernel = [], []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True, text=True,
                             check=True, env=os.environ.copy()).stdout.split()
        imports.append(float(out[0]))
        kernel.append(float(out[1]))
    return statistics.median(imports), statistics.median(kernel)


def _cpu() -> tuple[float, float]:
    """CPU seconds of this process and of its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sessions", type=Path, nargs="*", default=[Path("recordings/demo.mcap")])
    parser.add_argument("--inputs", default="fused,tof")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--startup", type=int, default=3, help="fresh interpreters for the start-up")
    parser.add_argument("--config", type=Path, default=None)
    args = parser.parse_args()

    imports_s, kernels_s = startup(args.startup) if args.startup > 0 else (float("nan"),) * 2
    print(f"start-up (median of {args.startup} fresh interpreters): imports {imports_s:.2f} s, "
          f"kernels loaded {kernels_s:.2f} s")

    from voodoo_cli import pipeline
    from voodoo_cli.config import load_config
    from voodoo_cli.frontends.inputs import parse_inputs
    from voodoo_cli.recording.session import Session
    from voodoo_cli.tracker import kernels

    kernels.warm_up()
    config = load_config(args.config)
    setup_s: list[float] = []
    setup_cpu: list[float] = []
    real = pipeline.session_background

    def timed_background(*a, **k):  # the set-up, told apart from the frames
        start, cpu = time.perf_counter(), time.process_time()
        try:
            return real(*a, **k)
        finally:
            setup_s.append(time.perf_counter() - start)
            setup_cpu.append(time.process_time() - cpu)
    pipeline.session_background = timed_background

    selections = [parse_inputs(name) for name in args.inputs.split(",")]
    print(f"{'session':24s} {'inputs':7s} {'frames':>6s} {'frames/s':>9s} {'with set-up':>12s} "
          f"{'set-up s':>9s} {'cpu ms/frame main':>18s} {'child':>6s} {'2-core bound':>13s}")
    for path in args.sessions:
        best: dict[str, tuple] = {}
        for _ in range(args.repeat):
            for inputs in selections:
                session = Session.open(path, config.recording)
                setup_s.clear()
                setup_cpu.clear()
                with tempfile.TemporaryDirectory() as out:
                    main0, child0 = _cpu()
                    summary = pipeline.track_session(path, config, Path(out), inputs, session=session)
                    main1, child1 = _cpu()
                setup = sum(setup_s)
                frames_s = summary.frames / (summary.wall_s - setup)
                main_ms, child_ms = (1e3 * (main1 - main0 - sum(setup_cpu)) / summary.frames,
                                     1e3 * (child1 - child0) / summary.frames)
                row = (frames_s, summary.frames_per_second, setup, main_ms, child_ms, summary.frames)
                if inputs.name not in best or row[0] > best[inputs.name][0]:
                    best[inputs.name] = row
        for name, (frames_s, whole, setup, main_ms, child_ms, frames) in best.items():
            print(f"{path.name[:24]:24s} {name:7s} {frames:6d} {frames_s:9.1f} {whole:12.1f} {setup:9.2f} "
                  f"{main_ms:18.1f} {child_ms:6.1f} {1e3 / max(main_ms, child_ms):13.1f}")


if __name__ == "__main__":
    main()

"""Does ``voodoo evaluate`` get faster with workers? Frames/s of whole runs, 1 and 2 workers.

Run: ``.venv/bin/python scripts/bench_evaluate.py SEQUENCES/ [--inputs fused] [--workers 1,2]
[--repeat 1]``. Each run is ``voodoo evaluate SEQUENCES -i INPUTS --workers N --fresh
--no-progress`` in a fresh process with its own temporary output folder, the worker counts
alternating ``--repeat`` times; its frames are those of the tracks it wrote (the frames of
every ``tracks.csv``), over the wall time of the whole process (start-up, tracking, scoring,
reports). CPU seconds are the process's and its workers' (``os.wait4``). Printed: per run the
frames/s and CPU seconds, and the best frames/s of each worker count against one worker's.

On a shared machine the wall time says as much about the other jobs as about voodoo; the CPU
seconds show whether a second worker only adds overhead (they should stay about the same).
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

from voodoo_process import run_voodoo


def frames_written(out: Path) -> int:
    """Frames of every tracks.csv under ``out``."""
    total = 0
    for path in out.rglob("tracks.csv"):
        with open(path, newline="") as stream:
            total += len({row["frame"] for row in csv.DictReader(stream)})
    return total


def evaluated(sequences: Path, inputs: str, workers: int,
              config: Path | None) -> tuple[int, float, float]:
    """(frames, wall seconds, CPU seconds) of one ``voodoo evaluate`` process."""
    with tempfile.TemporaryDirectory() as out:
        args = ["evaluate", str(sequences), "-i", inputs, "-o", out, "--workers", str(workers),
                "--fresh", "--no-progress"]
        if config is not None:
            args += ["-c", str(config)]
        run = run_voodoo(args)
        if run.exit_code != 0:
            raise SystemExit(f"voodoo evaluate failed:\n{run.output}")
        return frames_written(Path(out)), run.wall_s, run.usage.ru_utime + run.usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sequences", type=Path)
    parser.add_argument("--inputs", default="fused")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--config", "-c", type=Path, default=None)
    args = parser.parse_args()
    counts = [int(n) for n in args.workers.split(",")]
    best: dict[int, float] = {}
    for _ in range(args.repeat):
        for workers in counts:
            frames, wall, cpu = evaluated(args.sequences, args.inputs, workers, args.config)
            rate = frames / wall
            best[workers] = max(best.get(workers, 0.0), rate)
            print(f"{workers} worker(s): {frames} frames in {wall:.1f} s wall, {rate:.2f} frames/s; "
                  f"{cpu:.1f} CPU s ({1e3 * cpu / max(frames, 1):.1f} ms a frame)", flush=True)
    base = best[counts[0]]
    for workers in counts:
        print(f"best, {workers} worker(s): {best[workers]:.2f} frames/s "
              f"({best[workers] / base:.2f}x {counts[0]} worker(s))")


if __name__ == "__main__":
    main()

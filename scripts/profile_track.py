"""Where each millisecond of a ``voodoo track`` frame goes: read, front-ends per source, tracker
per stage, writer; and the start-up (imports, the kernels' loading or compilation) apart.

Run: ``.venv/bin/python scripts/profile_track.py SESSION [--inputs fused] [--frames N]``. The
frames run one after another in this thread (no prefetching), as ``pipeline.track_session``
does them, each stage timed around its call: wall-clock milliseconds per frame (mean) and
CPU milliseconds of the whole process in the same stage (OpenCV may use more than one thread;
on a shared machine CPU time is the steadier figure). The tracker's stages come from
``Tracker.last_seconds`` (CPU time); its ``other`` is gathering the measurements, the
prediction and the Posture.
"""

from __future__ import annotations

import argparse
import time

_T0 = time.perf_counter()
import tempfile  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from voodoo_cli.config import load_config  # noqa: E402
from voodoo_cli.frontends import inputs as frontend_inputs  # noqa: E402
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs  # noqa: E402
from voodoo_cli.recording.session import Session  # noqa: E402
from voodoo_cli.tracker import kernels  # noqa: E402
from voodoo_cli.tracker.model import limb_shapes  # noqa: E402
from voodoo_cli.tracker.tracker import Tracker  # noqa: E402
from voodoo_cli.tracks.writer import TrackWriter  # noqa: E402

IMPORT_S = time.perf_counter() - _T0


class Stages:
    """Wall and CPU seconds summed per stage name."""

    def __init__(self):
        self.wall: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)

    def timed(self, name: str, function):
        def wrapper(*args, **kwargs):
            w, c = time.perf_counter(), time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                self.wall[name] += time.perf_counter() - w
                self.cpu[name] += time.process_time() - c
        return wrapper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("session", type=Path)
    parser.add_argument("--inputs", default="fused")
    parser.add_argument("--frames", type=int, default=None, help="at most this many frames")
    parser.add_argument("--config", type=Path, default=None)
    args = parser.parse_args()

    config = load_config(args.config)
    inputs = parse_inputs(args.inputs)
    compiled = config.tracker.kernels == "numba"
    warm_s = kernels.warm_up() if compiled else 0.0
    stages = Stages()
    # the front-ends' sources, timed where FrontEnds.measure calls them
    for name, attribute in (("tof", "tof_points"), ("stereo", "stereo_view")):
        setattr(frontend_inputs, attribute, stages.timed(f"front-end {name}",
                                                         getattr(frontend_inputs, attribute)))
    FrontEnds._measure_skin = stages.timed("front-end skin", FrontEnds._measure_skin)
    FrontEnds._measure_external = stages.timed("front-end external", FrontEnds._measure_external)

    session = Session.open(args.session, config.recording)
    frontends = FrontEnds(config.frontends, inputs)
    tracker = Tracker(config)
    tracker_stages: dict[str, float] = defaultdict(float)
    frames = 0
    previous = person = None
    read = stages.timed("read", next)
    measure = stages.timed("front-ends (all)", frontends.measure)
    step = stages.timed("tracker (all)", tracker.step)
    with tempfile.TemporaryDirectory() as out:
        with TrackWriter(Path(out), max_lines=config.tracks.max_lines,
                         mesh_segments=config.tracks.mesh_segments) as writer:
            write = stages.timed("writer", writer.write)
            model = None
            stream = session.frames()
            start = time.perf_counter()
            while args.frames is None or frames < args.frames:
                try:
                    frame = read(stream)
                except StopIteration:
                    break
                measurements = measure(frame, previous, person)
                posture = step(measurements)
                for name, seconds in tracker.last_seconds.items():
                    tracker_stages[name] += seconds
                tracker.last_seconds = {}
                write(posture, None if tracker.model is model else limb_shapes(tracker.model))
                model = tracker.model
                failed = not posture.initialised or any(f.lost for f in posture.fits.values())
                previous = posture.points or None
                person = None if failed else np.array(list(posture.points.values()))
                frames += 1
            loop_s = time.perf_counter() - start
    if not frames:
        raise SystemExit("no frames")
    ms = 1e3 / frames
    print(f"{args.session.name}: {frames} frames, inputs {inputs.name}, "
          f"kernels {config.tracker.kernels}")
    print(f"start-up: imports {IMPORT_S:.2f} s, kernels loaded/compiled {warm_s:.2f} s")
    print(f"frames: {frames / loop_s:.1f} frames/s in one thread ({loop_s * ms:.2f} ms a frame)")
    print(f"\n  {'stage':28s} {'wall ms':>8s} {'cpu ms':>8s}   (per frame, mean)")
    order = ["read", "front-ends (all)", "front-end tof", "front-end stereo", "front-end skin",
             "front-end external", "tracker (all)", "writer"]
    for name in order:
        if name in stages.wall:
            indent = "    " if name.startswith("front-end ") else "  "
            print(f"{indent}{name:{30 - len(indent)}s} {stages.wall[name] * ms:8.2f} "
                  f"{stages.cpu[name] * ms:8.2f}")
        if name == "tracker (all)":
            for stage, seconds in tracker_stages.items():
                print(f"    tracker {stage:18s} {'':8s} {seconds * ms:8.2f}")
            other = stages.cpu[name] - sum(tracker_stages.values())
            print(f"    tracker {'other':18s} {'':8s} {other * ms:8.2f}  (gathering, prediction, "
                  "Posture, initialisation)")
    rest = loop_s - sum(stages.wall[n] for n in ("read", "front-ends (all)", "tracker (all)",
                                                 "writer"))
    print(f"  {'rest of the loop':28s} {rest * ms:8.2f}")


if __name__ == "__main__":
    main()

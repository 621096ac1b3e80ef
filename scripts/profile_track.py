"""Where each millisecond of a ``voodoo track`` frame goes: read, front-ends per source, tracker
per stage, writer; the session's set-up (background pre-pass) and the start-up (imports, the
kernels' loading or compilation) apart.

Run: ``.venv/bin/python scripts/profile_track.py SESSION [--inputs fused]``. The session is
tracked by ``pipeline.track_session`` itself, as ``voodoo track`` does it, but with
``frontends.prefetch`` off (every stage in this thread, one after another) and each stage timed
around its call: wall-clock milliseconds per frame (mean) and CPU milliseconds of this thread
in the same stage (``time.thread_time``: on a shared machine CPU time is the steadier figure;
the process clock would also count the other threads' work into whatever stage this thread is
in). What OpenCV's pool threads add is printed apart, for the whole run. The tracker's stages come from ``Tracker.last_seconds`` (CPU time); its
``other`` is gathering the measurements, the prediction, the Posture and initialisation. The
backward pass's tracker steps are counted in the tracker.
"""

from __future__ import annotations

import argparse
import time

_T0 = time.perf_counter()
import dataclasses  # noqa: E402
import tempfile  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

from voodoo_cli import pipeline  # noqa: E402
from voodoo_cli.config import load_config  # noqa: E402
from voodoo_cli.frontends import inputs as frontend_inputs  # noqa: E402
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs  # noqa: E402
from voodoo_cli.recording.session import Session  # noqa: E402
from voodoo_cli.tracker import batch, kernels  # noqa: E402
from voodoo_cli.tracker import tracker as tracker_module  # noqa: E402
from voodoo_cli.tracker.body_size import BodySizeEstimator  # noqa: E402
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
            w, c = time.perf_counter(), time.thread_time()
            try:
                return function(*args, **kwargs)
            finally:
                self.wall[name] += time.perf_counter() - w
                self.cpu[name] += time.thread_time() - c
        return wrapper


#: Where the tracker's work outside the ICP loop goes: (owner, attribute, stage name).
OTHER_PARTS = (
    (Tracker, "_try_start", "start search"),
    (tracker_module.FrameInput, "gather", "gathering"),
    (Tracker, "_check", "whole-body evidence"),
    (Tracker, "_update_lost", "loss check"),
    (Tracker, "_reseat", "re-seating"),
    (Tracker, "_rest_out_of_view", "parts out of view"),
    (Tracker, "_uncross_legs", "walking legs uncrossed"),
    (Tracker, "_knees_forward", "knees forward"),
    (Tracker, "_recover_limbs", "limb recovery"),
    (Tracker, "_try_facing", "facing trial"),
    (Tracker, "_nearer_person", "nearer person"),
    (Tracker, "_predicted", "prediction"),
    (Tracker, "_floor_contact", "floor contact"),
    (BodySizeEstimator, "observe", "body size"),
    (Tracker, "_posture", "posture"),
)


def instrument(stages: Stages, tracker_stages: dict[str, float]) -> None:
    """Wrap every stage where the pipeline calls it (module attributes and class methods)."""
    for module, attribute, name in (
        (frontend_inputs, "tof_view", "front-end tof"),
        (frontend_inputs, "tof_measurements", "front-end tof"),
        (frontend_inputs, "stereo_view", "front-end stereo"),
        (frontend_inputs, "stereo_measurements", "front-end stereo fusion"),
        (pipeline, "session_background", "background pre-pass"),
        (batch, "foreground", "backward pass: foreground"),
    ):
        setattr(module, attribute, stages.timed(name, getattr(module, attribute)))
    FrontEnds.measure = stages.timed("front-ends (all)", FrontEnds.measure)
    FrontEnds._measure_skin = stages.timed("front-end skin", FrontEnds._measure_skin)
    FrontEnds._measure_external = stages.timed("front-end external", FrontEnds._measure_external)
    TrackWriter.write = stages.timed("writer", TrackWriter.write)
    # the parts of the tracker's "other" work (nested inside "tracker (all)")
    for owner, attribute, name in OTHER_PARTS:
        setattr(owner, attribute, stages.timed(name, getattr(owner, attribute)))
    step = stages.timed("tracker (all)", Tracker.step)

    def tracker_step(self, *args, **kwargs):
        posture = step(self, *args, **kwargs)
        for stage, seconds in self.last_seconds.items():
            tracker_stages[stage] += seconds
        self.last_seconds = {}
        return posture
    Tracker.step = tracker_step

    frames = Session.frames

    def timed_frames(self, *args, **kwargs):
        stream = frames(self, *args, **kwargs)
        read = stages.timed("read", next)
        while True:
            try:
                yield read(stream)
            except StopIteration:
                return
    Session.frames = timed_frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("session", type=Path)
    parser.add_argument("--inputs", default="fused")
    parser.add_argument("--config", "-c", type=Path, default=None)
    args = parser.parse_args()

    config = load_config(args.config)
    config = dataclasses.replace(config, frontends=dataclasses.replace(config.frontends, prefetch=False))
    inputs = parse_inputs(args.inputs)
    warm_s = kernels.warm_up() if config.tracker.kernels == "numba" else 0.0
    stages = Stages()
    tracker_stages: dict[str, float] = defaultdict(float)
    instrument(stages, tracker_stages)
    session = Session.open(args.session, config.recording)
    process_cpu, thread_cpu = time.process_time(), time.thread_time()
    with tempfile.TemporaryDirectory() as out:
        summary = pipeline.track_session(args.session, config, Path(out), inputs, session=session)
    pool_cpu = (time.process_time() - process_cpu) - (time.thread_time() - thread_cpu)
    frames = summary.frames
    if not frames:
        raise SystemExit("no frames")
    setup = stages.wall.get("background pre-pass", 0.0)
    loop_s = summary.wall_s - setup
    ms = 1e3 / frames
    print(f"{args.session.name}: {frames} frames, inputs {inputs.name}, "
          f"kernels {config.tracker.kernels}")
    print(f"start-up: imports {IMPORT_S:.2f} s, kernels loaded/compiled {warm_s:.2f} s; "
          f"session set-up (background pre-pass) {setup:.2f} s wall, "
          f"{stages.cpu.get('background pre-pass', 0.0):.2f} s cpu")
    print(f"frames: {frames / loop_s:.1f} frames/s in one thread ({loop_s * ms:.2f} ms a frame)")
    print(f"\n  {'stage':28s} {'wall ms':>8s} {'cpu ms':>8s}   (per frame, mean)")
    order = ["read", "front-ends (all)", "front-end tof", "front-end stereo", "front-end stereo fusion",
             "front-end skin", "front-end external", "tracker (all)", "backward pass: foreground",
             "writer"]
    for name in order:
        if name in stages.wall:
            indent = "    " if name.startswith("front-end ") else "  "
            print(f"{indent}{name:{30 - len(indent)}s} {stages.wall[name] * ms:8.2f} "
                  f"{stages.cpu[name] * ms:8.2f}")
        if name == "tracker (all)":
            for stage, seconds in tracker_stages.items():
                print(f"    tracker {stage:18s} {'':8s} {seconds * ms:8.2f}")
            other = stages.cpu[name] - sum(tracker_stages.values())
            print(f"    tracker {'other':18s} {'':8s} {other * ms:8.2f}  (all of the below and "
                  "the rest)")
            for _, _, part in OTHER_PARTS:
                if part in stages.cpu:
                    print(f"      {part:24s} {'':8s} {stages.cpu[part] * ms:8.2f}")
    rest = loop_s - sum(stages.wall.get(n, 0.0) for n in ("read", "front-ends (all)", "tracker (all)",
                                                 "backward pass: foreground", "writer"))
    print(f"  {'rest of the loop':28s} {rest * ms:8.2f}  (backward pass bookkeeping, summaries)")
    print(f"  {'other threads':28s} {'':8s} {pool_cpu * ms:8.2f}  (OpenCV's pool: the stereo "
          "matcher's, the rectification's share beyond this thread)")


if __name__ == "__main__":
    main()

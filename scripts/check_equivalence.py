"""Do the compiled kernels track a session as the numpy reference does?

Run: ``.venv/bin/python scripts/check_equivalence.py [session.mcap] [--inputs fused]``
(default: recordings/demo.mcap, every input). Tracks the session twice through
``pipeline.track_steps``, once with ``tracker.kernels: numpy`` and once with ``numba``, and
prints the largest distance between the two runs' joints (and feature points) over all frames,
the frames whose iteration counts differ and the time each run took.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from voodoo_cli.config import load_config
from voodoo_cli.frontends.inputs import parse_inputs
from voodoo_cli.pipeline import track_steps
from voodoo_cli.recording.session import Session

ROOT = Path(__file__).resolve().parents[1]


def track(session_path: Path, inputs: str, kernels: str, config_path: Path | None):
    """Per frame: (stamp, {point name: (3,) world}, iterations); and the seconds taken."""
    config = load_config(config_path)
    config.tracker.kernels = kernels
    session = Session.open(session_path, config.recording)
    start = time.perf_counter()
    frames = [(step.posture.stamp, dict(step.posture.points), step.posture.iterations)
              for step in track_steps(session, config, parse_inputs(inputs))]
    return frames, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("session", nargs="?", type=Path, default=ROOT / "recordings" / "demo.mcap")
    parser.add_argument("--inputs", default="fused")
    parser.add_argument("--config", type=Path, default=None)
    args = parser.parse_args()

    reference, reference_s = track(args.session, args.inputs, "numpy", args.config)
    compiled, compiled_s = track(args.session, args.inputs, "numba", args.config)
    assert len(reference) == len(compiled), "the runs saw different frames"
    largest, where, other_iterations, tracked_only_once = 0.0, None, [], 0
    for k, ((stamp, ref_points, ref_it), (_, new_points, new_it)) in enumerate(zip(reference, compiled)):
        if ref_points.keys() != new_points.keys():
            tracked_only_once += 1
            continue
        if ref_it != new_it:
            other_iterations.append(k)
        for name, p in ref_points.items():
            d = float(np.linalg.norm(p - new_points[name]))
            if d > largest:
                largest, where = d, (k, name)
    print(f"{args.session.name}, inputs {args.inputs}: {len(reference)} frames")
    print(f"  numpy reference {reference_s:6.2f} s, numba kernels {compiled_s:6.2f} s "
          f"(numba's includes loading or compiling the kernels)")
    print(f"  largest joint / feature point difference: {largest:.3e} m"
          + (f" (frame {where[0]}, {where[1]})" if where else ""))
    print(f"  frames with other iteration counts: {len(other_iterations)} {other_iterations[:10]}")
    print(f"  frames tracked in one run only: {tracked_only_once}")


if __name__ == "__main__":
    main()

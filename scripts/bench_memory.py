"""Is ``voodoo track``'s memory flat in session length? Peak resident memory of whole runs.

Run: ``.venv/bin/python scripts/bench_memory.py SHORT.mcap LONG.mcap [--inputs tof,fused]``.
Each session is tracked by ``voodoo track`` in a fresh process (``-o`` a temporary folder,
``--no-progress``), one input selection after another; the process's peak resident set size
comes from the kernel's accounting of that one child (``os.wait4``), so nothing of this script
is counted. Printed per input selection: frames, seconds of session, peak RSS of each run
and the long run's against the short one's (issue 10: within 10 %).

The sessions (issue 10's 1-minute and 10-minute ones), generated:

    voodoo synth DIR --movements walk --subjects 1 --duration 60
    python scripts/long_session.py DIR/walk_s00.mcap long1.mcap --copies 1
    python scripts/long_session.py DIR/walk_s00.mcap long10.mcap --copies 10

``long_session.py`` plays the generated minute forwards and backwards (the motion stays
continuous) and drops the ground truth the tracker does not read, the same for both.
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

from voodoo_process import run_voodoo


def tracked(session: Path, inputs: str, config: Path | None) -> tuple[int, float, float, str]:
    """(frames, wall seconds, peak RSS MiB, summary line) of one ``voodoo track`` process."""
    with tempfile.TemporaryDirectory() as out:
        args = ["track", str(session), "-o", out, "-i", inputs, "--no-progress"]
        if config is not None:
            args += ["-c", str(config)]
        run = run_voodoo(args)
    if run.exit_code != 0:
        raise SystemExit(f"voodoo track {session} -i {inputs} failed:\n{run.output}")
    line = next((x for x in run.output.splitlines() if x.startswith("tracked ")), "")
    frames = re.match(r"tracked (\d+) frames", line)
    return int(frames.group(1)) if frames else 0, run.wall_s, run.usage.ru_maxrss / 1024.0, line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("short", type=Path)
    parser.add_argument("long", type=Path)
    parser.add_argument("--inputs", default="tof,fused")
    parser.add_argument("--config", "-c", type=Path, default=None)
    args = parser.parse_args()
    for inputs in args.inputs.split(","):
        peaks = []
        for session in (args.short, args.long):
            frames, wall, peak, line = tracked(session, inputs, args.config)
            peaks.append(peak)
            print(f"{inputs:6s} {session.name}: {frames} frames, {wall:.0f} s wall, "
                  f"peak RSS {peak:.1f} MiB   ({line})", flush=True)
        print(f"{inputs:6s} long / short peak RSS: {peaks[1] / peaks[0]:.3f} "
              f"({100 * (peaks[1] / peaks[0] - 1):+.1f} %)", flush=True)


if __name__ == "__main__":
    main()

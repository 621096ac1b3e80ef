"""Are two tracks of a session the same? The largest joint difference between two tracks.csv.

Run: ``.venv/bin/python scripts/compare_tracks.py A/tracks.csv B/tracks.csv [...more pairs]``
(pairs: A1 B1 A2 B2 ...). For each pair: the frames, the joints output in one track but not
in the other, and the largest distance in metres between the same joint of the same frame
(joined on ``stamp_ns``). Used to check that a speed change leaves the tracks as they were
(issue 10: within 1e-6 m), e.g. ``voodoo track`` of one session by two checkouts.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path


def read(path: Path) -> dict[tuple[str, str], tuple[float, float, float] | None]:
    """(stamp_ns, joint) -> (x, y, z) metres, None where the joint was not output."""
    out = {}
    with open(path, newline="") as stream:
        for row in csv.DictReader(stream):
            key = (row["stamp_ns"], row["joint"])
            out[key] = None if row["x"] == "" else (float(row["x"]), float(row["y"]), float(row["z"]))
    return out


def compare(a: Path, b: Path) -> tuple[int, int, float]:
    """(frames, joints output in only one of the two, largest difference in metres)."""
    ta, tb = read(a), read(b)
    frames = len({stamp for stamp, _ in ta})
    only = sum((ta.get(k) is None) != (tb.get(k) is None) for k in set(ta) | set(tb))
    largest = 0.0
    for key, p in ta.items():
        q = tb.get(key)
        if p is not None and q is not None:
            largest = max(largest, math.dist(p, q))
    return frames, only, largest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tracks", type=Path, nargs="+", help="pairs of tracks.csv: A1 B1 A2 B2 ...")
    args = parser.parse_args()
    if len(args.tracks) % 2:
        raise SystemExit("give the tracks.csv files in pairs")
    for a, b in zip(args.tracks[::2], args.tracks[1::2]):
        frames, only, largest = compare(a, b)
        print(f"{a.parent.name}: {frames} frames, {only} joints output in one track only, "
              f"largest joint difference {largest:.3g} m")


if __name__ == "__main__":
    main()

"""Write the bundled demo session ``recordings/demo.mcap`` (or the path given) with the generator.

The demo follows ``synth.demo`` of the settings: a 5 s wave (a motion capture clip retargeted to
subject 3) with ground truth. The file must stay under 10 MB and noisy images compress badly, so
the ToF camera runs at its full 20 frames/s (it drives the frames and the ground truth) while the
stereo pair runs at 4 frames/s (every 5th frame) with a grey right image; a set made with
``voodoo synth`` has all streams at 20 frames/s. Same as ``voodoo synth --demo PATH``.
Run: ``.venv/bin/python scripts/make_demo.py [PATH] [-c CONFIG]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from voodoo_cli.config import load_config
from voodoo_cli.paths import REPO_ROOT
from voodoo_cli.synth.generate import generate_demo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("path", nargs="?", type=Path, default=REPO_ROOT / "recordings" / "demo.mcap")
    parser.add_argument("-c", "--config", type=Path, default=None)
    args = parser.parse_args()
    args.path.parent.mkdir(parents=True, exist_ok=True)
    path = generate_demo(args.path, load_config(args.config).synth)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()

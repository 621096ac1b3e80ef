"""Tracking quality per movement and input configuration on rendered sequences.

For each movement (and subject), renders a few seconds of the session generator's frames, runs
the selected front-ends and the tracker on them (automatic initialisation, as ``voodoo track``)
and prints per row: MPJPE (mean joint error over tracked frames, cm), the worst joint and its
mean error, how many frames have any joint off by more than ``--bad`` (default 20 cm), and how
many frames were not initialised. The rendered frames are cached in ``--cache`` (pickles keyed
by movement, subject, seed, times and stereo rate) so that runs before and after a tracker
change see the same frames and cost only the tracking.

    nice -n 19 .venv/bin/python scripts/eval_movements.py --movements walk,turn --subjects 0
"""

from __future__ import annotations

import argparse
import hashlib
import pickle
import time
from pathlib import Path

import numpy as np

from voodoo_cli.config import Config, load_config
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.motion.movements import MOVEMENTS
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import frame_rngs, pose_at, prepare_sequence
from voodoo_cli.tracker.tracker import Tracker


def rendered_frames(movement: str, subject: int, seed: int, times: np.ndarray, stereo_every: int,
                    cache: Path) -> list:
    """Recording Frames of ``times`` (s), the stereo pair every ``stereo_every``-th frame
    (0: never), from the cache if rendered before."""
    key = hashlib.sha1(repr((movement, subject, seed, np.round(times, 6).tolist(),
                             stereo_every)).encode()).hexdigest()[:16]
    path = cache / f"{movement}_s{subject:02d}_{key}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    config = SynthConfig()
    seq = prepare_sequence(movement, subject, seed, config)
    frames = []
    for index, t in enumerate(times):
        joints, orientations = pose_at(seq.motion, float(t))
        truth = {name: joints[k].astype(np.float64) for k, name in enumerate(JOINT_NAMES)}
        rendered = seq.renderer.render(
            seq.body.pose(joints, orientations), frame_rngs(seq, index), index=index,
            stamp=config.scene.start_stamp_s + float(t), ground_truth=truth,
            stereo=stereo_every > 0 and index % stereo_every == 0)
        frames.append(rendered.frame)
    cache.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(frames))
    return frames


def track(frames: list, inputs: str, config: Config) -> np.ndarray:
    """(F, 16) joint errors in metres per frame (NaN rows: not initialised)."""
    frontends = FrontEnds(config.frontends, parse_inputs(inputs))
    tracker = Tracker(config)
    previous = None
    errors = np.full((len(frames), len(JOINT_NAMES)), np.nan)
    for f, frame in enumerate(frames):
        posture = tracker.step(frontends.measure(frame, previous))
        previous = posture.points or None
        if posture.initialised:
            errors[f] = [np.linalg.norm(posture.joints[j] - frame.ground_truth[j])
                         for j in JOINT_NAMES]
    return errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--movements", default=",".join(MOVEMENTS))
    parser.add_argument("--subjects", default="0", help="comma list of subject indices")
    parser.add_argument("--inputs", default="tof", help="comma list of input selections, "
                        "each as for voodoo track --inputs joined by +, e.g. tof,3d,fused")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--start", type=float, default=0.0, help="first time (s)")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--rate", type=float, default=20.0, help="frames per second")
    parser.add_argument("--stereo-every", type=int, default=5,
                        help="stereo pair every N-th frame (the sessions' 20/4 Hz)")
    parser.add_argument("--bad", type=float, default=0.20, help="a joint this far off (m) is bad")
    parser.add_argument("--config", type=Path, default=None, help="YAML config (default: code)")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/voodoo_eval_movements"))
    parser.add_argument("--per-joint", action="store_true", help="also print every joint's mean")
    args = parser.parse_args()

    config = load_config(args.config) if args.config else Config()
    times = args.start + np.arange(int(round(args.seconds * args.rate))) / args.rate
    print(f"{'movement':<12}{'subj':>5}{'inputs':>8}{'MPJPE cm':>10}{'worst joint':>24}"
          f"{'cm':>7}{'bad fr':>8}{'no init':>8}{'track s':>8}")
    totals: dict[str, list[float]] = {}
    for movement in args.movements.split(","):
        for subject in (int(s) for s in args.subjects.split(",")):
            needs_stereo = any(i.strip() != "tof" for i in args.inputs.split(","))
            frames = rendered_frames(movement, subject, args.seed, times,
                                     args.stereo_every if needs_stereo else 0, args.cache)
            for inputs in args.inputs.split(","):
                inputs = inputs.strip().replace("+", ",")
                t0 = time.process_time()
                errors = track(frames, inputs, config)
                seconds = time.process_time() - t0
                tracked = ~np.isnan(errors[:, 0])
                err = errors[tracked]
                mpjpe = float(err.mean()) * 100 if len(err) else float("nan")
                per_joint = err.mean(axis=0) if len(err) else np.full(len(JOINT_NAMES), np.nan)
                worst = int(np.nanargmax(per_joint)) if len(err) else 0
                bad = int(np.sum(err.max(axis=1) > args.bad)) if len(err) else 0
                totals.setdefault(inputs, []).append(mpjpe)
                print(f"{movement:<12}{subject:>5}{inputs:>8}{mpjpe:>10.1f}"
                      f"{JOINT_NAMES[worst]:>24}{per_joint[worst] * 100:>7.1f}"
                      f"{bad:>5}/{len(frames):<3}{int((~tracked).sum()):>7}{seconds:>8.1f}")
                if args.per_joint:
                    print("    " + ", ".join(f"{j} {e * 100:.1f}"
                                             for j, e in zip(JOINT_NAMES, per_joint)))
    for inputs, values in totals.items():
        print(f"mean MPJPE over rows, {inputs}: {np.nanmean(values):.2f} cm")


if __name__ == "__main__":
    main()

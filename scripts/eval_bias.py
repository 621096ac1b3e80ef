"""Per-joint bias and error of tracks against the ground truth, in the person's own frame.

The bias of a joint is its mean error vector (track minus truth) over the frames where the
person is tracked, expressed in the person's frame of that frame: forward, left, up. Left is the
ground truth's right-to-left hip direction made horizontal, up is world z, forward their cross
product. A frame counts as tracked when every joint is within ``--tracked-m`` of its truth
(the evaluation's ``lost_m``), after the evaluation's grace period. A proportion the model gets
wrong shows as a bias; tracking noise averages out of it.

Usage, on the tracks ``voodoo evaluate SET --inputs tof -o OUT`` wrote:

    python scripts/eval_bias.py SET --before OUT_BEFORE/tracks/tof --after OUT_AFTER/tracks/tof

(``--common``: both runs on the sequences tracked in both, so that a sequence one of them loses
does not change the other's figures; ``--facing``: the bias also over the frames where the
person faces the ToF camera and where they face away from it, which tells a bias of the fit
towards the sensor, a range sensor seeing one side of a body unlike the model, which turns
with the person's facing, from one in the person's own frame, a joint placed where the body has
none, which does not)

prints, per joint, the bias (forward, left, up) and the mean error in mm for each set of tracks,
then the mean joint error and the largest bias.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from voodoo_cli.config import Config
from voodoo_cli.evaluation.runner import find_sessions, ground_truth_of, sequence_name
from voodoo_cli.evaluation.scoring import pair_with_truth
from voodoo_cli.recording.session import Session
from voodoo_cli.skeleton import JOINT_INDEX, JOINT_NAMES
from voodoo_cli.tracks.reader import read_track


def person_frames(truth: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rows forward, left, up of the person in each ground-truth frame (F, 16, 3)."""
    left = truth[:, JOINT_INDEX["l_hip"]] - truth[:, JOINT_INDEX["r_hip"]]
    left[:, 2] = 0.0
    left /= np.maximum(np.linalg.norm(left, axis=1, keepdims=True), 1e-9)
    up = np.broadcast_to([0.0, 0.0, 1.0], left.shape)
    forward = np.cross(left, up)
    return np.stack([forward, left, up], axis=1)


def sequence_errors(session_path: Path, tracks_dir: Path, config: Config, tracked_m: float):
    """Error vectors (K, 16, 3) in the person's frame over the tracked frames of one sequence,
    and the number of frames scored; None where no track exists."""
    name = sequence_name(session_path)
    path = tracks_dir / name / "tracks.mcap"
    if not path.is_file():
        return None
    track = read_track(path)
    session = Session.open(session_path, config.recording)
    truth = ground_truth_of(session)
    period = float(np.median(np.diff(truth.stamps))) if len(truth.stamps) > 1 else 0.05
    pair = pair_with_truth(track.stamps, truth.stamps, period)
    scored = (pair >= 0) & (track.stamps >= truth.stamps[0] + config.evaluation.grace_s)
    est, gt = track.joints[scored], truth.joints[pair[scored]]
    error = est - gt
    tracked = np.all(np.linalg.norm(error, axis=2) <= tracked_m, axis=1)
    frames = person_frames(gt[tracked])
    own = np.einsum("fij,fkj->fki", frames, error[tracked])
    # facing: the cosine between the person's forward and the horizontal way to the ToF camera
    tof = session.cameras.get("tof")
    facing = np.full(len(own), np.nan)
    if tof is not None and tof.frame_id in session.static_transforms:
        to_camera = session.static_transforms[tof.frame_id].translation - gt[tracked][:, 0]
        to_camera[:, 2] = 0.0
        to_camera /= np.maximum(np.linalg.norm(to_camera, axis=1, keepdims=True), 1e-9)
        facing = np.einsum("fi,fi->f", frames[:, 0], to_camera)
    return own, int(scored.sum()), facing


def summarise(label: str, sessions: list[Path], tracks_dir: Path, config: Config,
              tracked_m: float, only: set[str] | None = None) -> dict[str, np.ndarray]:
    """Bias (16, 3), mean error (16,) over the tracked frames of the sequences tracked in most
    of their scored frames (of those in ``only``, where given)."""
    errors, facings, tracked_sequences = [], [], []
    for session_path in sessions:
        result = sequence_errors(session_path, tracks_dir, config, tracked_m)
        if result is None:
            print(f"{label}: no track for {sequence_name(session_path)}")
            continue
        own, scored, facing = result
        share = len(own) / max(scored, 1)
        print(f"{label}: {sequence_name(session_path):24s} tracked {len(own):4d}/{scored:4d} frames"
              + (f", mean joint error {np.linalg.norm(own, axis=2).mean() * 1000:5.1f} mm"
                 if len(own) else ""))
        # a sequence counts as tracked where most of its scored frames are
        if share >= 0.5 and (only is None or sequence_name(session_path) in only):
            errors.append(own)
            facings.append(facing)
            tracked_sequences.append(sequence_name(session_path))
    own = np.concatenate(errors) if errors else np.zeros((0, len(JOINT_NAMES), 3))
    facing = np.concatenate(facings) if facings else np.zeros(0)
    by_facing = {}
    for name, frames in (("toward", facing > 0.5), ("away", facing < -0.5)):
        by_facing[name] = (own[frames].mean(axis=0) if frames.any()
                           else np.full((16, 3), np.nan), int(frames.sum()))
    return {"bias": own.mean(axis=0) if len(own) else np.full((16, 3), np.nan),
            "by_facing": by_facing,
            "error": np.linalg.norm(own, axis=2).mean(axis=0) if len(own) else np.full(16, np.nan),
            "frames": len(own), "sequences": tracked_sequences}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sessions", type=Path, help="folder of the generated sessions")
    parser.add_argument("--before", type=Path, help="tracks folder <sequence>/tracks.mcap")
    parser.add_argument("--after", type=Path, required=True, help="tracks folder, the same layout")
    parser.add_argument("--common", action="store_true",
                        help="compare both runs on the sequences tracked in both")
    parser.add_argument("--facing", action="store_true",
                        help="also the bias facing the ToF camera and facing away from it")
    parser.add_argument("--tracked-m", type=float, default=None,
                        help="a frame is tracked when every joint is this near (default: lost_m)")
    args = parser.parse_args()
    config = Config()
    tracked_m = args.tracked_m or config.evaluation.lost_m
    sessions = find_sessions(args.sessions)
    runs = {}
    for label, folder in (("before", args.before), ("after", args.after)):
        if folder is not None:
            runs[label] = summarise(label, sessions, folder, config, tracked_m)
    if args.common and len(runs) == 2:
        common = set(runs["before"]["sequences"]) & set(runs["after"]["sequences"])
        print(f"\non the {len(common)} sequences tracked in both: {', '.join(sorted(common))}")
        runs = {label: summarise(label, sessions, folder, config, tracked_m, common)
                for label, folder in (("before", args.before), ("after", args.after))}
    print()
    header = "joint           " + "".join(
        f"| {label:>6s} bias fwd  left    up  err " for label in runs)
    print(header + "(mm)")
    for j, name in enumerate(JOINT_NAMES):
        row = f"{name:16s}"
        for run in runs.values():
            b, e = run["bias"][j] * 1000, run["error"][j] * 1000
            row += f"|      {b[0]:6.1f} {b[1]:6.1f} {b[2]:6.1f} {e:5.1f} "
        print(row)
    if args.facing:
        for label, run in runs.items():
            toward, away = run["by_facing"]["toward"], run["by_facing"]["away"]
            print(f"\n{label}: bias (fwd left up, mm) facing the ToF ({toward[1]} frames) | "
                  f"facing away ({away[1]} frames)")
            for j, name in enumerate(JOINT_NAMES):
                t, a = toward[0][j] * 1000, away[0][j] * 1000
                print(f"{name:16s} {t[0]:6.1f} {t[1]:6.1f} {t[2]:6.1f} | "
                      f"{a[0]:6.1f} {a[1]:6.1f} {a[2]:6.1f}")
        print()
    for label, run in runs.items():
        print(f"{label}: {run['frames']} tracked frames of {len(run['sequences'])} tracked "
              f"sequences; mean joint error {np.nanmean(run['error']) * 1000:.1f} mm; largest "
              f"bias component {np.nanmax(np.abs(run['bias'])) * 1000:.1f} mm, largest bias "
              f"length {np.nanmax(np.linalg.norm(run['bias'], axis=1)) * 1000:.1f} mm")


if __name__ == "__main__":
    main()

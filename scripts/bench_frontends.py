"""Time each sensor front-end stage on generated frames; with --quality, measure how well they work.

Usage: .venv/bin/python scripts/bench_frontends.py [--movement wave] [--frames 5] [--repeat 10]
       .venv/bin/python scripts/bench_frontends.py --quality [--subjects 3] [--seconds 4]
       .venv/bin/python scripts/bench_frontends.py --track SESSION.mcap [--frames 60] [--inputs fused]

The frames come from the session generator (voodoo_cli.synth.generate); every stage runs
``--repeat`` times on each frame and the median is printed, with the whole fused ``measure``
(on the whole image, and with the stereo matching in the window of the true joints, as the
pipeline passes a well-tracked posture). Where a stage was made faster, the implementation it
replaced runs in the same process ("before"), so the ratio holds on a loaded machine; the
reprojection's points are checked equal to the replaced one's.
``--quality`` prints, per movement and input selection, the skin labels' right-rate and the
rendered-mask IoU of the labelled regions, and the ToF and stereo clouds' errors against the
true surfaces. The previous posture that the skin labels follow is the previous frame's truth.
``--track`` times ``voodoo track``'s work on a session: the background pre-pass once, then per
frame the front-ends and the tracker step, with the background (points on the body, the floor)
and without it (every point free, as before it existed); both runs alternate twice in one
process, and the stereo check against the ToF is timed against plain free stereo points.
On a shared machine, run with ``OPENBLAS_NUM_THREADS=1`` for steady figures; OpenCV runs on
one thread here (the figures are per frame of one process).
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np
from scipy.spatial import cKDTree

from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.frontends.skin import SkinTracker, chromaticity, limb_points, line_relations
from voodoo_cli.frontends.stereo import (
    DisparityMatcher,
    _kept_disparities,
    _reproject,
    grey,
    person_window,
    rectified_intrinsics,
    rectify,
    reprojection_matrix,
    stereo_view,
    world_from_rectified,
)
from voodoo_cli.frontends.tof import depth_to_camera_points, flying_pixels, tof_points
from voodoo_cli.synth.generate import synthetic_frames
from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS, FreePoints


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def _previous_points(frame) -> dict[str, np.ndarray] | None:
    """Face and hand points of the true posture (head centre, 8 cm beyond the wrists)."""
    gt = frame.ground_truth
    if not gt:
        return None
    points = {FACE_POINT: 0.5 * (gt["skullbase"] + gt["skull_vertex"])}
    for side in "lr":
        forearm = gt[f"{side}_wrist"] - gt[f"{side}_elbow"]
        points[HAND_POINTS[side]] = gt[f"{side}_wrist"] + 0.08 * forearm / np.linalg.norm(forearm)
    return points


_CODES = {"face": 2, "l_hand": 3, "r_hand": 4}


def _label_quality(movement: str, subject: int, inputs: str, seconds: float, rate_hz: float):
    """Labelled regions: counts of (right, labelled, visible) and the IoUs, over one sequence."""
    fe = FrontEnds(FrontendConfig(), parse_inputs(inputs))
    previous = None
    right = labelled = visible = 0
    ious = {label: [] for label in _CODES}
    for rendered in synthetic_frames(movement, subject, times_s=np.arange(0.0, seconds, 1.0 / rate_hz)):
        fe.measure(rendered.frame, previous)
        labels = rendered.left_labels
        for label, code in _CODES.items():
            visible += int((labels == code).sum() >= 20)
            feature = fe.last_skin.features.get(label)
            if feature is None:
                continue
            shown = labels[feature.pixels[:, 0], feature.pixels[:, 1]]
            labelled += 1
            right += bool(np.mean(shown == code) >= 1 / 3)
            region = np.zeros(labels.shape, dtype=bool)
            region[feature.pixels[:, 0], feature.pixels[:, 1]] = True
            truth = labels == code
            ious[label].append((region & truth).sum() / max((region | truth).sum(), 1))
        previous = _previous_points(rendered.frame)
    return right, labelled, visible, ious


def _cloud_quality(movement: str, subject: int) -> dict[str, float]:
    """ToF and stereo cloud errors (metres) against the true surfaces of one frame."""
    rendered = next(iter(synthetic_frames(movement, subject, times_s=[1.0])))
    frame = rendered.frame
    config = FrontendConfig()
    camera, pose = frame.depth.camera, frame.world_from_camera[frame.depth.frame_id]
    true = rendered.tof_true_depth
    truth = cKDTree(pose.apply(depth_to_camera_points(true, camera, np.isfinite(true))))
    tof = tof_points(frame.depth, pose, config.tof).points
    tof_error, _ = truth.query(tof)
    raw = pose.apply(depth_to_camera_points(frame.depth.depth, camera, np.isfinite(frame.depth.depth)))
    raw_error, _ = truth.query(raw)
    view = stereo_view(frame.left, frame.right, frame.world_from_camera[frame.left.frame_id],
                       DisparityMatcher(config.stereo))
    on_person = view.points_world[(rendered.left_labels > 0) & np.isfinite(view.points_world[..., 2])]
    stereo_truth, _ = truth.query(on_person)
    stereo_tof, _ = cKDTree(tof).query(on_person)
    return {
        "tof median": float(np.median(tof_error)),
        "tof p90": float(np.quantile(tof_error, 0.9)),
        "tof >10cm kept / raw": float((tof_error > 0.1).sum() / max((raw_error > 0.1).sum(), 1)),
        "stereo-on-person vs truth median": float(np.median(stereo_truth)),
        "stereo-on-person vs truth p90": float(np.quantile(stereo_truth, 0.9)),
        "stereo-on-person vs tof median": float(np.median(stereo_tof)),
        "stereo-on-person vs tof p90": float(np.quantile(stereo_tof, 0.9)),
    }


def _body_quality(movement: str, subject: int, seconds: float) -> tuple[float, float]:
    """Precision and recall of the ToF points on the body (the background model built from the
    sequence's frames at 10 Hz) against the rendered person mask, over every 5th frame."""
    from voodoo_cli.frontends.background import build_background, tof_view

    config = FrontendConfig()
    frames = list(synthetic_frames(movement, subject, times_s=np.arange(0.0, seconds, 0.1)))
    model = build_background(((r.frame.depth, r.frame.world_from_camera[r.frame.depth.frame_id])
                              for r in frames), len(frames), config)
    tp = found = person = 0
    for rendered in frames[::5]:
        frame = rendered.frame
        view = tof_view(frame.depth, frame.world_from_camera[frame.depth.frame_id], config, model)
        truth = (rendered.tof_labels > 0) & view.valid
        tp += int((view.foreground & truth).sum())
        found += int(view.foreground.sum())
        person += int(truth.sum())
    return tp / max(found, 1), tp / max(person, 1)


def quality(subjects: int, seconds: float, rate_hz: float) -> None:
    print(f"points on the body (session background), {subjects} subjects, {seconds:g} s each")
    for movement in ("wave", "bow", "walk"):
        rows = [_body_quality(movement, subject, seconds) for subject in range(subjects)]
        print(f"  {movement:5s} precision {np.mean([r[0] for r in rows]):.3f}  "
              f"recall {np.mean([r[1] for r in rows]):.3f}")
    print(f"skin labels, {subjects} subjects, {seconds:g} s at {rate_hz:g} Hz each "
          "(right = a third of the region shows the label)")
    for movement in ("wave", "clap"):
        for inputs in ("2d", "fused"):
            totals = np.zeros(3, dtype=int)
            ious = {label: [] for label in _CODES}
            for subject in range(subjects):
                right, labelled, visible, sub_ious = _label_quality(
                    movement, subject, inputs, seconds, rate_hz
                )
                totals += (right, labelled, visible)
                for label in _CODES:
                    ious[label].extend(sub_ious[label])
            iou = "  ".join(f"IoU {label} {np.mean(v):.2f}" for label, v in ious.items() if v)
            rate = totals[0] / max(totals[1], 1)
            print(f"  {movement:5s} {inputs:6s} right {totals[0]}/{totals[1]} = {rate:.3f}"
                  f"  labelled/visible {totals[1] / max(totals[2], 1):.3f}  {iou}")
    print("clouds of one frame (metres)")
    for subject in range(subjects):
        figures = _cloud_quality("wave", subject)
        print(f"  subject {subject}: " + ", ".join(f"{k} {v:.3f}" for k, v in figures.items()))


def track_cost(path: str, n_frames: int, inputs_text: str) -> None:
    """Pre-pass and per-frame cost of tracking with and without the session background."""
    from pathlib import Path

    from voodoo_cli.config import Config
    from voodoo_cli.frontends.background import session_background, tof_view
    from voodoo_cli.frontends.fusion import stereo_measurements
    from voodoo_cli.recording.session import Session
    from voodoo_cli.tracker.tracker import Tracker

    config = Config()
    inputs = parse_inputs(inputs_text)
    session = Session.open(Path(path), config.recording)
    start = time.perf_counter()
    background = session_background(Path(path), config.recording, config.frontends)
    prepass = time.perf_counter() - start
    print(f"{path}: {background.describe() if background else 'no depth camera'}")
    frames = [f for _, f in zip(range(n_frames), session.frames())]

    def run(model) -> tuple[list[float], list[float], int]:
        fe, tracker = FrontEnds(config.frontends, inputs, model), Tracker(config)
        measure_s, step_s, body = [], [], 0
        previous = person = None
        for frame in frames:  # as pipeline.track_steps passes the last posture on
            t0 = time.perf_counter()
            m = fe.measure(frame, previous, person)
            t1 = time.perf_counter()
            posture = tracker.step(m)
            step_s.append(time.perf_counter() - t1)
            measure_s.append(t1 - t0)
            body += sum(len(b.points) for b in m.body)
            previous = posture.points or None
            failed = not posture.initialised or any(f.lost for f in posture.fits.values())
            person = None if failed else np.array(list(posture.points.values()))
        return measure_s, step_s, body

    runs: dict[str, list] = {"without background": [[], [], 0], "with background": [[], [], 0]}
    for name in ["without background", "with background", "with background", "without background"]:
        measure_s, step_s, body = run(background if name == "with background" else None)
        runs[name][0] += measure_s
        runs[name][1] += step_s
        runs[name][2] = body
    total = {}
    print(f"{len(frames)} frames, inputs {inputs.name}; per frame, median ms (2 runs each, interleaved):")
    for name, (measure_s, step_s, body) in runs.items():
        total[name] = 1000 * (statistics.median(measure_s) + statistics.median(step_s))
        print(f"  {name:<20} front-ends {1000 * statistics.median(measure_s):7.2f}  tracker step "
              f"{1000 * statistics.median(step_s):7.2f}  total {total[name]:7.2f}  "
              f"body points/frame {body / len(frames):7.0f}")
    n_all = next((t.count for t in session.topics if t.name == session.roles.get(session.driver, "")), len(frames))
    print(f"  pre-pass {prepass:.2f} s for the whole session ({n_all} frames): "
          f"{1000 * prepass / max(n_all, 1):.2f} ms per frame")
    ratio = (total["with background"] + 1000 * prepass / max(n_all, 1)) / total["without background"]
    print(f"  per-frame cost with background and pre-pass / without: {ratio:.3f}")
    if "stereo" in inputs and frames[0].left is not None and frames[0].depth is not None:
        frame = frames[len(frames) // 2]
        matcher = DisparityMatcher(config.frontends.stereo)
        left_pose = frame.world_from_camera[frame.left.frame_id]
        view = stereo_view(frame.left, frame.right, left_pose, matcher)
        rect = world_from_rectified(frame.left.camera, left_pose)
        tof = tof_view(frame.depth, frame.world_from_camera[frame.depth.frame_id], config.frontends, background)
        checked = _median_ms(lambda: stereo_measurements(view, rect, frame.left.camera, frame.right.camera,
                                                         tof, background, config.frontends), 10)
        plain = _median_ms(lambda: FreePoints.make(view.points, 0.5, source="stereo"), 10)
        print(f"  stereo points checked against ToF {checked:.2f} ms vs plain free points {plain:.2f} ms "
              f"({len(view.points)} points)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--movement", default="wave")
    parser.add_argument("--frames", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--quality", action="store_true", help="measure labels, IoU and cloud errors")
    parser.add_argument("--subjects", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--rate", type=float, default=20.0, help="frames per second of --quality")
    parser.add_argument("--track", help="a session: time the background pre-pass and tracking per frame")
    parser.add_argument("--inputs", default="fused", help="input selection of --track")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    if args.track:
        track_cost(args.track, args.frames if args.frames != 5 else 60, args.inputs)
        return
    if args.quality:
        quality(args.subjects, args.seconds, args.rate)
        return

    config = FrontendConfig()
    matcher = DisparityMatcher(config.stereo)
    rows: dict[str, list[tuple[float, float]]] = {}
    counts: dict[str, list[int]] = {}
    frames = [r.frame for _, r in zip(range(args.frames), synthetic_frames(args.movement))]
    fused = FrontEnds(config, parse_inputs("fused"))
    for frame in frames:
        previous = _previous_points(frame)
        depth, left, right = frame.depth, frame.left, frame.right
        pose_tof = frame.world_from_camera[depth.frame_id]
        pose_left = frame.world_from_camera[left.frame_id]
        world_from_rect = world_from_rectified(left.camera, pose_left)
        k_rect = rectified_intrinsics(left.camera)
        left_rect, right_rect = rectify(left), rectify(right)
        left_grey, right_grey = grey(left_rect), grey(right_rect)
        disparity = matcher.disparity(left_grey, right_grey)
        q = reprojection_matrix(left.camera, right.camera)
        view = stereo_view(left, right, pose_left, matcher)
        joints = np.array(list(frame.ground_truth.values()))  # the posture a tracker would pass
        window = person_window(joints, left.camera, pose_left, left_grey.shape, config.stereo)
        skin = SkinTracker(config.skin)
        observation = skin.observe(left_rect, k_rect, world_from_rect.inverse(), previous)
        pose_rect = np.column_stack([world_from_rect.rotation, world_from_rect.translation])

        def reproject_now():
            index = _kept_disparities(disparity, q, config.stereo)
            points, z = _reproject(disparity, index, q, pose_rect)
            image = np.full(disparity.size, np.nan)
            image[index] = z
            return FreePoints.make(points, 0.5)

        def reproject_before():
            points_world = _reproject_before(disparity, q, config.stereo, left.camera, pose_left)
            return FreePoints.make(points_world[np.isfinite(points_world[..., 2])], 0.5)

        stages = {  # name: (before, now); None: unchanged
            "tof: flying pixels": (lambda: _flying_pixels_before(depth.depth, config.tof),
                                   lambda: flying_pixels(depth.depth, config.tof)),
            "tof: depth -> points": (lambda: _tof_points_before(depth, pose_tof, config.tof),
                                     lambda: tof_points(depth, pose_tof, config.tof)),
            "stereo: rectify both": (None, lambda: (rectify(left), rectify(right))),
            "stereo: SGBM disparity": (None, lambda: matcher.disparity(left_grey, right_grey)),
            "stereo: SGBM in person window": (lambda: matcher.disparity(left_grey, right_grey),
                                              lambda: matcher.disparity(left_grey, right_grey, window)),
            "stereo: reproject -> world": (reproject_before, reproject_now),
            "skin: chromaticity": (lambda: _chromaticity_before(left_rect), lambda: chromaticity(left_rect)),
            "skin: segment + label + adapt": (None, lambda: skin.observe(
                left_rect, k_rect, world_from_rect.inverse(), previous
            )),
            "skin: rays + limb points": (None, lambda: (
                line_relations(observation.features, k_rect, world_from_rect, config.skin),
                limb_points(observation, view, config.skin),
            )),
            "all (fused measure), whole image": (None, lambda: fused.measure(frame, previous)),
            "all (fused measure), window": (None, lambda: fused.measure(frame, previous, joints)),
        }
        for name, (before, now) in stages.items():
            now_ms = _median_ms(now, args.repeat)
            rows.setdefault(name, []).append(
                (now_ms if before is None else _median_ms(before, args.repeat), now_ms)
            )
        m = fused.measure(frame, previous)
        counts.setdefault("tof points", []).append(sum(len(f.points) for f in m.free if f.source == "tof"))
        stereo_points = sum(len(f.points) for f in m.free if f.source == "stereo")
        counts.setdefault("stereo points", []).append(stereo_points)
        counts.setdefault("skin rays", []).append(sum(len(r.model_points) for r in m.line_relations))
        counts.setdefault("skin3d limb points", []).append(sum(len(lp.points) for lp in m.limb))
        before = reproject_before().points
        if before.shape != view.points.shape:
            raise SystemExit("the reprojection keeps other points than before")
        if window is not None:
            row0, row1, col0, col1 = window
            area = (row1 - row0) * (col1 - max(0, col0 - config.stereo.num_disparities)) / disparity.size
            counts.setdefault("person window: % of image matched", []).append(round(100 * area))
        counts.setdefault("reprojection: max |now - before| um", []).append(
            int(round(1e6 * np.abs(view.points - before).max()))
        )

    print(f"front-ends on {len(frames)} generated '{args.movement}' frames, "
          f"median of {args.repeat} runs each; before = the implementation replaced, timed in this run")
    print(f"  {'stage':32s} {'before':>8s} {'now':>8s}  (ms)")
    for name, values in rows.items():
        before_ms = statistics.median(v[0] for v in values)
        now_ms = statistics.median(v[1] for v in values)
        print(f"  {name:32s} {before_ms:8.2f} {now_ms:8.2f}  x{before_ms / now_ms:.2f}")
    for name, values in counts.items():
        print(f"  {name:32s} {statistics.median(values):8.0f}")


def _reproject_before(disparity, q, config, camera, world_from_camera) -> np.ndarray:
    """The reprojection as it was: (H, W, 3) float64 images in the rectified and world frames."""
    points = np.full(disparity.shape + (3,), np.nan)
    v, u = np.nonzero(np.isfinite(disparity))
    pixel = (u.astype(np.float64), v.astype(np.float64), disparity[v, u].astype(np.float64))
    x, y, z, w = (q[i, 0] * pixel[0] + q[i, 1] * pixel[1] + q[i, 2] * pixel[2] + q[i, 3] for i in range(4))
    with np.errstate(invalid="ignore", divide="ignore"):
        xyz = np.column_stack([x / w, y / w, z / w])
    keep = (xyz[:, 2] >= config.min_range_m) & (xyz[:, 2] <= config.max_range_m)
    points[v[keep], u[keep]] = xyz[keep]
    valid = np.isfinite(points[..., 2])
    rotation = world_from_camera.rotation @ np.asarray(camera.r, dtype=np.float64).T
    points_world = np.full_like(points, np.nan)
    points_world[valid] = points[valid] @ rotation.T + world_from_camera.translation
    return points_world


def _tof_points_before(image, world_from_camera, config) -> FreePoints:
    """The ToF front-end as it was: flying pixels as before, camera-frame points, then world."""
    with np.errstate(invalid="ignore"):
        depth = image.depth
        in_range = np.isfinite(depth) & (depth >= config.min_range_m) & (depth <= config.max_range_m)
    mask = in_range & ~_flying_pixels_before(depth, config)
    points = world_from_camera.apply(depth_to_camera_points(depth, image.camera, mask))
    return FreePoints.make(points, config.weight, source="tof")


def _chromaticity_before(rgb: np.ndarray):
    """Skin chromaticity as it was: on the interleaved (H, W, 3) float image."""
    rgb = rgb.astype(np.float32)
    total = rgb[..., 0] + rgb[..., 1] + rgb[..., 2]
    return rgb[..., :2] / np.maximum(total, 1.0)[..., None], total / 3.0


def _flying_pixels_before(depth, config) -> np.ndarray:
    """The flying-pixel filter as it was: eight float64 neighbour differences of the padded image."""
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float64)
    height, width = z.shape
    padded = np.pad(z, 1, constant_values=np.nan)
    tolerance = np.maximum(config.edge_min_m, config.edge_relative * z)
    on_surface = np.zeros(z.shape, dtype=np.int32)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if dv == 0 and du == 0:
                continue
            neighbour = padded[1 + dv : 1 + dv + height, 1 + du : 1 + du + width]
            with np.errstate(invalid="ignore"):
                on_surface += np.abs(neighbour - z) <= tolerance
    return np.isfinite(z) & (on_surface < config.min_surface_neighbours)


if __name__ == "__main__":
    main()

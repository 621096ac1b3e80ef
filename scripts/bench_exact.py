"""Each compiled replacement of ``voodoo track``'s per-frame work against its numpy reference,
on the inputs of a real session, in one process: CPU ms per frame before and after, and the
ratio; every result checked equal to the reference's (the same numbers to the bit).

Run: ``.venv/bin/python scripts/bench_exact.py SESSION [--inputs fused] [--rounds 5]``. The
session is tracked once by ``pipeline.track_session`` (front-ends in this thread), and the
arguments of the replaced functions are kept for a sample of the frames; then each pair runs on
them in turn, reference and kernel alternating round by round, and the median round is
printed (CPU time of this thread: on a shared machine the steadier measure). Calls per frame
come from the tracking run. The pairs:

- stereo: the kept disparities, their world points and the depth image (``_kept_points``
  against ``_kept_disparities`` + ``_reproject`` + the image);
- skin: the depth edges (``_depth_edges`` against ``depth_edges_reference``); each region's
  stereo points (``limb_points``, in its own box, against an erosion of the whole image);
- tof: the valid mask (``valid_depth_mask`` against ``valid_depth_mask_reference``) and the
  world points (``world_points`` against ``_world_points``), the pixels the foreground grows
  through (``grow_candidates`` against ``grow_candidates_reference``);
- geometry: Horn's sums (``horn_sums`` against the sparse ``horn_sums_reference``; the body
  size's Horn step calls it every frame);
- evidence: the binning of points by direction (``_bins`` against ``bins_reference``), the
  posed model surface (``_posed_surface`` against ``posed_surface_reference``), which samples
  face a sensor (``_facing`` against ``facing_reference``), the limbs in and beyond the views
  (``limb_in_view`` against ``limb_in_view_reference``, the parts-out-of-view rule's);
- batch: the backward pass's body points near a posture (``foreground`` against the Open3D
  KD-tree built per posture that it replaced).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np

from voodoo_cli import pipeline
from voodoo_cli.config import load_config
from voodoo_cli.frontends import inputs as frontend_inputs
from voodoo_cli.frontends import background, skin, stereo, tof
from voodoo_cli.frontends.inputs import parse_inputs
from voodoo_cli.tracker import batch, evidence, geometry, kernels
from voodoo_cli.tracker import tracker as tracker_module
from voodoo_cli.tracker.loop import near_model_surface

#: Arguments kept per function: every how many-th call, at most how many.
KEEP_EVERY, KEEP_MAX = 5, 80


def _stereo_reference(disparity, d_far, d_near, q, m, to_world):
    flat = disparity.ravel()
    index = np.flatnonzero((flat >= d_far) & (flat <= d_near))  # _kept_disparities' test
    points, z = stereo._reproject(disparity, index, q, to_world)
    depth = np.full(disparity.size, np.nan)
    depth[index] = z
    return index, points, z, depth.reshape(disparity.shape)


def _limb_points_whole(observation, view, config):
    """limb_points as it was: a whole-image mask per label, its erosion, a pass over every point."""
    result = []
    size = 2 * config.erode_px + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    for label in skin.LABELS:
        item = observation.features.get(label)
        if item is None:
            continue
        inside = np.zeros(observation.components.shape, dtype=np.uint8)
        inside[item.pixels[:, 0], item.pixels[:, 1]] = 1
        if config.erode_px > 0:
            inside = cv2.erode(inside, kernel)
        points = view.points_in(inside.astype(bool))
        if len(points) == 0:
            continue
        median = np.median(points, axis=0)
        points = points[np.linalg.norm(points - median, axis=1) <= config.max_point_spread_m]
        result.append(skin.LimbPoints.make(skin.LIMB[label], points,
                                           config.limb_point_weight * item.confidence, source="skin3d"))
    return result


def _foreground_kdtree(posture, model, measurements, config) -> float:
    """batch.foreground as it was: the posed surface by einsum, an Open3D KD-tree on it."""
    if not posture.initialised or not measurements.body:
        return 0.0
    cap = config.loss_check_points
    points = evidence.thinned(np.concatenate([m.points for m in measurements.body]), cap)
    weights = evidence.thinned(np.concatenate([m.weights for m in measurements.body]), cap)
    rot = np.stack([posture.limb_poses[n].rotation for n in model.names])
    trans = np.stack([posture.limb_poses[n].translation for n in model.names])
    local, limb = model.surface_samples(config.kdtree_spacing)
    surface = np.einsum("mij,mj->mi", rot[limb], local) + trans[limb]
    errors = evidence.ErrorModel.of(config)
    near = near_model_surface(points, surface, errors.fit(errors.sigma(weights)))
    return float(weights[near].sum())


def _equal(a, b) -> bool:
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if hasattr(a, "points") and hasattr(a, "limb"):
        return a.limb == b.limb and _equal(a.points, b.points) and _equal(a.weights, b.weights)
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=np.asarray(a).dtype.kind == "f")


CONFIG = load_config(None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("session", type=Path)
    parser.add_argument("--inputs", default="fused")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    config = dataclasses.replace(CONFIG, frontends=dataclasses.replace(CONFIG.frontends, prefetch=False))
    kernels.warm_up()

    # (name, owner, attribute, reference taking the same arguments)
    pairs = [
        ("stereo: kept points", stereo, "_kept_points", _stereo_reference),
        ("skin: depth edges", skin, "_depth_edges", skin.depth_edges_reference),
        ("skin: limb points", frontend_inputs, "limb_points", _limb_points_whole),
        ("tof: valid mask", background, "valid_depth_mask", tof.valid_depth_mask_reference),
        ("tof: world points", tof, "world_points", tof._world_points),
        ("tof: grow candidates", background, "grow_candidates", background.grow_candidates_reference),
        ("geometry: Horn's sums", geometry, "horn_sums", geometry.horn_sums_reference),
        ("evidence: binning", evidence, "_bins", evidence.bins_reference),
        ("evidence: posed surface", evidence, "_posed_surface", evidence.posed_surface_reference),
        ("evidence: facing samples", evidence, "_facing", evidence.facing_reference),
        ("evidence: limbs in view", tracker_module, "limb_in_view", evidence.limb_in_view_reference),
        ("batch: foreground", batch, "foreground", _foreground_kdtree),
    ]
    calls: dict[str, int] = defaultdict(int)
    kept: dict[str, list] = defaultdict(list)
    originals = {}
    for name, owner, attribute, _ in pairs:
        function = getattr(owner, attribute)
        originals[name] = function

        def keeping(*a, _name=name, _function=function):
            calls[_name] += 1
            if calls[_name] % KEEP_EVERY == 0 and len(kept[_name]) < KEEP_MAX:
                kept[_name].append(a)
            return _function(*a)
        setattr(owner, attribute, keeping)
    with tempfile.TemporaryDirectory() as out:
        summary = pipeline.track_session(args.session, config, Path(out), parse_inputs(args.inputs))
    for name, owner, attribute, _ in pairs:
        setattr(owner, attribute, originals[name])
    frames = summary.frames
    print(f"{args.session.name}: {frames} frames, inputs {args.inputs}; {args.rounds} rounds, "
          f"every {KEEP_EVERY}th call kept (at most {KEEP_MAX})")
    print(f"  {'':24s} {'calls/frame':>11s} {'before ms':>10s} {'after ms':>9s} {'ratio':>6s}  equal"
          "   (per frame, median round)")
    for name, _, _, reference in pairs:
        samples = kept.get(name)
        if not samples:
            print(f"  {name:24s} not called")
            continue
        kernel = originals[name]
        equal = all(_equal(kernel(*a), reference(*a)) for a in samples)
        rounds = {"before": [], "after": []}
        for _ in range(args.rounds):
            for label, function in (("before", reference), ("after", kernel)):
                start = time.thread_time()
                for a in samples:
                    function(*a)
                rounds[label].append((time.thread_time() - start) / len(samples))
        per_frame = calls[name] / frames
        before = statistics.median(rounds["before"]) * per_frame * 1e3
        after = statistics.median(rounds["after"]) * per_frame * 1e3
        print(f"  {name:24s} {per_frame:11.2f} {before:10.3f} {after:9.3f} {before / after:6.1f}  {equal}")


if __name__ == "__main__":
    main()

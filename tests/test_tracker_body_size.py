"""Body-size estimation: a person unlike the model is measured while tracked."""

import dataclasses

import numpy as np
import pytest
from test_tracker_rendered import world_points

from voodoo_cli.config import Config
from voodoo_cli.motion.subjects import Subject, make_subjects
from voodoo_cli.synth import body
from voodoo_cli.tracker.body_size import BodySizeEstimator, dimensions_of, resized
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.measurements import FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel
from voodoo_cli.tracker.tracker import Tracker

generate = pytest.importorskip("voodoo_cli.synth.generate")


def true_dimensions(subject: Subject) -> dict[str, float]:
    """The estimator's dimensions (metres) of a generated subject, from its bone lengths."""
    bones = subject.bone_lengths()
    half_hip = subject.height_m * 0.050 * subject.hip_build
    half_shoulder = subject.height_m * 0.108 * subject.shoulder_build
    hip_drop = 0.30 * half_hip  # motion.BONE_DIRECTION: hips below the pelvis centre
    torso = bones["vc7"] + hip_drop
    arm = bones["l_elbow"] + bones["l_wrist"] + subject.hand_length_m
    leg = bones["l_knee"] + bones["l_ankle"] + subject.ankle_height_m
    s = subject.height_m / body._REFERENCE_HEIGHT
    w = s * subject.build
    out = {
        "torso_length": torso,
        "head_length": bones["skullbase"] + bones["skull_vertex"],
        "shoulder_width": half_shoulder,
        "shoulder_height": torso - 0.20 * half_shoulder,  # shoulders below vc7
        "hip_width": half_hip,
        "arm_length": arm,
        "upper_arm": bones["l_elbow"],
        "leg_length": leg,
        "upper_leg": bones["l_knee"],
    }
    # semi-axes (forward, sideways) of the body mesh at each limb's joint end, the head's at
    # both ends (neck, skull), the torso's mean between the hips and vc7
    for section, kind in (("upper_arm", "upper_arm"), ("lower_arm", "forearm"),
                          ("upper_leg", "thigh"), ("lower_leg", "shin")):
        (ra, rb), _ = body._LIMB_RADII[kind]
        out[f"{section}_a0"], out[f"{section}_b0"] = ra * w, rb * w
    (na, nb), _ = body._LIMB_RADII["neck"]
    out["head_a0"], out["head_b0"] = na * w, nb * w
    out["head_a1"], out["head_b1"] = body._HEAD[0] * s, body._HEAD[1] * s
    rows = [(t, hd, hw) for t, hd, hw, _ in body._TORSO_PROFILE if 0.0 <= t <= 1.0]
    f = [body._torso_width_factor(subject, t) for t, _, _ in rows]
    out["torso_a"] = float(np.mean([hd * s * np.sqrt(k * subject.build)
                                    for (_, hd, _), k in zip(rows, f)]))
    out["torso_b"] = float(np.mean([hw * s * k for (_, _, hw), k in zip(rows, f)]))
    return out


def estimated_dimensions(model: BodyModel) -> dict[str, float]:
    dims = dict(dimensions_of(model))
    dims["shoulder_height"] = float(model.placement_translation[model.index["l_upper_arm"]][2])
    dims["upper_arm"] = dims["arm_length"] * dims["upper_arm_share"]
    dims["upper_leg"] = dims["leg_length"] * dims["upper_leg_share"]
    ix = model.index
    for section in ("upper_arm", "lower_arm", "upper_leg", "lower_leg"):
        i = ix[f"l_{section}"]
        dims[f"{section}_a0"], dims[f"{section}_b0"] = model.a0[i], model.b0[i]
    i = ix["head"]
    dims["head_a0"], dims["head_b0"] = model.a0[i], model.b0[i]
    dims["head_a1"], dims["head_b1"] = model.a1[i], model.b1[i]
    dims["torso_a"] = 0.5 * (model.a0[0] + model.a1[0])
    dims["torso_b"] = 0.5 * (model.b0[0] + model.b1[0])
    return dims


def test_dimensions_of_a_resized_model_are_the_dimensions_asked_for():
    model = BodyModel.from_config(Config().model).scaled(1.1)
    dims = dimensions_of(model)
    wanted = {k: v * (1.1 if k.endswith(("_width", "_length")) else 1.0) for k, v in dims.items()}
    wanted["shoulder_width"] = dims["shoulder_width"] * 0.9
    wanted["upper_leg_share"] = dims["upper_leg_share"] * 1.05
    changed = resized(model, wanted)
    got = dimensions_of(changed)
    for k in wanted:
        assert got[k] == pytest.approx(wanted[k], rel=1e-9), k
    # the joints stay joined: every band's two ends coincide at rest
    rot, trans = changed.standing_poses((0.0, 0.0), 0.0)
    assert np.max(Bands.of(changed).gaps(rot, trans)) < 1e-12
    # the shoulders' points on the torso moved with the arms
    torso = changed.limbs[0]
    arm = changed.limbs[changed.index["l_upper_arm"]]
    np.testing.assert_allclose(torso.points["l_shoulder"], arm.placement.translation)
    np.testing.assert_allclose(torso.points["r_shoulder"], arm.placement.translation * [1, -1, 1])


#: A person 15 % off the model's proportions: a long torso on short legs, long arms, broad
#: shoulders, narrow hips (subject 4 of the cast, 1.73 m, the model's own height).
ODD = dataclasses.replace(make_subjects(10)[4], build=1.0, trunk=1.15, arm=1.15, shoulders=1.15,
                          hips=0.87)


#: The estimator with each limb settled on its own data (body_size.data_poses) before it is
#: measured: a trimmed ICP of 12 steps.
SETTLED = {"data_iterations": 12, "data_trim": 0.025}


def track_subject(subject: Subject, movement: str, seconds: float, enabled: bool = True,
                  **body_size):
    original = generate.make_subjects
    generate.make_subjects = lambda n, seed=0, varied=True: [subject] * n
    try:
        frames = generate.synthetic_frames(movement, 0, seed=0, times_s=np.arange(
            int(seconds * 20)) / 20)
        config = Config()
        config.tracker.body_size.enabled = enabled
        for key, value in body_size.items():
            setattr(config.tracker.body_size, key, value)
        tracker = Tracker(config)
        for rendered in frames:
            frame = rendered.frame
            origin = frame.world_from_camera[frame.depth.frame_id].translation
            tracker.step(Measurements(frame.stamp, [FreePoints.make(world_points(frame),
                                                                   source="tof")],
                                      viewpoints={"tof": origin}))
    finally:
        generate.make_subjects = original
    return tracker


def test_a_person_15_percent_off_the_model_is_measured_within_2_cm_after_2_s():
    """The issue's known answer, with each limb settled on its own data before it is measured
    (SETTLED; the default measures one step from the fit, which creeps towards the person by
    part of the gap per frame): after 2 s of waving every length and spacing within 2 cm. The
    semi-axes stay the prior's (not estimated): for this person they are within 2 cm too."""
    truth = true_dimensions(ODD)
    prior = estimated_dimensions(track_subject(ODD, "wave", 0.1, enabled=False).model)
    tracker = track_subject(ODD, "wave", 2.0, **SETTLED)
    got = estimated_dimensions(tracker.model)
    print("dimension        truth   prior  estimate (m)")
    for k in truth:
        print(f"{k:16s} {truth[k]:.3f}  {prior[k]:.3f}  {got[k]:.3f}")
    before = {k: abs(prior[k] - truth[k]) for k in truth}
    after = {k: abs(got[k] - truth[k]) for k in truth}
    assert max(before.values()) > 0.07  # the prior is well off
    assert sum(v > 0.02 for v in before.values()) >= 6
    for k in truth:
        assert after[k] < 0.02, k
    # the crown's height is measured, the split at vc7 is not: torso and head keep the prior's
    # proportion
    assert got["torso_length"] / got["head_length"] == pytest.approx(
        prior["torso_length"] / prior["head_length"], rel=1e-3)


def test_the_default_moves_every_length_towards_the_person():
    """The default (one least-squares step from the fit): the dimensions a wave shows move
    towards the truth within 2 s, none away from it."""
    truth = true_dimensions(ODD)
    prior = estimated_dimensions(track_subject(ODD, "wave", 0.1, enabled=False).model)
    got = estimated_dimensions(track_subject(ODD, "wave", 2.0).model)
    for k in ("torso_length", "head_length", "shoulder_height", "arm_length", "leg_length",
              "upper_arm", "upper_leg"):
        assert abs(got[k] - truth[k]) < 0.8 * abs(prior[k] - truth[k]), k


def test_quantile_and_median_are_numpys_to_the_bit():
    """The estimator's own quantile and median give exactly numpy's numbers (ties, one value,
    sizes odd and even, quantiles at and between the sorted values)."""
    from voodoo_cli.tracker.body_size import median, quantile
    rng = np.random.default_rng(4)
    for n in [*range(1, 40), 97, 500]:
        for values in (rng.normal(size=n), rng.integers(0, 4, n).astype(float)):
            for q in (0.0, 0.05, 0.5, 0.95, 0.98, 1.0, 1.0 / 3.0):
                assert quantile(values, q) == float(np.quantile(values, q))
            assert median(list(values[:9])) == float(np.median(values[:9]))
    assert np.isnan(quantile(np.array([1.0, np.nan]), 0.5))


def test_the_end_of_evenly_spread_data_is_where_they_end_not_their_quantile():
    """Points evenly along [0.1, 0.5] m end at 0.5 m; their 98th percentile is 8 mm short. Of
    random draws and with a stray point the end stays within a few mm."""
    from voodoo_cli.tracker.body_size import END_QUANTILE, data_end, quantile
    z = np.linspace(0.1, 0.5, 401)
    assert quantile(z, END_QUANTILE) == pytest.approx(0.492)
    assert data_end(z) == pytest.approx(0.5, abs=1e-12)
    rng = np.random.default_rng(2)
    for n in (60, 200, 1000):  # random draws: the end's error at most half the quantile's
        draws = [rng.uniform(0.1, 0.5, n) for _ in range(200)]
        end = np.median([data_end(z) for z in draws])
        percentile = np.median([quantile(z, END_QUANTILE) for z in draws])
        assert abs(end - 0.5) < 0.5 * (0.5 - percentile) and abs(end - 0.5) < 0.006, n
    assert data_end(np.append(z, 3.0)) == pytest.approx(0.5, abs=0.003)  # a stray point



def test_a_hand_below_the_view_is_no_shorter_arm():
    """A person 1 m from a sensor 1.3 m high: the view ends at 0.96 m there, between the
    elbows (1.07 m) and the wrists (0.82 m). The lower arms' data end at the image border,
    where the sensor sees nothing past them: that is no end of the arm, and after 2 s the
    arm's length is the person's (the model's own: the body is drawn from it), within 1 cm.
    Read as the arm's end, it shrank the arm by a third of the unseen part."""
    from test_tracker_scene import ellipsoid_body, tof_cloud
    from test_tracker_start import box, floor, measured, person

    from voodoo_cli.tracker.initialise import Start

    model, rot, trans = person(xy=(0.0, 1.0))
    camera = np.array([0.0, 0.0, 1.3])
    mesh = ellipsoid_body(model, rot, trans) + floor() + box((6.0, 0.05, 2.6), (-3.0, 2.5, 0.0))
    tracker = Tracker(Config())
    tracker.start(Start(model, rot, trans))
    rng = np.random.default_rng(0)
    for k in range(30):
        cloud = tof_cloud(mesh, rng, camera=camera)
        assert cloud[np.abs(cloud[:, 1] - 1.0) < 0.3, 2].min() > 0.9  # the hands are below it
        tracker.step(measured(cloud, k / 15, camera))
    truth = dimensions_of(model.scaled(1.0))["arm_length"]
    got = tracker.body_size.estimate()["arm_length"]
    print("arm length truth", truth, "estimate", got)
    assert abs(got - truth) < 0.01


def _crown_samples(distance: float, frames: int = 20, height: float = 1.3):
    """A still model-shaped person ``distance`` m in front of a sensor ``height`` m high, looking
    level (its view spans 0.34 m up and down per metre ahead; a wall 1.5 m
    behind them), tracked ``frames`` frames: the tracker, how many frames gave a crown sample
    and how many a leg sample, the model's own dimensions and the last cloud."""
    from test_tracker_scene import ellipsoid_body, tof_cloud
    from test_tracker_start import box, floor, measured, person

    from voodoo_cli.tracker import body_size
    from voodoo_cli.tracker.initialise import Start

    model, rot, trans = person(xy=(0.0, distance))
    camera = np.array([0.0, 0.0, height])
    mesh = (ellipsoid_body(model, rot, trans) + floor()
            + box((6.0, 0.05, 2.6), (-3.0, distance + 1.5, 0.0)))
    tracker = Tracker(Config())
    tracker.start(Start(model, rot, trans))
    counted = {"crown": 0, "leg": 0}
    original = body_size.BodySizeEstimator._samples

    def samples(self, *args, **kwargs):
        out = original(self, *args, **kwargs)
        counted["crown"] += "torso_length" in out
        counted["leg"] += "leg_length" in out
        return out

    rng = np.random.default_rng(0)
    try:
        body_size.BodySizeEstimator._samples = samples
        for k in range(frames):
            cloud = tof_cloud(mesh, rng, camera=camera)
            tracker.step(measured(cloud, k / 15, camera))
    finally:
        body_size.BodySizeEstimator._samples = original
    return tracker, counted, dimensions_of(model.scaled(1.0)), cloud


def test_a_head_cut_by_the_view_top_does_not_shrink_the_body():
    """1 m from the sensor the view's top edge (1.64 m there) cuts the head, whose crown is
    above 1.7 m: its data end at the edge, 0.1 m short of the crown. That is no crown, and no
    frame gives a crown sample: torso and head keep their lengths. Read as the crown, it
    shrank them by 12 cm together (torso 7.6, head 4.2) in 20 frames."""
    tracker, counted, truth, cloud = _crown_samples(1.0)
    assert cloud[np.abs(cloud[:, 1] - 1.0) < 0.3, 2].max() < 1.66  # the head is cut
    got = tracker.body_size.estimate()
    assert counted["crown"] == 0
    for name in ("torso_length", "head_length"):
        assert got[name] == pytest.approx(truth[name], abs=1e-9), name


def test_without_the_crown_in_view_the_floor_measures_no_leg():
    """The fit's hip height is the crown's less torso and head: with the head cut by the view
    (a sensor 0.8 m high, the person 2.5 m away: the view spans the floor to 1.65 m there)
    nothing but the legs holds it, and no frame takes the sole's height above the floor for
    the leg's length (it would measure the model's own leg, or drift with the fit); the leg
    keeps its length. Without that rule each frame took it. With the crown and the feet in
    view (1.3 m high, 4 m away) the standing legs are measured."""
    tracker, counted, truth, cloud = _crown_samples(2.5, frames=10, height=0.8)
    person = cloud[np.abs(cloud[:, 1] - 2.5) < 0.3]
    assert person[:, 2].max() < 1.67 and person[:, 2].min() < 0.1  # the head cut, the feet seen
    assert counted["crown"] == 0 and counted["leg"] == 0
    assert tracker.body_size.estimate()["leg_length"] == pytest.approx(truth["leg_length"],
                                                                       abs=1e-9)
    _, counted, _, _ = _crown_samples(4.0, frames=10)
    assert counted["leg"] >= 8


def test_a_crown_below_the_view_top_is_measured():
    """2 m from the sensor the head is in view, the wall seen above it: every tracked frame
    gives a crown sample (the person is the model's own body, inflated: torso and head come
    out no shorter)."""
    tracker, counted, truth, _ = _crown_samples(2.0, frames=10)
    got = tracker.body_size.estimate()
    assert counted["crown"] >= 8
    assert got["torso_length"] + got["head_length"] > truth["torso_length"] + truth["head_length"] - 0.01

"""Known answers for limb-level loss and recovery (``tracker.recovery``): an arm left where the
person's arm is not is re-seated on the arm's data; a correct track is left alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from test_tracker_scene import (CAMERA, background, ellipsoid_body, posed, tof_cloud,
                                true_points)
from voodoo_cli.config import Config
from voodoo_cli.tracker.evidence import RangeImage, limb_in_view
from voodoo_cli.tracker.initialise import Start
from voodoo_cli.tracker.loop import FrameInput, fit_frame
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints, LineRelations, Measurements
from voodoo_cli.tracker import tracker as tracker_module
from voodoo_cli.tracker.recovery import (chain_postures, chains, check_chain, needed_gain,
                                         face_angle_on_head, face_confirms_facing,
                                         faces_away_from_face, surface_distances, truncated,
                                         turned_round)
from voodoo_cli.tracker.tracker import Tracker

ARM_OUT = {"l_upper_arm": (1.47, 0.0, 0.0)}  # the left arm raised sideways, level


def _tracker(**settings) -> Tracker:
    config = Config()
    config.tracker.initialisation = "config"
    for key, value in settings.items():
        setattr(config.tracker, key, value)
    return Tracker(config)


def _frames(model, bends, frames: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, bends)
    body = ellipsoid_body(model, rot, trans)
    for k in range(frames):
        cloud = tof_cloud(body + background(), rng)
        yield Measurements(stamp=k / 15, free=[FreePoints.make(cloud, source="tof")],
                           viewpoints={"tof": CAMERA})
    return


def _track(bends, start_bends, frames: int, **settings):
    """Track a person standing still in ``bends`` from a model started in ``start_bends``;
    the wrist errors (m) of every frame and the final tracker."""
    tracker = _tracker(**settings)
    model = tracker.model
    tracker.start(Start(model, *posed(model, (0.0, 3.0), -np.pi / 2, start_bends)))
    truth = true_points(model, *posed(model, (0.0, 3.0), -np.pi / 2, bends))
    errors = []
    for measurements in _frames(model, bends, frames):
        posture = tracker.step(measurements)
        errors.append({j: float(np.linalg.norm(posture.joints[j] - truth[j]))
                       for j in ("l_wrist", "l_elbow", "r_wrist", "vc7")})
    return errors, tracker


def test_chains_are_the_arms_and_legs():
    model = _tracker().model
    names = [tuple(np.array(model.names)[c]) for c in chains(model)]
    assert names == [("l_upper_arm", "l_lower_arm"), ("r_upper_arm", "r_lower_arm"),
                     ("l_upper_leg", "l_lower_leg"), ("r_upper_leg", "r_lower_leg")]


def test_truncated_cost_counts_unexplained_points_as_one():
    np.testing.assert_allclose(truncated(np.array([0.0, 0.05, 0.1, 3.0]), 0.1), [0, 0.25, 1, 1])


def test_an_arm_left_down_explains_nothing_while_its_data_lie_within_reach():
    tracker = _tracker()
    model = tracker.model
    truth = posed(model, (0.0, 3.0), -np.pi / 2, ARM_OUT)
    wrong = posed(model, (0.0, 3.0), -np.pi / 2, {})
    points = true_points(model, *truth)
    # points on the raised arm's axis only: the model at rest leaves all of them unexplained
    arm = np.linspace(points["l_shoulder"], points["l_wrist"], 20)[4:]
    arm_chain = chains(model)[0]
    d = surface_distances(model, *wrong, arm)
    check = check_chain(model, *wrong, d, arm, np.ones(len(arm)), arm_chain, 0.1)
    assert check.explains < 1.0  # near the shoulder the hanging arm brushes one or two
    assert check.unexplained >= len(arm) - 2 and check.unexplained > 10 * check.explains
    # one of the trial postures is the raised one, another points at the data: both on it
    trials = chain_postures(model, *wrong, arm_chain, check.toward)
    for r, t in (trials[1], trials[-1]):
        on = truncated(surface_distances(model, r, t, arm).min(axis=0), 0.1).mean()
        assert on < 0.5


@pytest.mark.parametrize("recovery", [True, False])
def test_an_arm_driven_off_its_data_is_reseated_within_a_few_frames(recovery):
    """The person holds the left arm out sideways; the model starts with it hanging, 0.6 m
    from its data (the wrist). With recovery the arm is back on its data within 8 frames;
    without it, it never is (the negative control: the test can fail)."""
    errors, tracker = _track(ARM_OUT, {}, 12, limb_recovery=recovery)
    assert errors[0]["l_wrist"] > 0.5
    if recovery:
        assert min(e["l_wrist"] for e in errors[:8]) < 0.08
        assert errors[-1]["l_wrist"] < 0.08 and errors[-1]["l_elbow"] < 0.08
        assert errors[-1]["r_wrist"] < 0.08 and errors[-1]["vc7"] < 0.05
    else:
        assert errors[-1]["l_wrist"] > 0.4


def test_a_right_track_is_left_alone():
    """Started right, the recovery never changes a thing: the tracks with and without it are
    the same."""
    with_recovery, _ = _track(ARM_OUT, ARM_OUT, 8, limb_recovery=True)
    without, _ = _track(ARM_OUT, ARM_OUT, 8, limb_recovery=False)
    for a, b in zip(with_recovery, without):
        for joint in a:
            assert a[joint] == pytest.approx(b[joint], abs=1e-9)


# --- front and back ---------------------------------------------------------------------------
def _face_ray(model, rot, trans, weight=30.0):
    face = true_points(model, rot, trans)["sellion"]
    return LineRelations.make(["sellion"], [CAMERA], [(face - CAMERA) / np.linalg.norm(face - CAMERA)],
                              weight, source="skin2d")


def test_a_face_on_the_back_of_the_head_is_told():
    model = _tracker().model
    facing = posed(model, (0.0, 3.0), -np.pi / 2, {})
    ray = [_face_ray(model, *facing)]
    assert not faces_away_from_face(model, *facing, ray, 15.0)
    assert faces_away_from_face(model, *turned_round(model, *facing), ray, 15.0)
    sideways = posed(model, (0.0, 3.0), -np.pi / 2 + np.radians(100), {})
    assert not faces_away_from_face(model, *sideways, ray, 15.0)  # a face seen from the side
    assert not faces_away_from_face(model, *turned_round(model, *facing), ray, 40.0)  # not sure
    assert not faces_away_from_face(model, *turned_round(model, *facing), [], 15.0)


def test_a_face_seen_squarely_on_the_models_face_confirms_its_facing():
    model = _tracker().model
    facing = posed(model, (0.0, 3.0), -np.pi / 2, {})
    ray = [_face_ray(model, *facing)]
    assert face_confirms_facing(model, *facing, ray, 15.0)
    assert not face_confirms_facing(model, *turned_round(model, *facing), ray, 15.0)
    sideways = posed(model, (0.0, 3.0), -np.pi / 2 + np.radians(80), {})
    assert not face_confirms_facing(model, *sideways, ray, 15.0)  # seen from the side: unsure
    assert not face_confirms_facing(model, *facing, ray, 40.0)  # not confident enough


def test_where_the_face_ray_meets_the_head():
    """The ray to the face point meets the head at its face (0 degrees); the same ray meets
    the turned-round model's head at its back (180); a ray grazing the head's side at 90."""
    model = _tracker().model
    facing = posed(model, (0.0, 3.0), -np.pi / 2, {})
    face = true_points(model, *facing)["sellion"]
    direction = (face - CAMERA) / np.linalg.norm(face - CAMERA)
    assert face_angle_on_head(model, *facing, CAMERA, direction) < 10.0
    assert face_angle_on_head(model, *turned_round(model, *facing), CAMERA, direction) > 170.0
    sideways = posed(model, (0.0, 3.0), 0.0, {})  # facing along +x, its left side to the camera
    assert 80.0 < face_angle_on_head(model, *sideways, CAMERA, direction) < 100.0


def _nape_ray(model, rot, trans):
    """The ray to the skin of the back of the neck, below the hair (what a skin-colour
    tracker labels the face when the person's back is turned)."""
    h = model.index["head"]
    nape = rot[h] @ np.array([-model.a0[h], 0.0, 0.3 * model.length[h]]) + trans[h]
    return LineRelations.make(["sellion"], [CAMERA], [(nape - CAMERA) / np.linalg.norm(nape - CAMERA)],
                              30.0, source="skin2d")


def _turning_away(tracker, frames: int):
    """A person facing the sensor turns their back to it over ``frames`` frames and stays;
    the skin-colour face ray goes to the face while it faces the sensor, to the nape after.
    The torso's facing (1: toward the sensor) of the last frame."""
    model = tracker.model
    tracker.start(Start(model, *posed(model, (0.0, 3.0), -np.pi / 2, {})))
    rng = np.random.default_rng(0)
    for k in range(frames + 6):
        yaw = -np.pi / 2 + np.pi * min(1.0, k / frames)
        rot, trans = posed(model, (0.0, 3.0), yaw, {})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + background(), rng)
        ray = _face_ray(model, rot, trans) if np.cos(yaw + np.pi / 2) > 0 else _nape_ray(model, rot, trans)
        tracker.step(Measurements(stamp=k / 15, free=[FreePoints.make(cloud, source="tof")],
                                  line_relations=[ray], viewpoints={"tof": CAMERA}))
    to_camera = CAMERA[:2] - tracker.translation[0][:2]
    return float(tracker.rotation[0][:2, 0] @ to_camera / np.linalg.norm(to_camera))


@pytest.mark.parametrize("confirmation", [True, False])
def test_the_nape_seen_when_the_person_turns_away_does_not_turn_the_model(confirmation, monkeypatch):
    """The face seen squarely at the start confirms the model's facing; the model then follows
    the turn, and the nape's skin on the back of its head does not turn it round. Without the
    confirmation (the rule as it was) the nape turns the model round to face the sensor."""
    if not confirmation:
        monkeypatch.setattr(tracker_module, "face_confirms_facing", lambda *a: False)
    facing = _turning_away(_tracker(facing_trial_frames=0), 14)
    if confirmation:
        assert facing < -0.8
    else:
        assert facing > 0.8


def test_turned_round_covers_the_same_space_with_left_and_right_swapped():
    model = _tracker().model
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, ARM_OUT)
    r, t = turned_round(model, rot, trans)
    points = true_points(model, rot, trans)
    swapped = true_points(model, r, t)
    np.testing.assert_allclose(swapped["r_wrist"], points["l_wrist"], atol=1e-9)
    np.testing.assert_allclose(swapped["vc7"], points["vc7"], atol=1e-9)
    np.testing.assert_allclose(r[0][:, 0], -rot[0][:, 0], atol=1e-9)  # facing the other way


@pytest.mark.parametrize("with_face", [True, False])
def test_a_model_started_facing_away_turns_to_the_face(with_face):
    """The person faces the sensor holding the left arm out; the model starts turned round
    (its right arm on the person's left arm, its face on the back of the head). With the face
    ray it faces the sensor after one frame and its left wrist is on the person's; without
    (depth alone, standing straight: nothing tells front from back) it stays turned."""
    tracker = _tracker(facing_trial_frames=0)  # the face alone, not the depth trial
    model = tracker.model
    truth_poses = posed(model, (0.0, 3.0), -np.pi / 2, ARM_OUT)
    truth = true_points(model, *truth_poses)
    tracker.start(Start(model, *turned_round(model, *truth_poses)))
    lines = [_face_ray(model, *truth_poses)] if with_face else []
    for measurements in _frames(model, ARM_OUT, 4):
        posture = tracker.step(dataclasses.replace(measurements, line_relations=lines))
    error = float(np.linalg.norm(posture.joints["l_wrist"] - truth["l_wrist"]))
    to_camera = CAMERA[:2] - tracker.translation[0][:2]
    facing = float(tracker.rotation[0][:2, 0] @ to_camera / np.linalg.norm(to_camera))
    if with_face:
        assert facing > 0.9 and error < 0.08
    else:
        assert facing < -0.9 and error > 0.5


def _squatting(tracker, frames: int):
    """A person going down into a squat over ``frames`` frames, facing the sensor; the model
    starts standing turned round. The torso's facing (1: toward the sensor) of every frame."""
    model = tracker.model
    squat = {"l_upper_leg": (0.0, 1.2, 0.0), "r_upper_leg": (0.0, 1.2, 0.0),
             "l_lower_leg": (0.0, -1.6, 0.0), "r_lower_leg": (0.0, -1.6, 0.0),
             "l_upper_arm": (0.0, 1.2, 0.0), "r_upper_arm": (0.0, 1.2, 0.0)}
    tracker.start(Start(model, *turned_round(model, *posed(model, (0.0, 3.0), -np.pi / 2, {}))))
    rng = np.random.default_rng(0)
    facing = []
    for k in range(frames):
        f = min(1.0, (k + 1) / (frames - 2))
        rot, trans = posed(model, (0.0, 3.0), -np.pi / 2,
                           {n: tuple(f * np.asarray(v)) for n, v in squat.items()})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + background(), rng)
        tracker.step(Measurements(stamp=k / 15, free=[FreePoints.make(cloud, source="tof")],
                                  viewpoints={"tof": CAMERA}))
        to_camera = CAMERA[:2] - tracker.translation[0][:2]
        facing.append(float(tracker.rotation[0][:2, 0] @ to_camera / np.linalg.norm(to_camera)))
    return facing


@pytest.mark.parametrize("trial", [3, 0])
def test_depth_alone_turns_a_squatting_model_round(trial):
    """Knees bend forward only: going down into a squat, the person is fitted by the model
    turned round only with its knees and hips bent past their ranges (or off the data). The
    depth trial (no face) turns it round within the squat; without the trial it stays turned."""
    facing = _squatting(_tracker(facing_trial_frames=trial), 16)

    if trial:
        assert facing[-1] > 0.9
    else:
        assert facing[-1] < -0.9


# --- parts out of view ------------------------------------------------------------------------
def _kept_at_rest(tracker, truth_poses, fitted, camera):
    """The ToF frame of the model at ``truth_poses`` (rot, trans) in front of a background, seen
    from ``camera`` (3,), stepped once from the truth (the frame's views); then a fit of that
    frame from the poses ``fitted`` as ``_rest_out_of_view`` leaves it (its LoopResult)."""
    model = tracker.model
    cloud = tof_cloud(ellipsoid_body(model, *truth_poses) + background(),
                      np.random.default_rng(0), camera=camera)
    measurements = Measurements(stamp=0.0, free=[FreePoints.make(cloud, source="tof")],
                                viewpoints={"tof": camera})
    tracker.start(Start(model, *truth_poses))
    tracker.step(measurements)
    fit = fit_frame(model, tracker._bands, *fitted, FrameInput.gather(measurements, model),
                    tracker.config)
    return tracker._rest_out_of_view(measurements, dataclasses.replace(
        fit, rotation=fitted[0], translation=fitted[1]))



def _assert_at_rest_or_kept(kept, part, rest, fitted, out_of_view):
    """Limb ``part`` of the LoopResult ``kept`` is back at its ``rest`` poses (rot, trans) where
    its rest lies ``out_of_view``; else every limb keeps the ``fitted`` rotations exactly."""
    if out_of_view:
        np.testing.assert_allclose(kept.rotation[part], rest[0][part], atol=1e-9)
        np.testing.assert_allclose(kept.translation[part], rest[1][part], atol=1e-9)
    else:
        np.testing.assert_allclose(kept.rotation, fitted[0], atol=0)

@pytest.mark.parametrize("camera_z", [0.4, 1.2])
def test_a_head_above_the_view_is_held_at_rest_on_the_torso(camera_z):
    """A fit that left the head bent down onto the chest: where the camera is low enough
    that the head's rest on the torso lies above its view (and the bent head explains no
    data of its own), the head goes back to rest on the torso; where the camera sees the
    head, the data decide and the fit is left as it is."""
    camera = np.array([0.0, 0.0, camera_z])
    tracker = _tracker()
    model = tracker.model
    truth_poses = posed(model, (0.0, 3.0), -np.pi / 2, {})
    truth = true_points(model, *truth_poses)
    head_out = truth["vc7"][2] > camera[2] + 2.9 * 62 / 181  # above the view's top edge
    assert head_out == (camera_z < 1.0)
    bent = posed(model, (0.0, 3.0), -np.pi / 2, {"head": (0.0, 1.0, 0.0)})
    kept = _kept_at_rest(tracker, truth_poses, bent, camera)
    _assert_at_rest_or_kept(kept, model.index["head"], truth_poses, bent, head_out)


def test_limb_in_view_tells_inside_above_and_beside_the_view():
    """A wall 4 m in front of a sensor seen over +-0.3 rad in azimuth and elevation, thinned
    (empty bins between its points): the model standing in front of it inside, raised above
    the view, and moved beside it."""
    origin = np.array([0.0, 0.0, 1.0])
    az, el = np.meshgrid(np.linspace(-0.3, 0.3, 40), np.linspace(-0.3, 0.3, 40))
    direction = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    wall = origin + (4.0 / direction[..., 0:1]) * direction  # the plane x = 4
    view = RangeImage.of(wall.reshape(-1, 3), origin, 0.01)
    model = _tracker().model
    inside = posed(model, (3.0, 0.0), np.pi, {})  # at 3 m facing the sensor, 1.7 m tall
    seen, beyond, facing = limb_in_view(model, *inside, [view], 0.05)
    torso = model.index["torso"]
    assert seen[torso] == facing[torso] > 10 and beyond[torso] == 0
    lifted = (inside[0], inside[1] + np.array([0.0, 0.0, 1.5]))  # above the view's top edge
    seen, beyond, facing = limb_in_view(model, *lifted, [view], 0.05)
    assert seen[torso] == 0 and beyond[torso] == facing[torso]
    aside = (inside[0], inside[1] + np.array([0.0, 2.5, 0.0]))  # beside it: neither
    seen, beyond, facing = limb_in_view(model, *aside, [view], 0.05)
    assert seen[torso] == 0 and beyond[torso] == 0


def test_a_trial_must_gain_at_least_what_holds_a_limb():
    """A person the background took in leaves a few dozen body points: a share of them is a
    point or less, and no chain is re-seated or model turned round for that (the floor is
    ``lost_min_weight``, what holds a limb: a chain re-seated on less would count as unheld
    there); where the person has thousands of points the share decides. Seen as 120 body
    points, the raised arm's data gain a trial more than 3 % of them (the share alone
    re-seated it) but less than a limb's hold: the arm is left where it is."""
    config = Config().tracker
    assert needed_gain(config.limb_recovery_min_gain, 28.0, config) == config.lost_min_weight
    assert needed_gain(config.limb_recovery_min_gain, 2000.0, config) == pytest.approx(
        config.limb_recovery_min_gain * 2000.0)
    tracker = _tracker()
    model = tracker.model
    tracker.start(Start(model, *posed(model, (0.0, 3.0), -np.pi / 2, {})))
    truth = true_points(model, *posed(model, (0.0, 3.0), -np.pi / 2, ARM_OUT))
    rng = np.random.default_rng(1)
    for measurements in _frames(model, ARM_OUT, 6):
        few = measurements.free[0].points
        few = few[rng.choice(len(few), 120, replace=False)]
        measurements.body.append(BodyPoints.make(few, source="tof"))
        measurements.free.clear()
        posture = tracker.step(measurements)
    assert np.linalg.norm(posture.joints["l_wrist"] - truth["l_wrist"]) > 0.4


@pytest.mark.parametrize("camera", [(0.0, 2.0, 1.45), (0.0, 0.0, 1.2)])
def test_a_forearm_below_the_view_is_held_at_rest_on_its_upper_arm(camera):
    """A fit that left the left forearm folded up in front of the upper arm: where the
    sensor, close and high, sees the upper arm but not where the straight forearm would hang
    (below the view), and the folded forearm explains no data of its own, it goes back to rest
    on the upper arm as fitted; where the sensor sees the whole person, the data decide."""
    camera = np.array(camera)
    tracker = _tracker()
    model = tracker.model
    truth_poses = posed(model, (0.0, 3.0), -np.pi / 2, {})
    truth = true_points(model, *truth_poses)
    below = truth["l_wrist"][2] < camera[2] - (3.0 - camera[1]) * 62 / 181
    assert below == (camera[1] > 1.0)
    folded = posed(model, (0.0, 3.0), -np.pi / 2, {"l_lower_arm": (0.0, 2.2, 0.0)})
    kept = _kept_at_rest(tracker, truth_poses, folded, camera)
    _assert_at_rest_or_kept(kept, model.index["l_lower_arm"], truth_poses, folded, below)


def test_two_forearms_on_the_same_data_are_neither_put_at_rest():
    """Hands together in front of the body (a clap): each forearm explains nothing the other
    does not, but both lie on data their own chains and the torso leave unexplained. With the
    hanging rest below the view (the close, high sensor of the test above), neither is put at
    rest."""
    camera = np.array([0.0, 2.0, 1.25])
    tracker = _tracker()
    model = tracker.model
    left, right = model.index["l_lower_arm"], model.index["r_lower_arm"]
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, {"l_lower_arm": (0.0, 1.6, 0.0)})
    rot[right], trans[right] = rot[left].copy(), trans[left].copy()  # the hands together
    cloud = tof_cloud(ellipsoid_body(model, rot, trans) + background(),
                      np.random.default_rng(0), camera=camera)
    measurements = Measurements(stamp=0.0, free=[FreePoints.make(cloud, source="tof")],
                                viewpoints={"tof": camera})
    tracker.start(Start(model, rot, trans))
    tracker.step(measurements)  # the frame's views
    fit = fit_frame(model, tracker._bands, rot, trans, FrameInput.gather(measurements, model),
                    tracker.config)
    kept = tracker._rest_out_of_view(measurements, dataclasses.replace(
        fit, rotation=rot, translation=trans))
    np.testing.assert_allclose(kept.rotation[[left, right]], rot[[left, right]], atol=0)


# --- a lost limb found again ------------------------------------------------------------------
ARM_UP = {"l_upper_arm": (2.8, 0.0, 0.0)}  # the left arm raised straight up


def _arm_raised_out_of_view(frames: int, truth_bends, **settings):
    """A close, high sensor (1 m in front, the view's top edge at about 1.6 m there) and a
    model started with the left arm raised above that view while the person's arm is in
    ``truth_bends``: the wrist errors (m) of every frame and the tracker."""
    camera = np.array([0.0, 2.0, 1.25])
    tracker = _tracker(**settings)
    model = tracker.model
    truth_poses = posed(model, (0.0, 3.0), -np.pi / 2, truth_bends)
    truth = true_points(model, *truth_poses)
    tracker.start(Start(model, *posed(model, (0.0, 3.0), -np.pi / 2, ARM_UP)))
    rng = np.random.default_rng(3)
    body = ellipsoid_body(model, *truth_poses) + background()
    errors = []
    for k in range(frames):
        cloud = tof_cloud(body, rng, camera=camera)
        posture = tracker.step(Measurements(stamp=k / 15, free=[FreePoints.make(cloud, source="tof")],
                                            viewpoints={"tof": camera}))
        errors.append(float(np.linalg.norm(posture.joints["l_wrist"] - truth["l_wrist"])))
    return errors, tracker


@pytest.mark.parametrize("lost", [True, False])
def test_a_lost_arm_raised_above_the_view_is_found_on_its_data(lost):
    """The person's left arm hangs beside the body; the model's is raised above the view,
    where it has no data: the arm is lost. Its data beside the torso lie near enough to the
    torso's surface that they are not unexplained, so the chain's cost alone never asks for
    a trial; as a lost chain it is tried and found on them (the negative control: without
    ``limb_recovery_lost`` it stays up). The found wrist is within 0.15 m, not closer: the head
    is cut by the view's top and the legs by its bottom, so nothing holds the body's height,
    and the whole model rises 2-5 cm over the 40 frames, the arm with it (it came out within
    0.03 m while the body size read the view's edge as the crown and shrank the torso 20 %)."""
    errors, tracker = _arm_raised_out_of_view(40, {}, limb_recovery_lost=lost)
    assert errors[0] > 0.6
    if lost:
        assert errors[-1] < 0.15
    else:
        assert errors[-1] > 0.5


def test_a_lost_arm_that_is_raised_above_the_view_stays_there():
    """The same scene with the person's arm raised above the view as the model's: the arm
    is lost (no data) and tried in every posture, but none lands on data of its own without
    the sensor seeing through it (down beside the body, the wall behind shows through the
    model's arm where the person's is not): it stays up, the track the same as without the
    rule."""
    errors, tracker = _arm_raised_out_of_view(40, ARM_UP)
    assert tracker._chain_failures  # it was tried
    without, _ = _arm_raised_out_of_view(40, ARM_UP, limb_recovery_lost=False)
    np.testing.assert_allclose(errors, without, atol=1e-9)
    assert max(errors) < 0.15


@pytest.mark.parametrize("floor_contact", [0.0, 1.0])
def test_a_lost_leg_is_tried_as_lost_only_without_the_floor_contact(floor_contact, monkeypatch):
    """The forearm and the lower leg both lost (no data for lost_frames frames): the arm is
    tried as a lost chain; the leg only where no floor contact holds it (the floor contact
    is an unseen leg's prior, and what a trial finds out of it, a chair, is no leg's data)."""
    tracker = _tracker(floor_contact_weight=floor_contact)
    model = tracker.model
    measurements = next(_frames(model, {}, 1))
    tracker.start(Start(model, *posed(model, (0.0, 3.0), -np.pi / 2, {})))
    tracker.step(measurements)
    tried = {}

    def recorded(model, bands, rot, trans, chain, check, *args):
        lost = args[-1]
        tried[model.names[int(np.nonzero(chain)[0][0])]] = None if lost is None else bool(lost.any())
        return None

    monkeypatch.setattr(tracker_module, "recover_chain", recorded)
    for name in ("l_lower_arm", "l_lower_leg"):
        tracker._bad_frames[model.index[name]] = tracker.config.lost_frames
    tracker._recover_limbs(measurements, FrameInput.gather(measurements, model))
    assert tried["l_upper_arm"] is True
    if floor_contact > 0.0:
        assert tried.get("l_upper_leg") is None  # not tried as lost (nor by its cost)
    else:
        assert tried["l_upper_leg"] is True
    assert "r_upper_arm" not in tried  # a right chain on its data is not tried at all

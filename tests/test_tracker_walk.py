"""Walking people, known answers on ray-cast scenes (test_tracker_scene): a track that started
on the room before the person walked in is replaced, back to where the person came into view,
by the backward pass from where the person is found."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from test_tracker_scene import background, ellipsoid_body, posed, tof_cloud, true_points

from voodoo_cli.config import Config
from voodoo_cli.tracker.batch import backward_filled
from voodoo_cli.tracker.initialise import Start
from voodoo_cli.tracker.measurements import FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel
from voodoo_cli.tracker.tracker import Posture, Tracker

RATE_HZ = 15.0
HALF_VIEW = 80 / 181  # tan of half the scene camera's horizontal field of view


@dataclass
class Step:
    measurements: Measurements
    posture: Posture
    model: BodyModel


def box(size, corner) -> o3d.geometry.TriangleMesh:
    return o3d.geometry.TriangleMesh.create_box(*size).translate(corner)


def floor() -> o3d.geometry.TriangleMesh:
    return box((8.0, 8.0, 0.01), (-4.0, 0.0, -0.01))


def measured(cloud: np.ndarray, stamp: float) -> Measurements:
    return Measurements(stamp=stamp, free=[FreePoints.make(cloud, source="tof")],
                        viewpoints={"tof": np.array([0.0, 0.0, 1.2])})


def walking_in(frames: int, scene: o3d.geometry.TriangleMesh, speed: float = 0.9,
               depth: float = 3.0, start_x: float = -2.0, stop_x: float = 0.0):
    """A person walking in from the left (along +x, facing where they go) ``depth`` m in front
    of the camera at ``speed`` m/s, stopping at ``stop_x``: per frame its measurements, the true
    points and the true root x."""
    model = BodyModel.from_config(Config().model)
    rng = np.random.default_rng(0)
    out = []
    for k in range(frames):
        x = min(stop_x, start_x + speed * k / RATE_HZ)
        rot, trans = posed(model, (x, depth), 0.0, {})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + scene, rng, outliers=0.01)
        out.append((measured(cloud, k / RATE_HZ), true_points(model, rot, trans), x, (rot, trans)))
    return model, out


def test_a_track_started_on_the_room_is_replaced_back_to_where_the_person_walked_in():
    """Forward: a track on a person-sized cabinet until frame 20 (as a start before anybody is
    in view gives), lost for three frames, then on the person. The backward pass from the
    person goes on through the cabinet's frames: from where the person is wholly in view to
    the loss every frame is on the person, and the frames on the person are one run (no
    frame-to-frame jumping between the two tracks)."""
    config = Config()
    cabinet = box((0.5, 0.6, 1.8), (0.9, 4.2, 0.0))
    model, frames = walking_in(30, floor() + cabinet)
    on_cabinet = Tracker(config)
    rot, trans = posed(model, (1.15, 4.2 - 0.12), -np.pi / 2, {})
    on_cabinet.start(Start(model, rot, trans))
    on_person = Tracker(config)
    steps = []
    for k, (m, _, _, pose) in enumerate(frames):
        if k < 20:
            posture = on_cabinet.step(m)
        elif k < 23:
            posture = Posture(stamp=m.stamp)  # lost
        else:
            if k == 23:
                on_person.start(Start(model, *pose))
            posture = on_person.step(m)
        steps.append(Step(m, posture, model))
    assert all(s.posture.initialised for s in steps[:20])  # the cabinet holds the forward track

    filled = list(backward_filled(iter(steps), lambda: Tracker(config), config.tracker))
    assert [s.measurements.stamp for s in filled] == [m.stamp for m, *_ in frames]
    on = []
    for step, (_, truth, x, _) in zip(filled, frames):
        root = step.posture.joints.get("humanoid_root")
        on.append(root is not None and np.linalg.norm(root[:2] - truth["humanoid_root"][:2]) < 0.25)
        if x > -3.0 * HALF_VIEW + 0.3:  # wholly in view
            assert on[-1], (step.measurements.stamp, x, root)
    first = on.index(True)
    print("on the person from frame", first, "at x", frames[first][2])
    assert all(on[first:])
    assert not any(on[:first])


def heading_deg(rotation: np.ndarray) -> float:
    """Where the torso faces (its x axis) about the vertical, degrees."""
    forward = rotation[0][:, 0]
    return float(np.degrees(np.arctan2(forward[1], forward[0])))


def walk_across(config: Config, frames: int = 30):
    """The tracker on a person walking across the view (1 m/s, from x = -1.2 m, facing where
    they go) in a room (floor and a wall behind: the sensor sees past a model left behind),
    started on them facing the sensor (as a start from one frame is: seen from the side, depth
    does not tell the torso's turn): the heading of each frame, and the root's distance from
    the truth in the last."""
    model, walk = walking_in(frames, background(), speed=1.0, start_x=-1.2, stop_x=2.0)
    tracker = Tracker(config)
    rot, trans = posed(model, (walk[0][2], 3.0), -np.pi / 2, {})
    tracker.start(Start(model, rot, trans))
    headings = []
    for m, truth, _, _ in walk:
        posture = tracker.step(m)
        headings.append(heading_deg(tracker.rotation))
    root = posture.joints["humanoid_root"]
    return headings, float(np.linalg.norm(root[:2] - truth["humanoid_root"][:2]))


def test_a_model_facing_the_sensor_turns_to_the_walking_direction_of_a_person_walking_across():
    """Within a second of walking the model faces where the person goes (within 20 degrees),
    and its root is on the person's."""
    headings, root_off = walk_across(Config())
    print("headings", np.round(headings).astype(int).tolist(), "root off", round(root_off, 3))
    assert all(abs(h) < 20.0 for h in headings[15:])
    assert root_off < 0.15


def test_without_the_walking_direction_the_model_keeps_facing_the_sensor():
    """The known answer the test above rests on: the data alone leave the model turned off
    the walking direction (depth hardly holds the torso's turn seen from the side), never
    within the 20 degrees the walking direction gives. (With the wall behind, free space
    holds the root on the person either way; with a floor alone a model facing the sensor
    sat 0.25 m in front of them.)"""
    config = Config()
    config.tracker.heading_gain = 0.0
    config.tracker.walk_prediction = False  # moved on along the walk, the data turn it too
    headings, root_off = walk_across(config)
    print("headings", np.round(headings).astype(int).tolist(), "root off", round(root_off, 3))
    assert min(abs(h) for h in headings[15:]) > 20.0


def test_what_moved_prefers_a_person_half_out_of_view_to_a_track_on_the_room():
    """A person 2 m away, two thirds out of the view at the side, and a track on a cabinet:
    the person's posture passes no whole-body check (too little of the model has data), yet it
    explains the points in front of the background (what moved) and the cabinet's explains
    none of them, so ``preference`` takes the person's; without body points in the frame the
    whole-body scores decide, and they take the cabinet's."""
    from scipy.spatial import cKDTree

    from voodoo_cli.tracker.batch import preference
    from voodoo_cli.tracker.measurements import BodyPoints

    config = Config()
    model = BodyModel.from_config(config.model)
    cabinet = box((0.5, 0.6, 1.8), (0.2, 3.2, 0.0))
    x = -2.0 * HALF_VIEW - 0.1  # the root just outside the view 2 m away
    rot, trans = posed(model, (x, 2.0), 0.0, {})
    body_mesh = ellipsoid_body(model, rot, trans)
    cloud = tof_cloud(body_mesh + floor() + cabinet, np.random.default_rng(0), outliers=0.01)
    surface = np.asarray(body_mesh.sample_points_uniformly(20000).points)
    moved = cloud[cKDTree(surface).query(cloud)[0] < 0.05]  # a perfect background model
    assert len(moved) > 200
    plain = measured(cloud, 0.0)
    with_body = measured(cloud, 0.0)
    with_body.body.append(BodyPoints.make(moved, source="tof"))

    def posture_at(rot, trans, m):
        tracker = Tracker(config)
        tracker.start(Start(model, rot, trans))
        return tracker.step(m), tracker.model

    person, person_model = posture_at(rot, trans, with_body)
    on_cabinet, cabinet_model = posture_at(*posed(model, (0.45, 3.2 - 0.12), -np.pi / 2, {}), with_body)
    print("scores: person", person.score, "cabinet", on_cabinet.score)
    assert person.initialised and on_cabinet.initialised
    assert person.score < config.tracker.loss_min_score <= on_cabinet.score
    assert preference(person, person_model, on_cabinet, cabinet_model, with_body, config.tracker) > 0.5
    assert preference(on_cabinet, cabinet_model, person, person_model, with_body, config.tracker) < -0.5
    assert preference(person, person_model, on_cabinet, cabinet_model, plain, config.tracker) == -1.0


def test_a_track_on_what_moved_is_passed_on_at_once():
    """The backward pass holds the steps of a track only while it explains none of what moved
    (memory: a frame of a 640 x 480 camera is megabytes): steps of a track on the person's body
    points come out as soon as they go in; without body points they are held."""
    from scipy.spatial import cKDTree

    from voodoo_cli.tracker.measurements import BodyPoints

    config = Config()
    model = BodyModel.from_config(config.model)
    rot, trans = posed(model, (0.0, 3.0), -np.pi / 2, {})
    mesh = ellipsoid_body(model, rot, trans)
    surface = np.asarray(mesh.sample_points_uniformly(20000).points)
    rng = np.random.default_rng(0)

    def run(with_body: bool) -> list[int]:
        tracker = Tracker(config)
        tracker.start(Start(model, rot, trans))
        consumed = []

        def steps():
            for k in range(6):
                m = measured(tof_cloud(mesh + floor(), rng, outliers=0.01), k / RATE_HZ)
                if with_body:
                    moved = m.free[0].points[cKDTree(surface).query(m.free[0].points)[0] < 0.05]
                    m.body.append(BodyPoints.make(moved, source="tof"))
                consumed.append(k)
                yield Step(m, tracker.step(m), model)

        lag = []
        for i, _ in enumerate(backward_filled(steps(), lambda: Tracker(config), config.tracker)):
            lag.append(len(consumed) - 1 - i)
        return lag

    assert run(with_body=True) == [0] * 6
    assert run(with_body=False) == [5, 4, 3, 2, 1, 0]


def walk_away_with_a_face_ray_on_the_back_of_the_head(speed: float, frames: int = 24,
                                                      walk_frames: int | None = None):
    """The tracker on a person walking straight away from the sensor at ``speed`` m/s (from
    2.2 m, facing where they go; standing still after ``walk_frames`` frames where given),
    started right, with a confident face ray (weight 30, as a skin blob labelled the face
    gives) on the back of their head each frame, as a bald head or a neck seen from behind
    gives: the heading of each frame."""
    from test_tracker_scene import CAMERA

    from voodoo_cli.tracker.measurements import LineRelations

    config = Config()
    model = BodyModel.from_config(config.model)
    rng = np.random.default_rng(1)
    tracker = Tracker(config)
    tracker.start(Start(model, *posed(model, (0.0, 2.2), np.pi / 2, {})))
    headings = []
    for k in range(frames):
        y = 2.2 + speed * (k if walk_frames is None else min(k, walk_frames)) / RATE_HZ
        rot, trans = posed(model, (0.0, y), np.pi / 2, {})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + background(), rng, outliers=0.01)
        # the back of the head: where the face of the same person facing the sensor would be
        back = true_points(model, *posed(model, (0.0, y), -np.pi / 2, {}))["sellion"]
        ray = LineRelations.make(["sellion"], [CAMERA], [(back - CAMERA) / np.linalg.norm(back - CAMERA)],
                                 30.0, source="skin2d")
        m = measured(cloud, k / RATE_HZ)
        m.line_relations.append(ray)
        tracker.step(m)
        headings.append(heading_deg(tracker.rotation))
    return headings


def test_a_person_walking_away_faces_where_they_go_whatever_skin_the_back_of_the_head_shows():
    """Walking away at 1 m/s with a 'face' on the back of the head: from the frame the walk
    is known (half a second) the model faces where the person goes (within 30 degrees of
    +y), never the sensor."""
    headings = walk_away_with_a_face_ray_on_the_back_of_the_head(1.0)
    print("headings", np.round(headings).astype(int).tolist())
    assert all(abs(h - 90.0) < 30.0 for h in headings[10:])


def test_a_person_standing_with_a_face_ray_is_turned_to_face_it():
    """The negative control: the same person and ray, standing still, give no walking
    direction; the face ray turns the model round to face the sensor."""
    headings = walk_away_with_a_face_ray_on_the_back_of_the_head(0.0, frames=8)
    print("headings", np.round(headings).astype(int).tolist())
    assert all(abs(h + 90.0) < 30.0 for h in headings[1:])


def test_a_walking_torso_is_predicted_on_by_its_velocity_over_the_walking_window():
    """A torso that walked 1 m/s along +x over the last 0.6 s, whose last frame moved it only
    2 cm (the fit lagged): the next fit, 1/15 s on, starts with every limb 6.7 cm on along x
    (the velocity times the time), not 1 cm (half the last motion); stepping backwards
    through the batch (a stamp before the last) it starts 6.7 cm back. Without
    ``walk_prediction`` half the last motion."""
    def predicted(walk_prediction: bool, dt: float):
        config = Config()
        config.tracker.walk_prediction = walk_prediction
        tracker = Tracker(config)
        model = tracker.model
        now = posed(model, (0.6, 3.0), 0.0, {})
        before = posed(model, (0.58, 3.0), 0.0, {})
        tracker.start(Start(model, *now))
        tracker._previous = before
        for k in range(10):  # the path: 1 m/s along +x up to the last frame at x = 0.6
            t = -0.6 + k * 0.6 / 9
            tracker._path.append((t, 0.6 + t, now[1][0, 1]))
        tracker._path.pop()
        tracker._walking = tracker._turn_to_heading(0.0)
        rot, trans = tracker._predicted(dt)
        return trans - now[1]

    ahead = predicted(True, 1 / 15)
    assert np.allclose(ahead[:, 0], 1 / 15, atol=1e-9) and np.allclose(ahead[:, 1:], 0.0, atol=1e-9)
    back = predicted(True, -1 / 15)
    assert np.allclose(back[:, 0], -1 / 15, atol=1e-9)
    half = predicted(False, 1 / 15)
    assert np.allclose(half[0], [0.01, 0.0, 0.0], atol=1e-9)


def walk_in_before_a_person_behind(nearer: bool, config: Config | None = None, frames: int = 30):
    """A track started on a person standing 4 m away (the only one in view, as a start before
    the walker comes gives); a second person walks in from the left along +x ``2.5`` m away
    (``nearer``) or 5 m away (behind the first), stopping in view. Body points: both people
    (a perfect background model). Per frame the tracked root's distance to the walker's and to
    the standing person's root."""
    from voodoo_cli.tracker.measurements import BodyPoints

    config = config or Config()
    model = BodyModel.from_config(config.model)
    rng = np.random.default_rng(2)
    standing = posed(model, (0.6, 4.0), -np.pi / 2, {})
    standing_mesh = ellipsoid_body(model, *standing)
    depth = 2.5 if nearer else 5.0
    tracker = Tracker(config)
    tracker.start(Start(model, *standing))
    out = []
    for k in range(frames):
        x = min(-0.3, -depth * HALF_VIEW - 0.6 + 0.9 * k / RATE_HZ)
        walker = posed(model, (x, depth), 0.0, {})
        people = standing_mesh + ellipsoid_body(model, *walker)
        m = measured(tof_cloud(people + background(), rng, outliers=0.01), k / RATE_HZ)
        m.body.append(BodyPoints.make(tof_cloud(people, rng), source="tof"))
        posture = tracker.step(m)
        root = posture.joints.get("humanoid_root")
        if root is None:
            out.append((np.inf, np.inf))
            continue
        out.append((float(np.linalg.norm(root[:2] - true_points(model, *walker)["humanoid_root"][:2])),
                    float(np.linalg.norm(root[:2] - true_points(model, *standing)["humanoid_root"][:2]))))
    return out


def test_a_person_walking_in_nearer_than_the_one_tracked_takes_the_track_over():
    """The walker 2.5 m away, wholly in view from about frame 12, takes the track over from the
    person 4 m away (the start would have chosen them), and keeps it to the end."""
    gaps = walk_in_before_a_person_behind(nearer=True)
    print("to walker", [round(a, 2) for a, _ in gaps])
    assert gaps[0][1] < 0.15  # on the standing person while the walker is out of view
    assert all(a < 0.2 for a, _ in gaps[-10:])


def test_a_person_walking_in_behind_the_one_tracked_does_not():
    """Negative controls: a walker 5 m away, behind the person tracked, never takes the track
    over; nor does the nearer walker with ``nearer_person`` off."""
    gaps = walk_in_before_a_person_behind(nearer=False)
    assert all(b < 0.15 for _, b in gaps)
    config = Config()
    config.tracker.nearer_person = False
    gaps = walk_in_before_a_person_behind(nearer=True, config=config)
    assert all(b < 0.15 for _, b in gaps)

"""Walking legs, known answers on ray-cast scenes (test_tracker_scene): a walker's feet never
cross the midline, so a model whose legs each lie on the other leg's data is re-aimed
(``tracker.walk_uncross_legs``)."""

from __future__ import annotations

import numpy as np
from test_tracker_scene import background, ellipsoid_body, posed, tof_cloud, true_points

from voodoo_cli.config import Config
from voodoo_cli.tracker.initialise import Start
from voodoo_cli.tracker.measurements import FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel
from voodoo_cli.tracker.tracker import Tracker

RATE_HZ = 15.0
CAMERA = np.array([0.0, 0.0, 1.4])
PITCH = 0.15  # rad down: the feet are in view from 2.5 m on
SWING = 0.35  # rad, each thigh forward and back of the vertical
STRIDE_S = 1.1  # a left and a right step


def swing(t: float) -> float:
    return SWING * np.sin(2.0 * np.pi * t / STRIDE_S)


def walker(model: BodyModel, t: float, speed: float = 1.0, start: float = 4.6,
           crossed: bool = False, frozen: bool = False):
    """The poses of a person walking toward the sensor (along -y, facing it) at ``speed`` m/s
    from ``start`` m, ``t`` s into the walk: the thighs swing opposite each other in the
    sagittal plane (``frozen``: held at the widest stride, the feet never passing each other).
    ``crossed``: the same body with each leg turned inward onto where the other leg's foot is
    (each leg on the other's data)."""
    phase = STRIDE_S / 4.0 if frozen else t
    right, left = swing(phase), -swing(phase)
    bends = {"l_upper_leg": (0.0, left, 0.0), "r_upper_leg": (0.0, right, 0.0)}
    rot, trans = posed(model, (0.0, start - speed * t), -np.pi / 2, bends)
    if not crossed:
        return rot, trans
    truth = true_points(model, rot, trans)
    hip_width = float(np.linalg.norm(truth["l_hip"] - truth["r_hip"]))
    inward = np.arctan2(hip_width, model.length[model.index["l_upper_leg"]]
                        + model.length[model.index["l_lower_leg"]])
    for sign in (1.0, -1.0):  # the inward turn's sign about the thigh's forward axis
        bends = {"l_upper_leg": (sign * inward, right, 0.0),
                 "r_upper_leg": (-sign * inward, left, 0.0)}
        r, tr = posed(model, (0.0, start - speed * t), -np.pi / 2, bends)
        points = true_points(model, r, tr)
        if np.linalg.norm(points["l_ankle"] - truth["r_ankle"]) < 0.1:
            return r, tr
    raise AssertionError("no inward turn puts the left foot on the right one")


def measured(model: BodyModel, rot, trans, stamp: float, rng) -> Measurements:
    cloud = tof_cloud(ellipsoid_body(model, rot, trans) + background(), rng, outliers=0.01,
                      camera=CAMERA, pitch=PITCH)
    return Measurements(stamp=stamp, free=[FreePoints.make(cloud, source="tof")],
                        viewpoints={"tof": CAMERA})


def ankle_errors(config: Config, frozen: bool = False, frames: int = 24) -> list[float]:
    """Track the walker from a start with the legs crossed (each on the other's foot); per
    frame the larger of the two ankles' errors, metres."""
    model = BodyModel.from_config(config.model)
    tracker = Tracker(config)
    tracker.start(Start(model, *walker(model, 0.0, crossed=True, frozen=frozen)))
    rng = np.random.default_rng(0)
    errors = []
    for k in range(frames):
        t = k / RATE_HZ
        rot, trans = walker(model, t, frozen=frozen)
        posture = tracker.step(measured(model, rot, trans, t, rng))
        truth = true_points(model, rot, trans)
        errors.append(max(float(np.linalg.norm(posture.joints[n] - truth[n]))
                          for n in ("l_ankle", "r_ankle")))
    return errors


def test_the_crossed_start_is_what_the_rule_is_for():
    """The known answer the test below rests on: the crossed start covers the same space as
    the true legs (each foot on a foot), and its ankles are crossed across the hips."""
    config = Config()
    model = BodyModel.from_config(config.model)
    true = true_points(model, *walker(model, 0.3))
    crossed = true_points(model, *walker(model, 0.3, crossed=True))
    assert np.linalg.norm(crossed["l_ankle"] - true["r_ankle"]) < 0.1
    assert np.linalg.norm(crossed["r_ankle"] - true["l_ankle"]) < 0.1
    left = crossed["l_hip"] - crossed["r_hip"]
    assert (crossed["l_ankle"] - crossed["r_ankle"])[:2] @ left[:2] < 0.0


def test_a_walker_whose_legs_lie_on_each_others_data_is_uncrossed_once_the_walk_is_seen():
    """Started with each leg on the other's foot, the model's ankles are on the walker's own
    within 0.1 m in every frame from a few after the walk is seen (0.5 s of it) to the end,
    with the stride held wide (the feet never pass each other, so the data never part the
    crossed legs); with the legs swinging in three frames of four (a swinging foot lags)."""
    seen = int(np.ceil(Config().tracker.heading_window_s * RATE_HZ)) + 3
    errors = ankle_errors(Config(), frozen=True)
    print("frozen: ankle errors (mm)", np.round(1000 * np.array(errors)).astype(int).tolist())
    assert max(errors[seen:]) < 0.1
    errors = ankle_errors(Config(), frozen=False)
    print("swinging: ankle errors (mm)", np.round(1000 * np.array(errors)).astype(int).tolist())
    assert np.mean(np.array(errors[seen:]) < 0.1) >= 0.75


def test_without_the_rule_the_legs_stay_on_each_others_data():
    """The known answer of the test above: without ``walk_uncross_legs`` the data alone hold
    the crossed legs while the feet do not pass each other (both postures cover about the
    same space): the ankles stay more than 0.15 m off in every frame."""
    config = Config()
    config.tracker.walk_uncross_legs = False
    errors = ankle_errors(config, frozen=True)
    print("ankle errors (mm)", np.round(1000 * np.array(errors)).astype(int).tolist())
    assert min(errors) > 0.15

"""Synthetic scenes for the tracker tests and benchmark, and whole-body known-answer tests.

The person is made of ellipsoids (one per limb, a little larger than the model's frustums), so
the tracker fits its degenerate cylinders to a surface of a DIFFERENT shape; a ToF-sized pinhole
camera (160 x 124) ray-casts it with Open3D together with a floor and a back wall, which gives
real occlusion, background points and noise. ``scripts/bench_tracker.py`` imports the helpers.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from voodoo_cli.config import Config
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.measurements import FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel, rotation_from_vector, rotation_z
from voodoo_cli.tracker.tracker import Tracker

TOF_WIDTH, TOF_HEIGHT = 160, 124
TOF_FX = 181.0  # about the Swissranger's 47.5 degrees horizontal field of view
CAMERA = np.array([0.0, 0.0, 1.2])  # the robot's sensor head, looking along +y


def posed(model: BodyModel, position_xy, yaw: float, bends: dict[str, tuple]) -> tuple[np.ndarray, np.ndarray]:
    """Limb poses (L, 3, 3), (L, 3) of a posture: each limb turned by the rotation vector
    ``bends[name]`` against its rest placement on its parent; feet on the floor."""
    n = len(model.names)
    rot, trans = np.empty((n, 3, 3)), np.empty((n, 3))
    for i, name in enumerate(model.names):
        bend = rotation_from_vector(bends.get(name, (0.0, 0.0, 0.0)))
        p = model.parent_index[i]
        if p < 0:
            rot[i], trans[i] = rotation_z(yaw) @ bend, np.zeros(3)
        else:
            rot[i] = rot[p] @ model.placement_rotation[i] @ bend
            trans[i] = rot[p] @ model.placement_translation[i] + trans[p]
    trans += np.array([position_xy[0], position_xy[1], -model.lowest_point(rot, trans)])
    return rot, trans


def true_points(model: BodyModel, rot: np.ndarray, trans: np.ndarray) -> dict[str, np.ndarray]:
    """Every named model point in world at the given limb poses."""
    return {name: np.mean([rot[i] @ p + trans[i] for i, p in where], axis=0)
            for name, where in model.point_locations.items()}


def ellipsoid_body(model: BodyModel, rot, trans, inflate: float = 1.15) -> o3d.geometry.TriangleMesh:
    """One ellipsoid per limb around its axis: semi-axes the frustum's mean ellipse times
    ``inflate`` across, half the length plus the mean radius along."""
    mesh = o3d.geometry.TriangleMesh()
    for i in range(len(model.names)):
        sphere = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=10)
        v = np.asarray(sphere.vertices)
        ax = inflate * 0.5 * (model.a0[i] + model.a1[i])
        by = inflate * 0.5 * (model.b0[i] + model.b1[i])
        cz = 0.5 * model.length[i] + 0.25 * (ax + by)
        local = v * np.array([ax, by, cz]) + np.array([0.0, 0.0, 0.5 * model.length[i]])
        sphere.vertices = o3d.utility.Vector3dVector(local @ rot[i].T + trans[i])
        mesh += sphere
    return mesh


def background() -> o3d.geometry.TriangleMesh:
    """A floor (z = 0) and a wall 5 m in front of the camera."""
    floor = o3d.geometry.TriangleMesh.create_box(8.0, 8.0, 0.01).translate((-4.0, 0.0, -0.01))
    wall = o3d.geometry.TriangleMesh.create_box(8.0, 0.01, 3.0).translate((-4.0, 5.0, 0.0))
    return floor + wall


def clutter() -> o3d.geometry.TriangleMesh:
    """Things close to a person standing at (0, 3): a wall 0.28 m behind, a table beside."""
    wall = o3d.geometry.TriangleMesh.create_box(3.0, 0.02, 2.5).translate((-1.5, 3.28, 0.0))
    table = o3d.geometry.TriangleMesh.create_box(0.6, 0.8, 0.75).translate((0.4, 2.6, 0.0))
    return wall + table


def tof_cloud(mesh: o3d.geometry.TriangleMesh, rng: np.random.Generator, noise: float = 0.01,
              outliers: float = 0.0, resolution: float = 1.0, camera=CAMERA,
              pitch: float = 0.0) -> np.ndarray:
    """World points (N, 3) of a 160 x 124 depth image (times ``resolution`` in each direction,
    same field of view) of ``mesh`` from ``camera`` (3,) looking along +y, ``pitch`` rad
    down: Gaussian range noise (metres), a fraction of pixels replaced by random ranges."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    width, height = round(TOF_WIDTH * resolution), round(TOF_HEIGHT * resolution)
    fx = TOF_FX * width / TOF_WIDTH
    k = np.array([[fx, 0, width / 2], [0, fx, height / 2], [0, 0, 1]])
    world_from_camera = np.eye(4)
    c, s = np.cos(pitch), np.sin(pitch)
    down = np.array([[1.0, 0, 0], [0, c, s], [0, -s, c]])  # about world x: +y tilts to -z
    world_from_camera[:3, :3] = down @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # optical
    world_from_camera[:3, 3] = camera
    rays = scene.create_rays_pinhole(o3d.core.Tensor(k), o3d.core.Tensor(
        np.linalg.inv(world_from_camera)), width, height)
    t_hit = scene.cast_rays(rays)["t_hit"].numpy().ravel()
    r = rays.numpy().reshape(-1, 6)
    hit = np.isfinite(t_hit) & (t_hit * np.linalg.norm(r[:, 3:], axis=1) < 7.5)
    direction = r[hit, 3:] / np.linalg.norm(r[hit, 3:], axis=1, keepdims=True)
    rng_m = t_hit[hit] * np.linalg.norm(r[hit, 3:], axis=1) + rng.normal(0, noise, hit.sum())
    wild = rng.random(hit.sum()) < outliers
    rng_m[wild] = rng.uniform(0.5, 7.5, wild.sum())
    return r[hit, :3] + rng_m[:, None] * direction


POSTURES = {
    "arms_raised": {"l_upper_arm": (2.3, 0.0, 0.0), "r_upper_arm": (-2.3, 0.0, 0.0)},
    "bow": {"torso": (0.0, 0.45, 0.0), "head": (0.0, 0.1, 0.0),
            "l_upper_leg": (0.0, 0.45, 0.0), "r_upper_leg": (0.0, 0.45, 0.0)},
    "step": {"l_upper_leg": (0.0, -0.35, 0.0), "l_lower_leg": (0.0, 0.3, 0.0),
             "r_upper_leg": (0.0, 0.2, 0.0), "l_upper_arm": (0.0, 0.3, 0.0),
             "r_upper_arm": (0.0, -0.3, 0.0)},
}


def track_posture(bends, frames: int = 16, seed: int = 0, stiffness: float | None = None,
                  **tracker_settings):
    """Track a person moving from the rest posture into ``bends`` over ``frames`` frames.

    Returns (final Posture, true points, tracker, true poses). The tracker starts at the true
    rest posture (initialisation is tested on its own); ``stiffness`` overrides every joint's.
    """
    config = Config()
    if stiffness is not None:
        for joint in config.model.joints:
            joint.stiffness = stiffness
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    config.tracker.start_yaw = -np.pi / 2
    for key, value in tracker_settings.items():
        setattr(config.tracker, key, value)
    tracker = Tracker(config)
    model = tracker.model
    rng = np.random.default_rng(seed)
    scene = background()
    for k in range(1, frames + 1):
        f = min(1.0, k / (frames - 2))
        rot, trans = posed(model, (0.0, 3.0), -np.pi / 2,
                           {n: tuple(f * np.asarray(v)) for n, v in bends.items()})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + scene, rng, outliers=0.02)
        posture = tracker.step(Measurements(stamp=k / 15, free=[FreePoints.make(cloud)]))
    return posture, true_points(model, rot, trans), tracker, (rot, trans)


def joint_errors(posture, truth) -> dict[str, float]:
    return {n: float(np.linalg.norm(posture.joints[n] - truth[n])) for n in posture.joints}


# --- tests of the scene itself ---------------------------------------------------------------
def test_tof_cloud_sees_the_wall_at_its_distance():
    cloud = tof_cloud(background(), np.random.default_rng(0), noise=0.0)
    wall = cloud[cloud[:, 2] > 0.05]
    assert len(cloud) <= TOF_WIDTH * TOF_HEIGHT
    np.testing.assert_allclose(wall[:, 1], 5.0, atol=1e-3)


def test_posed_rest_posture_stands_on_the_floor():
    model = Tracker(Config()).model
    rot, trans = posed(model, (0.5, 3.0), 0.3, {})
    rest = model.standing_poses((0.5, 3.0), 0.3)
    np.testing.assert_allclose(rot, rest[0], atol=1e-12)
    np.testing.assert_allclose(trans, rest[1], atol=1e-12)
    assert model.lowest_point(rot, trans) == pytest.approx(0.0, abs=1e-12)


# --- whole-body known answers --------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(POSTURES))
def test_whole_body_recovers_a_known_posture(name):
    posture, truth, tracker, _ = track_posture(POSTURES[name])
    errors = joint_errors(posture, truth)
    gap = float(np.max(Bands.of(tracker.model).gaps(tracker.rotation, tracker.translation)))
    print(name, "largest band gap %.3f m," % gap, {k: round(v, 3) for k, v in errors.items()})
    assert len(errors) == 16
    assert np.mean(list(errors.values())) < 0.03
    assert max(errors.values()) < 0.10
    assert not any(f.lost for f in posture.fits.values())
    assert gap < 0.03  # the elastic bands keep adjacent limbs together


def test_without_bands_the_limbs_drift_apart():
    """The same arms-raised sequence with every band's stiffness at zero: joints open up."""
    config_free = track_posture(POSTURES["arms_raised"], stiffness=0.0)
    config_held = track_posture(POSTURES["arms_raised"])
    gaps = [float(np.max(Bands.of(t.model).gaps(t.rotation, t.translation)))
            for _, _, t, _ in (config_free, config_held)]
    assert gaps[0] > 2 * gaps[1]

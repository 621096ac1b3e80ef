"""The three panels of a picture (paper, Fig. 4): the colour image with the projected model and
the 2D relations, the depth image with the 3D correspondences, and a 3D view of model and points.

Each panel function takes the frame, what the tracker made of it and the settings, and returns an
(H, W, 3) uint8 RGB panel of the configured size. A sensor the session lacks gives a grey
placeholder; a camera whose pose is unknown gives its image without overlays.
"""

from __future__ import annotations

import cv2
import numpy as np

from voodoo_cli.recording.frames import CameraModel, ColorImage, DepthImage, Frame, Transform
from voodoo_cli.render import draw
from voodoo_cli.render.config import RenderConfig
from voodoo_cli.render.projection import (
    look_at,
    pinhole_camera,
    project,
    project_segments,
    scaled_camera,
)
from voodoo_cli.render.scene import (
    Correspondences,
    PlacedLimbs,
    bone_segments,
    camera_positions,
    floor_grid,
    frustum_faces,
    frustum_rings,
    joint_array,
    line_relations,
    rays,
    robot_position,
    view_pose,
    view_target,
)
from voodoo_cli.tracker.measurements import Measurements

_JOINT_COLOUR = (255, 255, 255)
_TRUTH_COLOUR = (255, 255, 255)
_SCENE_BACKGROUND = (28, 30, 36)
_GRID_COLOUR = (72, 76, 88)
_CAMERA_COLOUR = (200, 200, 200)
#: Ambient share of a face's brightness in the 3D view; the rest is Lambert from the light.
_AMBIENT = 0.35
#: Correspondence kinds that come by the thousand (drawn as single pixels).
_POINT_CLOUD_KINDS = ("free", "body", "limb")
#: Opacity of the point-cloud correspondences over the image.
_CLOUD_ALPHA = 0.6


def _image_panel(image: np.ndarray, config: RenderConfig, sensor: CameraModel,
                 interpolation: int) -> tuple[np.ndarray, CameraModel]:
    """The image fitted into a panel and the camera model that projects into that panel.

    The camera model's pixels are those of its camera info; an image of another size (a binned
    one) is taken to cover the same field of view."""
    panel, scale, offset = draw.fit_image(image, config.panel_width, config.panel_height, interpolation)
    h, w = image.shape[:2]
    if sensor.width > 0 and sensor.height > 0:
        scale = (scale[0] * w / sensor.width, scale[1] * h / sensor.height)
    return panel, scaled_camera(sensor, scale, offset, config.panel_width, config.panel_height)


def limb_silhouettes(limbs: PlacedLimbs, camera: CameraModel, pose: Transform,
                     samples: int) -> tuple[list[np.ndarray | None], np.ndarray]:
    """Each limb's image outline: the convex hull (H, 2) pixels of both its ellipses projected
    (a convex body in front of the camera projects to the hull of its rim points), None for a
    limb reaching behind the camera; and the projected ellipses (L, 2, samples, 2)."""
    rings = frustum_rings(limbs, samples)  # (L, 2, S, 3)
    uv, valid = project(rings.reshape(-1, 3), camera, pose)
    uv = uv.reshape(len(limbs), 2, samples, 2)
    whole = valid.reshape(len(limbs), -1).all(axis=1)
    return [draw.convex_hull(uv[i].reshape(-1, 2)) if whole[i] else None for i in range(len(limbs))], uv


def draw_limbs(panel: np.ndarray, limbs: PlacedLimbs, camera: CameraModel, pose: Transform, samples: int,
               fill_alpha: float, thickness: int = 1, outline: draw.Colour | None = None) -> np.ndarray:
    """Each limb's silhouette (:func:`limb_silhouettes`) filled with ``fill_alpha`` and outlined,
    and its two ellipses; in the limb's colour, or all in ``outline`` where given. Returns the
    panel (a new array where anything was filled)."""
    if len(limbs) == 0:
        return panel
    hulls, rings = limb_silhouettes(limbs, camera, pose, samples)
    colours = [outline or draw.limb_colour(n, lost) for n, lost in zip(limbs.names, limbs.lost)]
    if fill_alpha > 0:
        overlay = panel.copy()
        for hull, colour in zip(hulls, colours):
            if hull is not None:
                draw.fill_convex(overlay, hull, colour)
        panel = draw.blend(panel, overlay, fill_alpha)
    for hull, ring, colour in zip(hulls, rings, colours):
        if hull is not None:
            draw.draw_polylines(panel, hull[None], colour, True, thickness)
            draw.draw_polylines(panel, ring, colour, True, 1)
    return panel


def draw_correspondences(panel: np.ndarray, corr: Correspondences, camera: CameraModel, pose: Transform,
                         cloud_lines: bool = True) -> np.ndarray:
    """Data points as dots in their kind's colour, joined by short lines to their model points.

    The 3D points, which come by the thousand, are single pixels whose lines (only with
    ``cloud_lines``) are blended at :data:`_CLOUD_ALPHA` so that the image still shows through;
    relations and bands are opaque larger dots. Returns the panel (a new array)."""
    cloud = panel.copy()
    for kind, colour in draw.KIND_COLOURS.items():
        mine = corr.kind == kind
        if not np.any(mine) or kind not in _POINT_CLOUD_KINDS:
            continue
        if cloud_lines:
            draw.draw_segments(cloud, *project_segments(corr.data[mine], corr.model[mine], camera, pose), colour)
        uv, valid = project(corr.data[mine], camera, pose)
        draw.draw_dots(cloud, uv[valid], colour, 0)
    panel = draw.blend(panel, cloud, _CLOUD_ALPHA)
    for kind, colour in draw.KIND_COLOURS.items():
        mine = corr.kind == kind
        if not np.any(mine) or kind in _POINT_CLOUD_KINDS:
            continue
        draw.draw_segments(panel, *project_segments(corr.data[mine], corr.model[mine], camera, pose), colour)
        uv, valid = project(corr.data[mine], camera, pose)
        draw.draw_dots(panel, uv[valid], colour, 2)
    return panel


def draw_joints(panel: np.ndarray, joints, camera: CameraModel, pose: Transform, radius: int = 2) -> None:
    """The tracked joints as white dots ringed dark."""
    _, points = joint_array(joints)
    uv, valid = project(points, camera, pose)
    draw.draw_dots(panel, uv[valid], (20, 20, 20), radius + 1)
    draw.draw_dots(panel, uv[valid], _JOINT_COLOUR, radius)


def _status(posture, limbs: PlacedLimbs) -> str:
    if posture is None or not getattr(posture, "limb_poses", None):
        return "not tracking"
    lost = int(limbs.lost.sum())
    return f"{len(limbs)} limbs" + (f", {lost} lost" if lost else "")


def colour_panel(frame: Frame, posture, limbs: PlacedLimbs, measurements: Measurements | None,
                 config: RenderConfig) -> np.ndarray:
    """The colour image with the model's frustums, the joints and the 2D relations (the blob's
    point on its ray and the model's feature point, joined by a line); frame and stamp on top."""
    image: ColorImage | None = frame.left if frame.left is not None else frame.right
    if image is None:
        panel = draw.placeholder(config.panel_width, config.panel_height, "no colour")
    else:
        panel, camera = _image_panel(image.rgb, config, image.camera, cv2.INTER_LINEAR)
        pose = frame.world_from_camera.get(image.frame_id)
        if pose is None:
            _caption(panel, f"no pose of {image.frame_id}", -1)
        else:
            panel = draw_limbs(panel, limbs, camera, pose, config.ellipse_samples, config.fill_alpha, 2)
            draw_joints(panel, getattr(posture, "joints", None), camera, pose)
            on_ray, model = line_relations(posture, measurements)
            a, b = project_segments(on_ray, model, camera, pose)
            colour = draw.KIND_COLOURS["line"]
            draw.draw_segments(panel, a, b, colour, 2)
            blob, ok = project(on_ray, camera, pose)
            draw.draw_crosses(panel, blob[ok], colour, 5.0, 2)
            feature, ok = project(model, camera, pose)
            draw.draw_dots(panel, feature[ok], colour, 3)
    _caption(panel, f"frame {frame.index}   {frame.stamp:.3f} s", 0)
    _caption(panel, _status(posture, limbs), 1)
    return panel


def depth_panel(frame: Frame, posture, limbs: PlacedLimbs, corr: Correspondences, config: RenderConfig) -> np.ndarray:
    """The depth image on a colour map (no return black) with the model's outline and the 3D
    correspondences projected into the ToF camera, coloured by kind (legend at the bottom)."""
    depth: DepthImage | None = frame.depth
    if depth is None:
        return draw.placeholder(config.panel_width, config.panel_height, "no depth")
    rgb = draw.colourise_depth(depth.depth, config.depth_min, config.depth_max, config.depth_colormap)
    panel, camera = _image_panel(rgb, config, depth.camera, cv2.INTER_NEAREST_EXACT)
    pose = frame.world_from_camera.get(depth.frame_id)
    if pose is None:
        _caption(panel, f"no pose of {depth.frame_id}", -2)
    else:
        panel = draw_limbs(panel, limbs, camera, pose, config.ellipse_samples, 0.0, 1)
        panel = draw_correspondences(panel, corr, camera, pose)
    _caption(panel, f"depth {config.depth_min:g}-{config.depth_max:g} m", 0)
    _legend(panel)
    return panel


def _caption(panel: np.ndarray, text: str, row: int, colour: draw.Colour = (255, 255, 255), x: int = 0) -> int:
    """Text on line ``row`` of the panel (0 the top line, -1 the bottom one), sized to the
    panel's height; returns the x pixel where the text ends."""
    size = panel.shape[0] / 360.0
    scale = 0.5 * size
    line = int(round(20 * size))
    y = line * (row + 1) if row >= 0 else panel.shape[0] + line * (row + 1) - int(round(8 * size))
    x = x or int(round(8 * size))
    draw.put_text(panel, text, (x, y), scale, colour)
    return x + cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0]


def _legend(panel: np.ndarray) -> None:
    """The correspondence kinds in their colours on the bottom line."""
    x = 0
    for kind, colour in draw.KIND_COLOURS.items():
        x = _caption(panel, kind, -1, colour, x) + int(round(panel.shape[0] / 30))


def scene_panel(frame: Frame, posture, limbs: PlacedLimbs, corr: Correspondences,
                measurements: Measurements | None, config: RenderConfig) -> np.ndarray:
    """A 3D view from a virtual camera beside and above the person, looking at the root: floor
    grid, the sensors, the frustums as shaded faces painted back to front, the measured rays,
    the correspondences, the tracked joints and the ground-truth joints as crosses."""
    w, h = config.panel_width, config.panel_height
    panel = np.empty((h, w, 3), dtype=np.uint8)
    panel[:] = _SCENE_BACKGROUND
    target = view_target(frame, posture)
    eye = view_pose(target, robot_position(frame), config.view_azimuth_deg, config.view_elevation_deg,
                    config.view_distance)
    pose = look_at(eye, target)
    camera = pinhole_camera(w, h, config.view_fov_deg)

    a, b = project_segments(*floor_grid(target[:2], config.grid_extent, config.grid_spacing), camera, pose)
    draw.draw_segments(panel, a, b, _GRID_COLOUR)
    _, sensors = camera_positions(frame)
    uv, ok = project(sensors, camera, pose)
    draw.draw_dots(panel, uv[ok], _CAMERA_COLOUR, 3)

    start, end = rays(posture, measurements, config.ray_overshoot)
    a, b = project_segments(start, end, camera, pose)
    draw.draw_segments(panel, a, b, draw.KIND_COLOURS["line"])

    _paint_faces(panel, limbs, camera, pose, eye, config.ellipse_samples)
    panel = draw_correspondences(panel, corr, camera, pose, cloud_lines=False)
    a, b = project_segments(*bone_segments(getattr(posture, "joints", None)), camera, pose)
    draw.draw_segments(panel, a, b, _JOINT_COLOUR)
    draw_joints(panel, getattr(posture, "joints", None), camera, pose)
    _, truth = joint_array(frame.ground_truth)
    uv, ok = project(truth, camera, pose)
    draw.draw_crosses(panel, uv[ok], _TRUTH_COLOUR, 4.0, 1)
    _caption(panel, "3D view", 0)
    if len(truth):
        _caption(panel, "x ground truth", -1, _TRUTH_COLOUR)
    return panel


def _paint_faces(panel: np.ndarray, limbs: PlacedLimbs, camera: CameraModel, pose: Transform, eye: np.ndarray,
                 samples: int) -> None:
    """The limbs' front faces, shaded by a light at the eye, painted farthest first."""
    if len(limbs) == 0:
        return
    faces = frustum_faces(limbs, samples)
    polygons = [faces.sides, faces.caps]
    limb_of = np.concatenate([faces.side_limb, faces.cap_limb])
    normal = np.concatenate([faces.side_normal, faces.cap_normal])
    centre = np.concatenate([faces.sides.mean(axis=1), faces.caps.mean(axis=1)])
    towards_eye = eye - centre
    distance = np.linalg.norm(towards_eye, axis=1)
    facing = np.einsum("ij,ij->i", normal, towards_eye) / distance
    uv = [project(p.reshape(-1, 3), camera, pose) for p in polygons]
    uv_polys = [u.reshape(len(p), -1, 2) for (u, _), p in zip(uv, polygons)]
    whole = np.concatenate([v.reshape(len(p), -1).all(axis=1) for (_, v), p in zip(uv, polygons)])
    visible = np.nonzero((facing > 0) & whole)[0]
    shade = _AMBIENT + (1 - _AMBIENT) * np.clip(facing, 0.0, 1.0)
    base = np.array([draw.limb_colour(n, lost) for n, lost in zip(limbs.names, limbs.lost)], dtype=np.float64)
    colours = np.clip(base[limb_of] * shade[:, None], 0, 255).astype(int)
    n_sides = len(faces.sides)
    drawn = visible[np.argsort(-distance[visible])]
    order = np.stack([(drawn >= n_sides).astype(int), np.where(drawn >= n_sides, drawn - n_sides, drawn)], axis=1)
    draw.paint_polygons(panel, uv_polys, order, colours[drawn], (colours[drawn] * 0.8).astype(int))

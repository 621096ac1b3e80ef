"""Settings of ``voodoo render``: panel size, depth colouring, the 3D view's virtual camera."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class RenderConfig:
    """How a frame's picture looks. Lengths in metres, angles in degrees, sizes in pixels.

    The picture is three panels side by side (colour, depth, 3D view), each ``panel_width`` x
    ``panel_height``. The 3D view looks at the person's root from ``view_distance`` away,
    ``view_azimuth_deg`` around the vertical from the direction towards the robot and
    ``view_elevation_deg`` above the horizontal.
    """

    panel_width: int = 480
    panel_height: int = 360
    depth_min: float = 0.5
    depth_max: float = 7.5
    depth_colormap: str = "bone"
    fill_alpha: float = 0.35
    ellipse_samples: int = 24
    view_azimuth_deg: float = 40.0
    view_elevation_deg: float = 20.0
    view_distance: float = 3.2
    view_fov_deg: float = 50.0
    grid_spacing: float = 0.5
    grid_extent: float = 3.0
    ray_overshoot: float = 0.5
    video_fps: float = 0.0

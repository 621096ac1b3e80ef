"""Which sensor inputs a run uses, and the pipeline that turns a frame into measurements.

The paper compares tracking on the same sequences with 3D data only, 2D data only and both
fused (section V); ``--inputs`` chooses one of these or names the sources one by one:

- ``tof``: ToF depth image -> free 3D points; where the session's background is known
  (``frontends/background.py``), the points in front of it are 3D points on the body
- ``stereo``: stereo disparity -> free 3D points, checked against the ToF image where both
  run; those in front of the ToF background are points on the body (``frontends/fusion.py``).
  Stereo without ToF stays free points: the stereo images get no background of their own.
- ``skin2d``: skin-colour face and hands -> point-to-line relations
- ``skin3d``: stereo points on the face and hand blobs -> points of the head and forearms
- ``external``: keypoints or markers of another detector -> line or point relations
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.frontends.external import (
    ExternalKeypoints,
    keypoint_relations,
    marker_relations,
    parse_external,
)
from voodoo_cli.frontends.background import BackgroundModel, tof_view
from voodoo_cli.frontends.fusion import stereo_limb_points, stereo_measurements, supported_rays, tof_in_rectified
from voodoo_cli.frontends.skin import LABELS, SkinObservation, SkinTracker, limb_points, line_relations
from voodoo_cli.frontends.stereo import (
    DisparityMatcher,
    StereoView,
    rectified_intrinsics,
    rectify,
    stereo_view,
    world_from_rectified,
)
from voodoo_cli.frontends.tof import TofView, tof_measurements
from voodoo_cli.recording.frames import Frame, Transform
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints, Measurements

SOURCES: tuple[str, ...] = ("tof", "stereo", "skin2d", "skin3d", "external")
PRESETS: dict[str, tuple[str, ...]] = {
    "3d": ("tof", "stereo"),
    "2d": ("skin2d",),
    "fused": SOURCES,
}


@dataclass(frozen=True)
class InputSelection:
    """The sources one run uses; ``name`` labels the run in evaluation tables."""

    sources: frozenset[str]
    name: str

    def __contains__(self, source: str) -> bool:
        return source in self.sources


def parse_inputs(text: str) -> InputSelection:
    """``3d``, ``2d``, ``fused`` or a list of sources (and presets), e.g. ``tof,skin2d``.

    Items are separated by ``,`` or ``+`` (so a selection's ``name`` parses back to it). Raises
    VoodooError naming the valid choices for an unknown or empty name.
    """
    items = [item.strip().lower() for item in str(text).replace("+", ",").split(",")]
    if not any(items):
        raise VoodooError(_choices("no input given"))
    sources: set[str] = set()
    for item in items:
        if item in PRESETS:
            sources.update(PRESETS[item])
        elif item in SOURCES:
            sources.add(item)
        else:
            raise VoodooError(_choices(f"unknown input {item!r}"))
    chosen = frozenset(sources)
    preset = [name for name, members in PRESETS.items() if frozenset(members) == chosen]
    name = preset[0] if preset else "+".join(s for s in SOURCES if s in chosen)
    return InputSelection(chosen, name)


def _choices(reason: str) -> str:
    return f"{reason}: choose {', '.join(PRESETS)} or a comma list of {', '.join(SOURCES)}"


def _pose(frame: Frame, frame_id: str) -> Transform:
    if frame_id not in frame.world_from_camera:
        raise VoodooError(f"no /tf_static transform world -> {frame_id!r} for a camera of the session")
    return frame.world_from_camera[frame_id]


def _add_points(m: Measurements, free: FreePoints, body: BodyPoints | None) -> None:
    m.free.append(free)
    if body is not None:
        m.body.append(body)


def image_roles(inputs: InputSelection) -> set[str]:
    """The images of a frame that the selected front-ends read (``Session.frames(images=...)``)."""
    roles = {"depth"} if "tof" in inputs else set()
    if "stereo" in inputs or "skin3d" in inputs:
        roles |= {"left", "right"}
    if "skin2d" in inputs:
        roles.add("left")
    return roles


class FrontEnds:
    """All selected front-ends; keeps the skin tracker's state (model, labels) over frames.

    ``background`` (the session's, :func:`voodoo_cli.frontends.background.session_background`)
    splits the depth points into points on the body and free points and gives the floor; it is
    used only where the ToF camera is among the inputs (it is made of its images).
    """

    def __init__(self, config: FrontendConfig, inputs: InputSelection,
                 background: BackgroundModel | None = None):
        self.config = config
        self.inputs = inputs
        self.background = background if "tof" in inputs else None
        self._matcher = DisparityMatcher(config.stereo) if "right" in image_roles(inputs) else None
        self.skin_tracker = SkinTracker(config.skin) if ("skin2d" in inputs or "skin3d" in inputs) else None
        #: The last frame's skin segmentation and labels (for inspection), None before any.
        self.last_skin: SkinObservation | None = None

    def measure(self, frame: Frame, previous_points: dict[str, np.ndarray] | None = None,
                person_points: np.ndarray | None = None) -> Measurements:
        """The measurements of one frame in world; a sensor missing in the frame adds nothing.

        ``previous_points`` are world positions (3,) of the tracker's last posture by model point
        name (``FACE_POINT``, ``HAND_POINTS``): they keep the face and hand labels on the person.
        ``person_points`` (N, 3) world points of a person tracked well in the last frame bound
        the stereo matching to the image window around them (``stereo.person_margin_m``); None
        (the first frame, a lost limb): the whole image.
        """
        floor = self.background.floor if self.background is not None else None
        m = Measurements(stamp=frame.stamp, floor=floor.as_tuple if floor is not None else None)
        tof = None
        if "tof" in self.inputs and frame.depth is not None:
            pose = _pose(frame, frame.depth.frame_id)
            tof = tof_view(frame.depth, pose, self.config, self.background)
            _add_points(m, *tof_measurements(tof, self.config.tof))
            m.viewpoints["tof"] = pose.translation
        view = self._stereo(frame, person_points)
        if view is not None and "stereo" in self.inputs:
            _add_points(m, *stereo_measurements(view, self._world_from_rect(frame), frame.left.camera,
                                                frame.right.camera, tof, self.background, self.config))
            m.viewpoints["stereo"] = _pose(frame, frame.left.frame_id).translation
        if self.skin_tracker is not None and frame.left is not None:
            self._measure_skin(frame, view, tof, previous_points, m)
        if "external" in self.inputs:
            self._measure_external(frame, m)
        return m

    def _stereo(self, frame: Frame, person_points: np.ndarray | None) -> StereoView | None:
        if self._matcher is None or frame.left is None or frame.right is None:
            return None
        return stereo_view(frame.left, frame.right, _pose(frame, frame.left.frame_id), self._matcher,
                           person_points)

    @staticmethod
    def _world_from_rect(frame: Frame) -> Transform:
        return world_from_rectified(frame.left.camera, _pose(frame, frame.left.frame_id))

    def _measure_skin(self, frame: Frame, view: StereoView | None, tof: TofView | None, previous_points,
                      m: Measurements) -> None:
        left = frame.left
        world_from_rect = self._world_from_rect(frame)
        k_rect = rectified_intrinsics(left.camera)
        rgb = view.left_rgb if view is not None else rectify(left)
        depth = view.depth if view is not None else None
        rect_from_world = world_from_rect.inverse()
        background = None
        if tof is not None:  # the ToF surface: the more accurate depth, and the static room
            seen = tof_in_rectified(tof, rect_from_world, k_rect, rgb.shape[:2])
            depth = seen.depth if depth is None else np.where(np.isfinite(seen.depth), seen.depth, depth)
            background = seen.background if tof.foreground is not None else None
        observation = self.skin_tracker.observe(rgb, k_rect, rect_from_world, previous_points, depth, background)
        self.last_skin = observation
        if not previous_points and (tof is not None or view is not None):
            # Labels guessed from the image layout alone are no measurement where 3D data can
            # find the person: the tracker starts on the 3D data, and the labels follow it.
            return
        if "skin2d" in self.inputs:
            relations = line_relations(observation.features, k_rect, world_from_rect, self.config.skin)
            if relations is not None:
                depths = np.array([observation.features[label].blob.depth_m for label in LABELS
                                   if label in observation.features], dtype=np.float64)
                m.line_relations.append(supported_rays(relations, previous_points, tof, depths,
                                                       world_from_rect.rotation[:, 2], self.config))
        if "skin3d" in self.inputs and view is not None:
            m.limb.extend(stereo_limb_points(limb_points(observation, view, self.config.skin), world_from_rect,
                                             left.camera, frame.right.camera, self.config))

    def _measure_external(self, frame: Frame, m: Measurements) -> None:
        for message in frame.external:
            item = parse_external(message)
            if isinstance(item, ExternalKeypoints):
                lines = keypoint_relations(item, frame, self.config.external)
                if lines is not None:
                    m.line_relations.append(lines)
            else:
                points = marker_relations(item, frame, self.config.external)
                if points is not None:
                    m.point_relations.append(points)

"""One frame's picture (three panels side by side) and the run's output: a folder of PNGs and
an optional mp4 video.

Typical use, once per frame of a run (or :func:`render_frames` on an iterable of the same)::

    with FrameWriter(out_dir, every=k, video=path) as writer:
        for frame, posture, measurements in run:
            if writer.wants(frame.index):
                writer.write(frame.index, frame.stamp,
                             render_frame(frame, posture, shapes, measurements, config))
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import cv2
import numpy as np

from voodoo_cli.atomic import TemporaryBeside, write_bytes_atomically
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import Frame
from voodoo_cli.render.config import RenderConfig
from voodoo_cli.render.draw import colormap_code
from voodoo_cli.render.scene import correspondences_of, placed_limbs
from voodoo_cli.render.views import colour_panel, depth_panel, scene_panel
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import limb_shapes

#: Frames per second of a video whose frames all carry one stamp (a single picture).
_FALLBACK_FPS = 10.0


def check_config(config: RenderConfig) -> None:
    """Raise VoodooError naming the first setting that cannot be drawn."""
    if config.panel_width < 64 or config.panel_height < 64:
        raise VoodooError("render.panel_width and render.panel_height must be at least 64 pixels")
    if config.panel_width % 2 or config.panel_height % 2:
        raise VoodooError("render.panel_width and render.panel_height must be even (video codecs need it)")
    if not config.depth_max > config.depth_min:
        raise VoodooError("render.depth_max must be greater than render.depth_min")
    colormap_code(config.depth_colormap)
    if not 0.0 <= config.fill_alpha <= 1.0:
        raise VoodooError("render.fill_alpha must lie in [0, 1]")
    if config.ellipse_samples < 3:
        raise VoodooError("render.ellipse_samples must be at least 3")
    if not config.view_distance > 0:
        raise VoodooError("render.view_distance must be positive")
    if not 1.0 <= config.view_fov_deg <= 170.0:
        raise VoodooError("render.view_fov_deg must lie in [1, 170]")
    if not (config.grid_spacing > 0 and config.grid_extent >= 0):
        raise VoodooError("render.grid_spacing must be positive and render.grid_extent not negative")
    if config.video_fps < 0:
        raise VoodooError("render.video_fps must not be negative (0: from the stamps)")


def render_frame(frame: Frame, posture, model_shapes, measurements: Measurements | None = None,
                 config: RenderConfig | None = None) -> np.ndarray:
    """The picture of one frame like the paper's Fig. 4: (panel_height, 3 * panel_width, 3)
    uint8 RGB, the colour panel, the depth panel and the 3D view from left to right.

    ``posture``: the tracker's ``Posture`` of the frame (or one read from a track: ``limb_poses``,
    ``joints``, optional ``points``, ``fits`` and ``correspondences``), None where there is none.
    ``model_shapes``: the limbs' frustums, a body model or ``{limb: (a0, b0, a1, b1, length)}``.
    ``measurements``: the frame's tracker input, for the measured rays (optional).
    """
    config = config or RenderConfig()
    check_config(config)
    limbs = placed_limbs(posture, limb_shapes(model_shapes))
    corr = correspondences_of(posture)
    return np.hstack([
        colour_panel(frame, posture, limbs, measurements, config),
        depth_panel(frame, posture, limbs, corr, config),
        scene_panel(frame, posture, limbs, corr, measurements, config),
    ])


def render_frames(items: Iterable[tuple[Frame, object, object, Measurements | None]], out_dir: Path, every: int = 1,
                  video: Path | None = None, config: RenderConfig | None = None) -> list[Path]:
    """Render a run: ``items`` yields ``(frame, posture, model_shapes, measurements)`` per frame
    (see :func:`render_frame`); every ``every``-th frame by ``frame.index`` becomes a PNG in
    ``out_dir``, and all of them the video where one is given. Returns the PNG paths."""
    config = config or RenderConfig()
    check_config(config)
    with FrameWriter(out_dir, every, video, config.video_fps) as writer:
        for frame, posture, shapes, measurements in items:
            if writer.wants(frame.index):
                writer.write(frame.index, frame.stamp, render_frame(frame, posture, shapes, measurements, config))
    return writer.written


def frame_name(index: int) -> str:
    """The PNG name of frame ``index``: ``frame_000123.png``."""
    return f"frame_{index:06d}.png"


class FrameWriter:
    """Writes every ``every``-th frame's picture as ``out_dir/frame_NNNNNN.png`` and, where
    ``video`` is given, all written pictures as an mp4 (``mp4v``) when the ``with`` block ends
    cleanly.

    Each PNG is written under a temporary name and renamed into place, so a file with a frame's
    name is always whole. The video's frame rate is ``fps``, or with 0 one over the median step
    between the written frames' stamps. All pictures of a run must have one size.
    """

    def __init__(self, out_dir: Path, every: int = 1, video: Path | None = None, fps: float = 0.0):
        if every < 1:
            raise VoodooError(f"--every must be at least 1, not {every}")
        if fps < 0:
            raise VoodooError("video frame rate must not be negative")
        if video is not None and Path(video).suffix.lower() != ".mp4":
            raise VoodooError(f"video {video} must be an .mp4 file")
        self.out_dir = Path(out_dir)
        self.every = int(every)
        self.video = Path(video) if video is not None else None
        self.fps = float(fps)
        self.written: list[Path] = []
        self.stamps: list[float] = []
        self._shape: tuple[int, ...] | None = None

    def __enter__(self) -> "FrameWriter":
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            if self.video is not None:
                self.video.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise VoodooError(f"cannot create output folder: {exc}") from None
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and self.video is not None:
            self.write_video()

    def wants(self, index: int) -> bool:
        """Whether frame ``index`` is one to render (every ``every``-th, starting at 0)."""
        return index % self.every == 0

    def write(self, index: int, stamp: float, picture: np.ndarray) -> Path:
        """Write one frame's (H, W, 3) uint8 RGB picture; returns the PNG's path."""
        picture = np.asarray(picture)
        if picture.dtype != np.uint8 or picture.ndim != 3 or picture.shape[2] != 3:
            raise ValueError(f"a picture must be (H, W, 3) uint8, not {picture.shape} {picture.dtype}")
        if self._shape is None:
            self._shape = picture.shape
        elif picture.shape != self._shape:
            raise ValueError(f"picture of frame {index} is {picture.shape}, the run's are {self._shape}")
        ok, png = cv2.imencode(".png", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
        if not ok:
            raise VoodooError(f"could not encode the picture of frame {index} as PNG")
        path = self.out_dir / frame_name(index)
        write_bytes_atomically(path, png.tobytes())
        self.written.append(path)
        self.stamps.append(float(stamp))
        return path

    def video_fps(self) -> float:
        """The video's frame rate: the given one, else from the written frames' stamps."""
        if self.fps > 0:
            return self.fps
        steps = np.diff(np.asarray(self.stamps, dtype=np.float64))
        steps = steps[steps > 0]
        return float(1.0 / np.median(steps)) if len(steps) else _FALLBACK_FPS

    def write_video(self) -> None:
        """Encode the written PNGs, in order, into the video (under a temporary name first)."""
        if self.video is None or not self.written:
            return
        h, w = self._shape[:2]
        # OpenCV picks the container by the suffix, so the temporary name keeps ".mp4".
        with TemporaryBeside(self.video, suffix=".part.mp4") as temporary:
            writer = cv2.VideoWriter(str(temporary), cv2.VideoWriter_fourcc(*"mp4v"), self.video_fps(),
                                     (w, h))
            try:
                if not writer.isOpened():
                    raise VoodooError(f"OpenCV cannot write an mp4v video to {self.video}")
                for path in self.written:
                    writer.write(cv2.imread(str(path), cv2.IMREAD_COLOR))
            finally:
                writer.release()

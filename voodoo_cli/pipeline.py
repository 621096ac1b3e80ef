"""One session through every stage: recording -> frames -> measurements -> tracker -> writers.

The CLI's ``track``, ``render`` and ``evaluate`` commands call these functions; nothing here
parses options or prints.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from voodoo_cli import release_free_heap
from voodoo_cli.config import Config
from voodoo_cli.frontends.background import session_background
from voodoo_cli.frontends.inputs import FrontEnds, InputSelection, image_roles
from voodoo_cli.prefetch import MeasuredFrames
from voodoo_cli.recording.frames import Frame
from voodoo_cli.recording.session import Session
from voodoo_cli.tracker.batch import backward_filled
from voodoo_cli.tracker.body_size import body_record
from voodoo_cli.tracker.measurements import Measurements
from voodoo_cli.tracker.model import BodyModel, limb_shapes
from voodoo_cli.tracker.tracker import Posture, Tracker
from voodoo_cli.tracks.writer import TrackWriter


#: ``track_session`` gives freed heap memory back to the kernel every this many frames.
TRIM_EVERY_FRAMES = 250


@dataclass
class TrackStep:
    """One tracked frame: what was read, what was measured, what was fitted."""

    frame: Frame
    measurements: Measurements
    posture: Posture
    model: BodyModel  #: the body model as fitted in this frame (its scale is set at initialisation)

    @property
    def failed(self) -> bool:
        """The fit failed: no person yet, or some limb lost."""
        return not self.posture.initialised or any(f.lost for f in self.posture.fits.values())


@dataclass
class TrackSummary:
    """What ``voodoo track`` did with one session."""

    session: Path
    tracks: Path  #: tracks.mcap
    csv: Path  #: tracks.csv
    frames: int
    failed_frames: int
    mean_residual_m: float  #: mean over frames of the limbs' mean residual (NaN without any)
    wall_s: float
    recording_s: float  #: the span of the tracked stamps plus one frame period
    #: the body's estimated dimensions at the end (the ``voodoo.body`` metadata record)
    body: dict[str, str] = field(default_factory=dict)

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else float("nan")

    @property
    def realtime_factor(self) -> float:
        """Recording time per wall-clock time (above 1: faster than real time)."""
        return self.recording_s / self.wall_s if self.wall_s > 0 else float("nan")


def expected_frames(session: Session) -> int | None:
    """How many frames the session yields (the driving stream's message count), None if unknown."""
    if session.driver is None:
        return None
    topic = session.roles[session.driver]
    return next((t.count for t in session.topics if t.name == topic), None)


def track_steps(session: Session, config: Config, inputs: InputSelection,
                keep_images: bool = True) -> Iterator[TrackStep]:
    """Track every frame of ``session`` in order; frames before the person is found (or after
    a loss) are tracked backwards too from the next confident frame (``tracker.batch``).
    ``keep_images`` False: the steps' frames may come without their images (cheaper to pass
    from the front-end process)."""
    steps = forward_steps(session, config, inputs, keep_images)
    if config.tracker.backward_pass:
        steps = backward_filled(steps, lambda: Tracker(config), config.tracker)
    return steps


def forward_steps(session: Session, config: Config, inputs: InputSelection,
                  keep_images: bool = True) -> Iterator[TrackStep]:
    """Track every frame of ``session`` in order; the previous posture steers the skin labels
    (with ``frontends.prefetch`` the one before it: the next frame is measured meanwhile)."""
    background = (session_background(session.path, config.recording, config.frontends)
                  if config.frontends.background.enabled and "tof" in inputs else None)
    frontends = FrontEnds(config.frontends, inputs, background)
    tracker = Tracker(config)
    # without the images kept, only what the front-ends read is read (tof alone: no stereo pair)
    frames = (session.frames() if keep_images else
              session.frames(images=image_roles(inputs), ground_truth=False, external="external" in inputs))
    with MeasuredFrames(frames, frontends.measure, config.frontends.prefetch,
                        config.frontends.prefetch_process, keep_images) as measured:
        for frame, measurements in measured:
            posture = tracker.step(measurements)
            step = TrackStep(frame, measurements, posture, tracker.model)
            # a well-tracked person bounds the stereo matching to the image around them
            measured.tell(posture.points or None,
                          None if step.failed else np.array(list(posture.points.values())))
            yield step


def _mean_residual(posture: Posture) -> float:
    values = [f.residual for f in posture.fits.values() if np.isfinite(f.residual)]
    return float(np.mean(values)) if values else float("nan")


def track_session(
    session_path: Path,
    config: Config,
    out_dir: Path,
    inputs: InputSelection,
    *,
    advance: Callable[[int], None] | None = None,
    session: Session | None = None,
) -> TrackSummary:
    """Track a session into ``out_dir/tracks.mcap`` and ``out_dir/tracks.csv`` (whole or not at all).

    ``advance(1)`` is called after each frame (a progress bar). Bad input raises VoodooError.
    """
    session = session or Session.open(Path(session_path), config.recording)
    frames = failed = 0
    # the mean residual as a running sum: nothing kept grows with the session's length
    residual_sum, residual_frames = 0.0, 0
    first = last = None
    start = time.perf_counter()
    with TrackWriter(out_dir, config=config.tracks) as writer:
        if session.sequence:
            writer.add_metadata("voodoo.sequence", session.sequence)
        writer.add_metadata("voodoo.track", {"session": str(session_path), "inputs": inputs.name})
        model = None
        for step in track_steps(session, config, inputs, keep_images=False):
            # the model changes between frames (scale at initialisation, limbs added or removed)
            writer.write(step.posture, None if step.model is model else limb_shapes(step.model),
                         stamp_ns=step.frame.stamp_ns)
            model = step.model
            frames += 1
            if frames % TRIM_EVERY_FRAMES == 0:
                release_free_heap()
            failed += step.failed
            residual = _mean_residual(step.posture)
            if np.isfinite(residual):
                residual_sum += residual
                residual_frames += 1
            first = step.frame.stamp if first is None else first
            last = step.frame.stamp
            if advance is not None:
                advance(1)
        body = body_record(model) if model is not None else {}
        if body:
            writer.add_metadata("voodoo.body", body)
    wall = time.perf_counter() - start
    span = (last - first + session.frame_period) if frames else 0.0
    return TrackSummary(
        session=Path(session_path),
        tracks=Path(out_dir) / "tracks.mcap",
        csv=Path(out_dir) / "tracks.csv",
        frames=frames,
        failed_frames=failed,
        mean_residual_m=residual_sum / residual_frames if residual_frames else float("nan"),
        wall_s=wall,
        recording_s=span,
        body=body,
    )


def render_session(
    session: Session,
    config: Config,
    out_dir: Path,
    inputs: InputSelection,
    *,
    every: int = 1,
    video: Path | None = None,
    tracks: Path | None = None,
    advance: Callable[[int], None] | None = None,
) -> list[Path]:
    """Pictures like the paper's Fig. 4 of every ``every``-th frame into ``out_dir`` (and a video).

    With ``tracks`` (a tracks.mcap) the postures are read from it, without correspondences;
    otherwise every frame is tracked here (tracking needs every frame, drawing only some).
    """
    from voodoo_cli.render.compose import render_frames
    from voodoo_cli.render.tracks import TrackPostures

    if tracks is not None:
        track = TrackPostures.read(tracks, config.model)
        tolerance = session.frame_period / 2 or 1e-3
        items = ((frame, *track.at(frame.stamp, tolerance=tolerance), None) for frame in session.frames())
    else:
        items = ((step.frame, step.posture, step.model, step.measurements)
                 for step in track_steps(session, config, inputs))

    def counted(steps):
        for item in steps:
            yield item
            if advance is not None:  # the frame was drawn (or skipped) when the next is asked for
                advance(1)

    return render_frames(counted(items), out_dir, every, video, config.render)

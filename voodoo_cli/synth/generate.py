"""Sessions with ground truth: a subject performs a movement in a room, the robot's sensors see it.

A sequence is fixed by (movement, subject index, seed): the motion library's motion of that
subject, where the person stands and how the room looks, and every sensor's noise; rendering the
same sequence twice gives the same bytes. The ten subjects are a fixed cast (``make_subjects``
with seed 0), so ``s03`` is the same person in every movement and every set.

Frames run at the ToF rate; the stereo pair at the same rate or at a whole fraction of it.
Stamps are ``scene.start_stamp_s`` plus the time into the sequence.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from voodoo_cli.atomic import remove_temporaries
from voodoo_cli.cluster import resume_record, run_tasks
from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.motion import Motion, rot_z
from voodoo_cli.motion.movements import MOVEMENTS, default_mocap_dir, make_motion, mocap_clips
from voodoo_cli.motion.subjects import Subject, make_subjects
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.recording.writer import SessionWriter
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.synth.body import BodyTemplate, build_body
from voodoo_cli.synth.cameras import SensorHead, sensor_head
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.render import RenderedFrame, Renderer, millimetres_from_depth
from voodoo_cli.synth.room import build_chair, build_room
from voodoo_cli.synth.plan import CAST, SequencePlan, realise_plan
from voodoo_cli.synth.surface import empty_mesh, merge
from voodoo_cli.synth.wide import wide_plans

#: Nearest distance of the person's pelvis to the robot along its view (walks come closer).
NEAREST_M = 1.8


@dataclass(frozen=True)
class SynthSequence:
    """Everything that stays fixed through one sequence.

    ``subject``, ``motion`` and ``body`` are None in a scene without anybody; ``others`` are
    further people (body, placed motion) that are seen but have no ground truth; ``extra`` are
    further ``voodoo.sequence`` keys (a planned sequence's record of what it drew);
    ``noise_stream`` seeds the sensor noise of every frame.
    """

    movement: str
    subject_index: int | None
    seed: int
    subject: Subject | None
    motion: Motion | None  #: placed in the room, facing the robot
    body: BodyTemplate | None
    head: SensorHead
    renderer: Renderer
    distance_m: float
    yaw_deg: float
    motion_source: str  #: "procedural" or "mocap"
    noise_stream: tuple[int, ...]
    others: tuple[tuple[BodyTemplate, Motion], ...] = ()
    extra: dict[str, str] = dataclasses.field(default_factory=dict)

    def metadata(self, config: SynthConfig, stereo_rate_hz: float) -> dict[str, str]:
        """The ``voodoo.sequence`` record (all values strings)."""
        s = self.subject
        return {
            "movement": self.movement,
            "subject": s.name if s else "none",
            "subject_index": str(self.subject_index) if s else "",
            "seed": str(self.seed),
            "height_m": f"{s.height_m:.3f}" if s else "",
            "build": f"{s.build:.3f}" if s else "",
            "skin_rgb": ",".join(f"{c:.3f}" for c in s.skin_rgb) if s else "",
            "duration_s": f"{config.duration_s:g}",
            "tof_rate_hz": f"{config.tof.rate_hz:g}",
            "stereo_rate_hz": f"{stereo_rate_hz:g}",
            "distance_m": f"{self.distance_m:.3f}" if s else "",
            "yaw_deg": f"{self.yaw_deg:.1f}" if s else "",
            "motion_source": self.motion_source,
            "generator": "voodoo synth",
            **self.extra,
        }


def _sequence_stream(movement: str, subject_index: int, seed: int) -> tuple[int, int, int]:
    return (seed, MOVEMENTS.index(movement), subject_index)


def frame_rngs(seq: SynthSequence, index: int) -> list[np.random.Generator]:
    """Noise generators of the ToF, left and right camera for frame ``index`` of ``seq``; a
    frame's noise depends only on the sequence and its index, not on the frames before it."""
    return [np.random.default_rng([*seq.noise_stream, 1, index, camera]) for camera in range(3)]


def place_motion(motion: Motion, rng: np.random.Generator, config: SynthConfig) -> tuple[Motion, float, float]:
    """The library motion turned to face the robot (with some jitter) and put in front of it.

    The pelvis path's bounding box is centred at a distance drawn from ``scene.distance_m`` and
    a lateral offset within ``scene.lateral_m``, then pushed back where it would come nearer
    than :data:`NEAREST_M`. Returns the placed motion, the pelvis's distance in front of the
    robot at the start (m) and the yaw (degrees).
    """
    scene = config.scene
    yaw = np.pi + np.radians(rng.uniform(-scene.yaw_jitter_deg, scene.yaw_jitter_deg))
    distance = float(rng.uniform(*scene.distance_m))
    lateral = float(rng.uniform(-scene.lateral_m, scene.lateral_m))
    rot = rot_z(yaw)
    path = motion.joints[:, 0, :2] @ rot[:2, :2].T
    centre = 0.5 * (path.min(axis=0) + path.max(axis=0))
    shift = np.array([distance, lateral]) - centre
    shift[0] += max(0.0, NEAREST_M - (path[:, 0] + shift[0]).min())
    if np.ptp(path[:, 1]) > 2 * scene.lateral_m:
        shift[1] = -centre[1]
    placed = motion.transformed(rot, np.array([shift[0], shift[1], 0.0]))
    return placed, float(placed.joints[0, 0, 0]), float(np.degrees(yaw))


def prepare_sequence(movement: str, subject_index: int, seed: int, config: SynthConfig) -> SynthSequence:
    """Subject, placed motion, room, sensors and renderer of one sequence."""
    if movement not in MOVEMENTS:
        raise VoodooError(f"unknown movement {movement!r}: choose one of {', '.join(MOVEMENTS)}")
    if subject_index < 0:
        raise VoodooError(f"subject index must be 0 or more, not {subject_index}")
    # the default set's cast keeps the proportions it was generated with (the wide set varies them)
    subject = make_subjects(max(CAST, subject_index + 1), seed=0, varied=False)[subject_index]
    mocap = default_mocap_dir()
    motion = make_motion(movement, subject, seed=seed, duration_s=config.duration_s,
                         fps=config.tof.rate_hz, mocap_dir=mocap)
    source = "mocap" if seed % 2 == 1 and mocap_clips(movement, mocap) else "procedural"
    stream = _sequence_stream(movement, subject_index, seed)
    rng = np.random.default_rng([*stream, 0])
    placed, distance, yaw = place_motion(motion, rng, config)
    room_seed = int(rng.integers(2**31))
    static = [build_room(room_seed)]
    if "chair" in placed.props:
        static.append(build_chair(placed.props["chair"], room_seed))
    head = sensor_head(config.head, config.tof, config.stereo)
    return SynthSequence(
        movement=movement, subject_index=subject_index, seed=seed, subject=subject, motion=placed,
        body=build_body(subject), head=head, renderer=Renderer(merge(static), head, config),
        distance_m=distance, yaw_deg=yaw, motion_source=source, noise_stream=stream,
    )


#: Tag of the noise streams of planned sequences (default-set streams start with a seed, then
#: a movement index below 10).
_PLANNED_STREAM = 7000


def prepare_planned(plan: SequencePlan, config: SynthConfig | None = None) -> SynthSequence:
    """Subjects, placed motions, room, sensors and renderer of a planned sequence; ``config``
    gives the sensors' faults (its camera, rates, head and duration come from ``plan``)."""
    config = plan.sensor_config(config or SynthConfig())
    realised = realise_plan(plan, config)
    head = plan.head(config)
    bodies = [build_body(s) for s in realised.subjects]
    first = realised.motions[0] if realised.motions else None
    return SynthSequence(
        movement=plan.movement, subject_index=plan.subject_index, seed=plan.seed,
        subject=realised.subjects[0] if realised.subjects else None, motion=first,
        body=bodies[0] if bodies else None, head=head, renderer=Renderer(realised.static, head, config),
        distance_m=float(first.joints[0, 0, 0]) if first is not None else 0.0, yaw_deg=plan.yaw_deg,
        motion_source=realised.motion_source, noise_stream=(plan.seed, _PLANNED_STREAM, plan.index),
        others=tuple(zip(bodies[1:], realised.motions[1:])), extra=realised.metadata,
    )


def pose_at(motion: Motion, time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Joints (16, 3) and orientations (16, 3, 3) at ``time_s``, interpolated between frames
    (orientations blended and made orthonormal again); held at the ends."""
    x = np.clip(time_s * motion.fps, 0.0, motion.joints.shape[0] - 1)
    i = int(np.floor(x))
    w = x - i
    if w < 1e-9:
        return motion.joints[i], motion.orientations[i]
    j = min(i + 1, motion.joints.shape[0] - 1)
    joints = (1 - w) * motion.joints[i] + w * motion.joints[j]
    blend = (1 - w) * motion.orientations[i] + w * motion.orientations[j]
    u, _, vt = np.linalg.svd(blend)
    return joints, u @ vt


def _frames(seq: SynthSequence, config: SynthConfig, times_s: Sequence[float],
            stereo_every: int | None) -> Iterator[RenderedFrame]:
    """Render ``times_s``; the stereo pair at every ``stereo_every``-th one (None: at each)."""
    start = config.scene.start_stamp_s
    for index, t in enumerate(times_s):
        rngs = frame_rngs(seq, index)
        truth, mesh = None, empty_mesh()
        if seq.motion is not None:
            joints, orientations = pose_at(seq.motion, float(t))
            truth = {name: joints[k].astype(np.float64) for k, name in enumerate(JOINT_NAMES)}
            mesh = seq.body.pose(joints, orientations)
        if seq.others:
            mesh = merge([mesh] + [body.pose(*pose_at(motion, float(t))) for body, motion in seq.others])
        yield seq.renderer.render(
            mesh, rngs, index=index, stamp=start + float(t),
            ground_truth=truth, stereo=stereo_every is None or index % stereo_every == 0,
        )


def frame_times(config: SynthConfig) -> np.ndarray:
    """(N,) seconds into the sequence of its ToF frames."""
    return np.arange(int(round(config.duration_s * config.tof.rate_hz))) / config.tof.rate_hz


def synthetic_frames(movement: str, subject_index: int = 0, *, seed: int = 0,
                     times_s: Sequence[float] | None = None,
                     config: SynthConfig | None = None) -> Iterator[RenderedFrame]:
    """Rendered frames (all cameras) of one sequence, without writing a file.

    ``times_s``: seconds into the sequence (default every ToF frame of ``config.duration_s``).
    Frame ``index`` counts the given times; the noise of a frame depends on its index.
    """
    config = config or SynthConfig()
    seq = prepare_sequence(movement, subject_index, seed, config)
    times = frame_times(config) if times_s is None else np.asarray(times_s, dtype=float)
    yield from _frames(seq, config, times, None)


def _stereo_every(config: SynthConfig) -> int:
    ratio = config.tof.rate_hz / config.stereo.rate_hz
    if config.stereo.rate_hz <= 0 or abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise VoodooError(
            f"stereo rate {config.stereo.rate_hz:g} Hz must be the ToF rate {config.tof.rate_hz:g} Hz "
            "divided by a whole number"
        )
    return int(round(ratio))


def generate_session(path: Path, movement: str, subject_index: int, *, seed: int = 0,
                     config: SynthConfig | None = None) -> Path:
    """Write one sequence as a session file (recording-format.md) with ground truth; returns
    ``path``. The file appears whole or not at all."""
    config = config or SynthConfig()
    _check_frames(config)
    return write_sequence(Path(path), prepare_sequence(movement, subject_index, seed, config), config)


def generate_planned(path: Path, plan: SequencePlan, config: SynthConfig | None = None, *,
                     frames: int | None = None) -> Path:
    """Write a planned sequence (only its first ``frames`` frames, if given) as a session file."""
    config = plan.sensor_config(config or SynthConfig())
    _check_frames(config)
    return write_sequence(Path(path), prepare_planned(plan, config), config, frames=frames)


def planned_frames(plan: SequencePlan, *, times_s: Sequence[float] | None = None,
                   config: SynthConfig | None = None) -> Iterator[RenderedFrame]:
    """Rendered frames of a planned sequence without writing a file (see
    :func:`synthetic_frames`)."""
    config = plan.sensor_config(config or SynthConfig())
    seq = prepare_planned(plan, config)
    times = frame_times(config) if times_s is None else np.asarray(times_s, dtype=float)
    yield from _frames(seq, config, times, None)


def _check_frames(config: SynthConfig) -> None:
    _stereo_every(config)
    if len(frame_times(config)) < 1:
        raise VoodooError(f"a sequence of {config.duration_s:g} s has no frame at {config.tof.rate_hz:g} Hz")


def write_sequence(path: Path, seq: SynthSequence, config: SynthConfig, *, frames: int | None = None) -> Path:
    """Write ``seq`` (its first ``frames`` frames, if given) to ``path``, whole or not at all."""
    every = _stereo_every(config)
    times = frame_times(config)[:frames]
    topics = RecordingConfig()
    head = seq.head
    start = config.scene.start_stamp_s
    mono = config.stereo.right_encoding == "mono8"
    if config.stereo.right_encoding not in ("rgb8", "mono8"):
        raise VoodooError(f"right image encoding must be rgb8 or mono8, not {config.stereo.right_encoding!r}")
    with SessionWriter(Path(path), topics) as writer:
        writer.add_metadata("voodoo.sequence", seq.metadata(config, config.tof.rate_hz / every))
        writer.write_static_transforms(start, head.world_from_camera())
        for rendered in _frames(seq, config, times, every):
            frame = rendered.frame
            stamp = frame.stamp
            writer.write_camera_info(topics.depth_info_topic, stamp, head.tof.model)
            writer.write_image(topics.depth_topic, stamp, head.tof.frame_id,
                               millimetres_from_depth(frame.depth.depth), "16UC1")
            if frame.left is not None:
                writer.write_camera_info(topics.left_info_topic, stamp, head.left.model)
                writer.write_image(topics.left_topic, stamp, head.left.frame_id, frame.left.rgb, "rgb8")
                writer.write_camera_info(topics.right_info_topic, stamp, head.right.model)
                right = frame.right.rgb[:, :, 0] if mono else frame.right.rgb
                writer.write_image(topics.right_topic, stamp, head.right.frame_id, right,
                                   "mono8" if mono else "rgb8")
            if frame.ground_truth is not None:
                writer.write_ground_truth(stamp, frame.ground_truth)
    return Path(path)


def sequence_name(movement: str, subject_index: int) -> str:
    """File name of a sequence of the set: ``<movement>_s<NN>.mcap``."""
    return f"{movement}_s{subject_index:02d}.mcap"


def _job(args: tuple[Path, str, int, int, SynthConfig] | tuple[Path, SequencePlan, SynthConfig],
         config: SynthConfig) -> Path:
    path = args[0]
    remove_temporaries(path)  # left by a killed worker of an earlier run
    if isinstance(args[1], SequencePlan):
        return generate_planned(path, args[1], config)
    _, movement, subject_index, seed, _ = args
    return generate_session(path, movement, subject_index, seed=seed, config=config)


def dataset_jobs(out_dir: Path, config: SynthConfig) -> list[tuple]:
    """(path, movement, subject index, seed, config) of every sequence of the default set, or
    (path, plan, config) of every sequence of the wide set (``config.sequence_set``).

    Sequence seeds are ``config.seed + subject index``, so that the motion library alternates
    between motion capture clips (odd seeds) and its procedural motions across subjects.
    """
    if config.sequence_set == "wide":
        return [(Path(out_dir) / f"{plan.name}.mcap", plan, config) for plan in wide_plans(config)]
    if config.sequence_set != "default":
        raise VoodooError(f"unknown sequence set {config.sequence_set!r}: choose default or wide")
    movements = list(config.movements) or list(MOVEMENTS)
    unknown = [m for m in movements if m not in MOVEMENTS]
    if unknown:
        raise VoodooError(f"unknown movement {unknown[0]!r}: choose among {', '.join(MOVEMENTS)}")
    if config.subjects < 1:
        raise VoodooError(f"need at least one subject, not {config.subjects}")
    return [(Path(out_dir) / sequence_name(m, s), m, s, config.seed + s, config)
            for m in movements for s in range(config.subjects)]


#: Where a generated set records the voodoo and settings that made its files (see resume).
SET_RECORD = "voodoo-synth.json"
#: Settings that choose which sequences make the set, or how fast, not what a file holds.
_NOT_CONTENT = ("movements", "subjects", "threads", "demo")


def generate_dataset(out_dir: Path, config: SynthConfig | None = None, *, workers: int | None = None,
                     scheduler: str | None = None, fresh: bool = False,
                     on_done: Callable[[Path], None] | None = None) -> list[Path]:
    """Write the set (``config.movements`` x ``config.subjects``, default 10 x 10 = 100
    sequences) into ``out_dir``, one process per core (or ``workers``), or on the Dask cluster
    at ``scheduler`` (voodoo_cli.cluster); ``on_done`` is called with each finished file.
    Returns the paths in set order.

    Resume: files that an earlier run of the same voodoo and settings finished in ``out_dir``
    (``voodoo-synth.json``) are kept and count as done at once; ``fresh`` writes all again.
    """
    config = config or SynthConfig()
    _stereo_every(config)
    out_dir = Path(out_dir)
    jobs = dataset_jobs(out_dir, config)
    settings = {k: v for k, v in dataclasses.asdict(config).items() if k not in _NOT_CONTENT}
    resumable = resume_record(out_dir / SET_RECORD, settings, fresh=fresh)
    todo = []
    for job in jobs:
        if resumable and job[0].is_file():
            if on_done:
                on_done(job[0])
        else:
            job[0].unlink(missing_ok=True)  # of other settings: must not survive into a resume
            todo.append(job)
    run_tasks(_job, todo, [job[0].stem for job in todo], config, scheduler=scheduler, workers=workers,
              on_done=(lambda i, path: on_done(path)) if on_done else None)
    return [job[0] for job in jobs]


def demo_config(config: SynthConfig | None = None) -> SynthConfig:
    """The settings of the bundled demo: ``config.demo`` applied to ``config``."""
    config = config or SynthConfig()
    demo = config.demo
    return dataclasses.replace(
        config,
        duration_s=demo.duration_s,
        stereo=dataclasses.replace(config.stereo, rate_hz=demo.stereo_rate_hz,
                                   right_encoding=demo.right_encoding),
    )


def generate_demo(path: Path, config: SynthConfig | None = None) -> Path:
    """Write the short demo session (``config.demo``) to ``path``."""
    config = demo_config(config)
    return generate_session(Path(path), config.demo.movement, config.demo.subject,
                            seed=config.demo.seed, config=config)

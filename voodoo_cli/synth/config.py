"""Settings of the session generator: sensors, their faults, the scene, the 100-sequence set and
the wide set.

Units: metres, seconds, degrees where a key ends in ``_deg``; image noise in grey levels (0..255).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class ToFConfig:
    """The time-of-flight camera (a SwissRanger like the paper's) and its faults."""

    width: int = 160
    height: int = 124
    #: Horizontal field of view; square pixels give the vertical one (about 38 deg at 160 x 124).
    fov_x_deg: float = 47.5
    range_min_m: float = 0.5
    #: Also the unambiguous range of the modulation: sub-ray phases mix on this wavelength.
    range_max_m: float = 7.5
    rate_hz: float = 20.0
    #: Sub-rays per side cast for pixels at depth edges; their phases mix into flying pixels.
    edge_subsamples: int = 3
    #: A pixel is at a depth edge where its 3 x 3 neighbourhood spans more than this distance.
    edge_threshold_m: float = 0.04
    #: Range noise std of a frontal target of IR reflectivity 0.5 at 2 m; std grows as
    #: 1 / sqrt(amplitude), that is linearly with range and at grazing or dark surfaces.
    noise_at_2m_m: float = 0.01
    #: Pixels whose amplitude (relative to that target at 2 m) is below this give no return.
    min_amplitude: float = 0.015
    #: Fraction of pixels that give no return at random.
    dropout_rate: float = 0.003


@dataclass
class StereoConfig:
    """The rectified stereo pair (a mega-d like the paper's)."""

    width: int = 320
    height: int = 240
    fov_x_deg: float = 58.0
    baseline_m: float = 0.09
    rate_hz: float = 20.0
    #: Optical blur (Gaussian std in pixels) before sensor noise.
    blur_px: float = 0.6
    #: Sensor noise std in grey levels.
    noise_levels: float = 2.0
    #: Encoding written for the right image: rgb8 or mono8 (grey is what stereo matching needs
    #: and a third of the bytes; the skin-colour cue uses the left image).
    right_encoding: str = "mono8"


@dataclass
class SensorHeadConfig:
    """Where the sensors sit on the robot (at the world origin, looking along +x)."""

    height_m: float = 1.4
    #: How far the head looks down.
    pitch_deg: float = 10.0
    #: Position of the ToF camera relative to the left stereo camera, in the head frame
    #: (x forward, y left, z up): below the stereo pair, between its cameras.
    tof_offset_m: tuple[float, float, float] = (0.0, -0.045, -0.07)


@dataclass
class SceneConfig:
    """Where the person stands and how the room looks."""

    #: The person's root starts this far in front of the robot (drawn per sequence).
    distance_m: tuple[float, float] = (2.3, 3.2)
    #: ... and at most this far to the side.
    lateral_m: float = 0.3
    #: At most this far from facing the robot (drawn per sequence).
    yaw_jitter_deg: float = 15.0
    #: Stamp of the first frame (seconds since the epoch).
    start_stamp_s: float = 1767225600.0


@dataclass
class DemoConfig:
    """The bundled ``recordings/demo.mcap``: short, stereo at a lower rate, right image grey."""

    movement: str = "wave"
    subject: int = 3
    seed: int = 7
    duration_s: float = 5.0
    stereo_rate_hz: float = 4.0
    right_encoding: str = "mono8"


@dataclass
class DepthCameraSpec:
    """A depth camera of the wide set: image size, horizontal field of view (square pixels),
    and the frame rates it may run at (one drawn per sequence)."""

    name: str = "swissranger_176x144"
    width: int = 176
    height: int = 144
    fov_x_deg: float = 43.6
    rates_hz: list[float] = field(default_factory=lambda: [15.0, 20.0, 25.0])


def _default_cameras() -> list[DepthCameraSpec]:
    return [
        DepthCameraSpec("swissranger_176x144", 176, 144, 43.6, [15.0, 20.0, 25.0]),
        DepthCameraSpec("swissranger_160x120", 160, 120, 47.5, [15.0, 20.0, 25.0, 30.0]),
        # Kinect v1: fx = fy ~ 580 px at 640 x 480, 57 deg across; the 320 x 240 mode halves it.
        DepthCameraSpec("kinect_320x240", 320, 240, 57.0, [30.0, 15.0]),
        DepthCameraSpec("kinect_640x480", 640, 480, 57.0, [15.0, 30.0]),
    ]


@dataclass
class WideSetConfig:
    """The wide set (``voodoo synth OUT --set wide``): each sequence draws its sensor head,
    camera, room, distance, partial view, start pose and a second person.

    Category lists are decks: sequence ``i`` takes entry ``i mod len`` of a seeded shuffle of
    the list (a new shuffle each round), so every entry appears once the set is as long as its
    list and an entry listed twice comes twice as often.
    """

    sequences: int = 40
    duration_s: float = 6.0
    head_height_m: tuple[float, float] = (0.8, 1.8)
    #: How far the sensor head looks down.
    pitch_deg: tuple[float, float] = (0.0, 25.0)
    #: Pelvis distance in front of the robot at the first frame.
    distance_m: tuple[float, float] = (1.0, 5.0)
    #: Distances of the upper-body-only view.
    close_range_m: tuple[float, float] = (1.0, 1.6)
    #: At most this far from facing the robot (standing movements; walks keep their heading).
    yaw_jitter_deg: float = 35.0
    walk_speed_m_s: tuple[float, float] = (0.8, 1.4)
    #: The second person walks across this far behind the first one's farthest point.
    second_person_behind_m: tuple[float, float] = (0.8, 2.0)
    #: The stereo pair runs at the ToF rate divided by the smallest whole number that brings it
    #: to at most this.
    stereo_max_rate_hz: float = 15.0
    #: Subject indices of the cast that the set draws from; empty = all ten.
    subjects: list[int] = field(default_factory=list)
    #: Movements (the ten of the library, walk_toward: straight at the robot, walk_in: across
    #: the view from outside it).
    movements: list[str] = field(default_factory=lambda: [
        "point", "walk", "wave", "shake_hands", "bow", "clap", "sit_down", "raise_arms", "squat",
        "turn", "walk_toward", "walk_toward", "walk_in", "walk_in",
    ])
    #: Views of standing movements: full, head_out (above the view), legs_out (below it),
    #: upper_body (only the upper body, at close range).
    views: list[str] = field(default_factory=lambda: ["full", "full", "head_out", "legs_out", "upper_body"])
    rooms: list[str] = field(default_factory=lambda: ["bare", "one_box", "cluttered"])
    start_poses: list[str] = field(default_factory=lambda: ["arms_down", "arms_down", "arms_up", "arms_sideways"])
    second_person: list[bool] = field(default_factory=lambda: [False, False, True])
    cameras: list[DepthCameraSpec] = field(default_factory=_default_cameras)


@dataclass
class SynthConfig:
    """Settings of the session generator."""

    #: The set ``voodoo synth`` writes: "default" (movements x subjects) or "wide".
    sequence_set: str = "default"
    #: Movements of the generated set; empty = all ten of the motion library.
    movements: list[str] = field(default_factory=list)
    #: Subjects of the generated set (the first N of the ten).
    subjects: int = 10
    duration_s: float = 12.0
    seed: int = 0
    #: Ray-casting threads per process (the set runs one process per core).
    threads: int = 1
    tof: ToFConfig = field(default_factory=ToFConfig)
    stereo: StereoConfig = field(default_factory=StereoConfig)
    head: SensorHeadConfig = field(default_factory=SensorHeadConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    demo: DemoConfig = field(default_factory=DemoConfig)
    wide: WideSetConfig = field(default_factory=WideSetConfig)

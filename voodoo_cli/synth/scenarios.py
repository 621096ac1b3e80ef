"""Hand-made test scenes: the failure cases of finding and holding a person, each a short
:class:`plan.SequencePlan` with a known answer.

``scenario(name)`` gives the plan (where the person stands is in its ``distance_m``,
``lateral_m``, the wall in ``back_wall_m``, a cabinet in ``boxes``); ``write_scenario(name,
path, frames=N)`` renders its first N frames into a session file. Small cameras and a few
seconds keep them fast enough for tests:

- ``wall_split``: a person standing 3 m in front of a bare wall 4 m away, so that the wall shows
  left and right of them (the wall beside a person is not person-sized);
- ``head_out_of_view``: a tall person (1.9 m) 1.9 m from a low sensor head (1.15 m) looking
  straight ahead: the head is above the depth image, the shoulders just inside it;
- ``upper_body_1m2``: a Kinect-like 320 x 240 camera 1.2 m from the person, who is seen from the
  hips up;
- ``arms_raised_start``: a person holding both arms above the head from the first frame on;
- ``walk_in_from_side``: a person walking in from beside the view, 3 m away;
- ``nobody``: a cluttered room without anybody (no track);
- ``cabinet_beside``: a person 3.3 m away with a person-sized cabinet 0.8 m beside them (centre to
  centre) in a bare room.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from voodoo_cli.errors import VoodooError
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import generate_planned
from voodoo_cli.synth.plan import SequencePlan

#: A person-sized cabinet: depth, width, height (m).
CABINET_SIZE_M = (0.5, 0.6, 1.8)

_BASE = SequencePlan(
    name="", set_name="scenario", index=0, seed=0, movement="stand", motion="stand", walk_path="none",
    subject_index=4, duration_s=2.0, camera="swissranger_176x144", tof_width=176, tof_height=144,
    tof_fov_x_deg=43.6, tof_rate_hz=15.0, stereo_rate_hz=15.0, head_height_m=1.4, head_pitch_deg=10.0,
    distance_m=2.8, lateral_m=0.0, yaw_deg=180.0, room="bare", room_seed=11, view="full",
)

_SCENES: dict[str, dict] = {
    "wall_split": dict(distance_m=3.0, back_wall_m=4.0),
    "head_out_of_view": dict(subject_index=8, distance_m=1.9, head_height_m=1.15, head_pitch_deg=0.0,
                             view="head_out"),
    "upper_body_1m2": dict(camera="kinect_320x240", tof_width=320, tof_height=240, tof_fov_x_deg=57.0,
                           distance_m=1.2, head_height_m=1.5, head_pitch_deg=0.0, view="upper_body"),
    "arms_raised_start": dict(start_pose="arms_up", start_hold_s=60.0, room="cluttered", distance_m=3.2,
                              head_pitch_deg=2.0),
    "walk_in_from_side": dict(movement="walk", motion="walk_line", walk_path="from_side", duration_s=4.0,
                              distance_m=3.0, lateral_m=1.75, yaw_deg=-90.0, walk_speed_m_s=1.1,
                              walk_start_s=0.1, view="walking"),
    "nobody": dict(movement="none", subject_index=None, room="cluttered", view="none"),
    "cabinet_beside": dict(distance_m=3.3, head_pitch_deg=5.0,
                           boxes=(((3.3, 0.8, CABINET_SIZE_M[2] / 2), CABINET_SIZE_M, 0.0),)),
}

#: Names of the scenes.
SCENARIOS: tuple[str, ...] = tuple(_SCENES)


def scenario(name: str) -> SequencePlan:
    """The plan of scene ``name`` (one of :data:`SCENARIOS`)."""
    if name not in _SCENES:
        raise VoodooError(f"unknown scenario {name!r}: choose one of {', '.join(SCENARIOS)}")
    index = SCENARIOS.index(name)
    return dataclasses.replace(_BASE, name=f"scene_{name}", index=index, seed=2 * index,
                               notes=(("scenario", name),), **_SCENES[name])


def write_scenario(name: str, path: Path, frames: int | None = None, config: SynthConfig | None = None) -> Path:
    """Render the first ``frames`` frames (default: all, 15 Hz over its seconds) of scene
    ``name`` into the session file ``path``."""
    return generate_planned(Path(path), scenario(name), config, frames=frames)


def scenario_times(name: str, frames: int | None = None) -> np.ndarray:
    """(N,) seconds into scene ``name`` of its first ``frames`` frames."""
    plan = scenario(name)
    count = int(round(plan.duration_s * plan.tof_rate_hz))
    return np.arange(count if frames is None else min(frames, count)) / plan.tof_rate_hz

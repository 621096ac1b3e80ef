"""Settings of the track writers (``tracks:`` in configs/default.yaml)."""

from dataclasses import dataclass


@dataclass
class TracksConfig:
    """How tracks.mcap draws the fit in Foxglove (the joints and poses are always complete)."""

    max_lines: int = 500  #: correspondence lines drawn per frame (shared fairly between kinds)
    mesh_segments: int = 24  #: points around each ellipse of a limb's frustum mesh

"""Settings of the track writers (``tracks:`` in configs/default.yaml)."""

from dataclasses import dataclass


@dataclass
class TracksConfig:
    """What tracks.mcap names and draws (the joints and poses are always complete)."""

    #: Put before every TF frame the track writes (``voodoo/l_elbow``), so that the track and the
    #: input session, opened together, do not write the same frames of one TF tree.
    frame_prefix: str = "voodoo/"
    #: Correspondence lines drawn per frame (shared fairly between kinds); 0 draws none.
    max_lines: int = 0
    mesh_segments: int = 12  #: points around each ellipse of a limb's frustum mesh

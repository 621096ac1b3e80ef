from dataclasses import dataclass


@dataclass
class BodyModelConfig:
    """The body model (filled in by the tracker stage)."""


@dataclass
class TrackerConfig:
    """The ICP loop (filled in by the tracker stage)."""

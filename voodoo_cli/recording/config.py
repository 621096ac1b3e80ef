from dataclasses import dataclass


@dataclass
class RecordingConfig:
    """Topic names and reading settings (filled in by the recording stage)."""

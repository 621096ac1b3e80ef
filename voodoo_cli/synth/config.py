from dataclasses import dataclass


@dataclass
class SynthConfig:
    """Settings of the session generator (filled in by the synth stage)."""

from dataclasses import dataclass


@dataclass
class FrontendConfig:
    """Sensor front-end settings (filled in by the front-end stage)."""

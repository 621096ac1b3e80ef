"""Settings: one dataclass per stage, gathered in :class:`Config`, read from YAML.

Every parameter has its default in the dataclass of the stage that uses it;
``configs/default.yaml`` lists them all with comments (a test keeps the two equal). A user's file
only needs the keys it changes; an unknown key is an error that names it.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.config import EvaluationConfig
from voodoo_cli.frontends.config import FrontendConfig
from voodoo_cli.recording.config import RecordingConfig
from voodoo_cli.render.config import RenderConfig
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.tracker.config import BodyModelConfig, TrackerConfig
from voodoo_cli.tracks.config import TracksConfig

T = TypeVar("T")


@dataclasses.dataclass
class Config:
    """All settings of one run."""

    recording: RecordingConfig = dataclasses.field(default_factory=RecordingConfig)
    frontends: FrontendConfig = dataclasses.field(default_factory=FrontendConfig)
    model: BodyModelConfig = dataclasses.field(default_factory=BodyModelConfig)
    tracker: TrackerConfig = dataclasses.field(default_factory=TrackerConfig)
    tracks: TracksConfig = dataclasses.field(default_factory=TracksConfig)
    evaluation: EvaluationConfig = dataclasses.field(default_factory=EvaluationConfig)
    render: RenderConfig = dataclasses.field(default_factory=RenderConfig)
    synth: SynthConfig = dataclasses.field(default_factory=SynthConfig)


def _convert(tp: Any, value: Any, where: str) -> Any:
    """Turn a YAML value into the annotated type ``tp`` (dataclasses, lists, tuples, dicts)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(inner[0], value, where) if len(inner) == 1 else value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise VoodooError(f"setting {where} must be a list, not {value!r}")
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if origin is tuple and args:
            if len(args) != len(value):
                raise VoodooError(f"setting {where} must have {len(args)} entries, not {len(value)}")
            return tuple(_convert(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
        item = args[0] if args else Any
        return [_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise VoodooError(f"setting {where} must be a mapping, not {value!r}")
        key_t, val_t = args if args else (Any, Any)
        return {k: _convert(val_t, v, f"{where}.{k}") for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise VoodooError(f"setting {where} must be a number, not {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise VoodooError(f"setting {where} must be a whole number, not {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise VoodooError(f"setting {where} must be true or false, not {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise VoodooError(f"setting {where} must be a string, not {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: Any, where: str = "") -> T:
    """Build dataclass ``cls`` from a mapping; missing keys keep their defaults.

    Raises VoodooError naming the dotted key for unknown keys and values of the wrong type.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise VoodooError(f"setting {where or 'root'} must be a mapping, not {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        prefix = f"{where}." if where else ""
        raise VoodooError(
            f"unknown setting {prefix}{unknown[0]} (known here: {', '.join(sorted(fields))})"
        )
    kwargs = {
        name: _convert(hints[name], value, f"{where}.{name}" if where else name)
        for name, value in data.items()
    }
    return cls(**kwargs)


def to_dict(obj: Any) -> Any:
    """The plain-YAML form of a settings dataclass (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def load_config(path: Path | None = None) -> Config:
    """Defaults, overridden by the YAML file at ``path`` where one is given."""
    if path is None:
        return Config()
    path = Path(path)
    if not path.is_file():
        raise VoodooError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise VoodooError(f"config file {path} is not valid YAML: {str(exc).splitlines()[0]}") from None
    return from_dict(Config, data)

"""configs/default.yaml lists every parameter, with the values the code uses by default."""

from pathlib import Path

import pytest
import yaml

from voodoo_cli.config import Config, from_dict, load_config, to_dict
from voodoo_cli.errors import VoodooError

DEFAULT_YAML = Path(__file__).resolve().parents[1] / "configs" / "default.yaml"


def test_default_yaml_equals_code_defaults():
    assert yaml.safe_load(DEFAULT_YAML.read_text()) == to_dict(Config())


def test_loading_default_yaml_round_trips():
    assert to_dict(load_config(DEFAULT_YAML)) == to_dict(Config())


def test_partial_file_overrides_one_key(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("evaluation:\n  lost_m: 0.3\n")
    config = load_config(f)
    assert config.evaluation.lost_m == 0.3
    assert config.evaluation.recover_s == Config().evaluation.recover_s


def test_unknown_key_is_named():
    with pytest.raises(VoodooError, match="evaluation.lost_cm"):
        from_dict(Config, {"evaluation": {"lost_cm": 3}})


def test_wrong_type_is_named():
    with pytest.raises(VoodooError, match="evaluation.grace_s"):
        from_dict(Config, {"evaluation": {"grace_s": "soon"}})


def test_missing_file_is_one_clear_error(tmp_path):
    with pytest.raises(VoodooError, match="not found"):
        load_config(tmp_path / "absent.yaml")

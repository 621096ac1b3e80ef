"""The pipeline's ways of measuring frames give the same tracks; track reads only what it uses."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from voodoo_cli.config import load_config
from voodoo_cli.frontends.inputs import image_roles, parse_inputs
from voodoo_cli.pipeline import track_session
from voodoo_cli.prefetch import can_fork

DEMO = Path(__file__).resolve().parent.parent / "recordings" / "demo.mcap"


def test_image_roles_are_what_the_front_ends_read():
    assert image_roles(parse_inputs("tof")) == {"depth"}
    assert image_roles(parse_inputs("2d")) == {"left"}
    assert image_roles(parse_inputs("stereo")) == {"left", "right"}
    assert image_roles(parse_inputs("tof,skin3d")) == {"depth", "left", "right"}
    assert image_roles(parse_inputs("fused")) == {"depth", "left", "right"}
    assert image_roles(parse_inputs("external")) == set()


@pytest.mark.skipif(not can_fork(), reason="no fork here")
def test_the_front_end_process_gives_the_tracks_of_the_thread(tmp_path):
    config = load_config(None)
    tracks = {}
    for name, in_process in (("thread", False), ("process", True)):
        settings = dataclasses.replace(config, frontends=dataclasses.replace(
            config.frontends, prefetch=True, prefetch_process=in_process))
        summary = track_session(DEMO, settings, tmp_path / name, parse_inputs("tof,skin2d"))
        assert summary.frames == 100
        tracks[name] = (tmp_path / name / "tracks.csv").read_bytes()
    assert tracks["process"] == tracks["thread"]

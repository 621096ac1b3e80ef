"""Subjects: sizes, builds, colours, and their bone lengths in a standing motion."""

from __future__ import annotations

import colorsys
import dataclasses

import numpy as np
import pytest

from voodoo_cli.motion.movements import make_motion
from voodoo_cli.motion.subjects import (
    ARM_RANGE,
    HIP_RANGE,
    SHOULDER_RANGE,
    TRUNK_RANGE,
    is_skin_like,
    make_subjects,
)
from voodoo_cli.skeleton import BONES, JOINT_INDEX as J, JOINT_NAMES


def test_heights_builds_and_skin_tones_are_spread():
    subjects = make_subjects()
    assert len(subjects) == 10 and len({s.name for s in subjects}) == 10
    heights = np.array([s.height_m for s in subjects])
    assert heights.min() == pytest.approx(1.55) and heights.max() == pytest.approx(1.95)
    assert np.all(np.diff(np.sort(heights)) > 0.03)
    builds = np.array([s.build for s in subjects])
    assert builds.min() >= 0.85 - 1e-9 and builds.max() <= 1.3 + 1e-9
    assert np.ptp(builds) > 0.3
    # Skin from light to dark: luminance spans a wide range, always a skin hue.
    luminance = np.array([np.dot(s.skin_rgb, [0.2126, 0.7152, 0.0722]) for s in subjects])
    assert luminance.max() > 0.7 and luminance.min() < 0.35
    for s in subjects:
        hue = colorsys.rgb_to_hls(*s.skin_rgb)[0] * 360
        assert 5 <= hue <= 45
        assert all(0.0 <= c <= 1.0 for c in s.skin_rgb + s.hair_rgb + s.shirt_rgb + s.trousers_rgb)


def test_clothes_are_not_skin_coloured():
    for seed in range(5):
        for s in make_subjects(10, seed=seed):
            assert is_skin_like(s.skin_rgb)
            assert not is_skin_like(s.shirt_rgb), s
            assert not is_skin_like(s.trousers_rgb), s
            hue, _, sat = colorsys.rgb_to_hls(*s.shirt_rgb)
            assert sat < 0.05 or not (0 <= hue * 360 <= 50)


def test_subjects_are_deterministic_by_seed():
    assert make_subjects(seed=3) == make_subjects(seed=3)
    assert make_subjects(seed=3) != make_subjects(seed=4)
    assert [s.height_m for s in make_subjects(4)] == pytest.approx([1.55, 1.55 + 0.4 / 3,
                                                                   1.55 + 0.8 / 3, 1.95])


def test_bone_lengths_follow_height_and_build():
    subjects = make_subjects()
    for s in subjects:
        lengths = s.bone_lengths()
        assert set(lengths) == set(JOINT_NAMES[1:])
        h = s.height_m
        # Anthropometric ratios (Drillis-Contini): thigh ~ shin ~ 0.245 H, arm ~ 0.33 H, times
        # the subject's own proportions.
        assert lengths["l_knee"] / h == pytest.approx(0.245 * s.leg, abs=0.01)
        assert lengths["l_ankle"] / h == pytest.approx(0.246 * s.leg, abs=0.01)
        assert (lengths["l_elbow"] + lengths["l_wrist"]) / h == pytest.approx(0.332 * s.arm,
                                                                              abs=0.01)
        assert lengths["vc7"] / h == pytest.approx(0.285 * s.trunk, abs=0.005)
        for name in lengths:
            if name.startswith("l_"):
                assert lengths[name] == lengths["r_" + name[2:]]
    slim = min(subjects, key=lambda s: s.build)
    broad = max(subjects, key=lambda s: s.build)
    ratio = lambda s: s.bone_lengths()["l_shoulder"] / s.height_m  # noqa: E731
    assert ratio(broad) > 1.3 * ratio(slim)


def test_a_standing_subject_is_as_tall_as_its_height():
    for s in make_subjects():
        first = make_motion("clap", s).joints[0]
        assert first[J["skull_vertex"], 2] == pytest.approx(s.height_m, rel=0.03)
        assert first[J["l_ankle"], 2] == pytest.approx(s.ankle_height_m, abs=0.005)
        assert 0.06 <= s.ankle_height_m <= 0.09
        # Shoulders apart by roughly the biacromial breadth minus the deltoids.
        width = first[J["l_shoulder"], 1] - first[J["r_shoulder"], 1]
        assert 0.16 * s.height_m < width < 0.30 * s.height_m
        # Left on the left (+y), right on the right, at rest.
        for parent, child in BONES:
            if child.startswith("l_"):
                assert first[J[child], 1] > 0 and first[J["r" + child[1:]], 1] < 0


def test_proportions_vary_within_human_ranges_and_apart_from_height():
    subjects = make_subjects()
    heights = np.array([s.height_m for s in subjects])
    for name, (lo, hi) in {"trunk": TRUNK_RANGE, "arm": ARM_RANGE,
                           "shoulders": SHOULDER_RANGE, "hips": HIP_RANGE}.items():
        values = np.array([getattr(s, name) for s in subjects])
        assert values.min() == pytest.approx(lo) and values.max() == pytest.approx(hi), name
        # drawn apart from the height: not the same order
        assert abs(np.corrcoef(values, heights)[0, 1]) < 0.9, name
    # a long trunk comes with short legs: the sitting-height ratio spans the adult range
    trunk = np.array([(s.bone_lengths()["vc7"] + s.bone_lengths()["skullbase"]
                       + s.bone_lengths()["skull_vertex"]) / s.height_m for s in subjects])
    legs = np.array([(s.bone_lengths()["l_knee"] + s.bone_lengths()["l_ankle"]) / s.height_m
                     for s in subjects])
    assert np.corrcoef(trunk, legs)[0, 1] < -0.99
    assert np.ptp(trunk) > 0.05
    # shoulders and hips are not tied to each other
    ratio = [s.bone_lengths()["l_shoulder"] / s.bone_lengths()["l_hip"] for s in subjects]
    assert np.ptp(ratio) / np.mean(ratio) > 0.15


def test_proportions_do_not_change_the_rest_of_the_cast():
    """Heights, builds, colours and textures are those of the cast before proportions varied
    (values of that cast, seed 0): the proportions draw from a stream of their own."""
    cast = make_subjects(10, seed=0)
    assert [s.texture_seed for s in cast[:4]] == [72124473, 60816030, 2106327851, 1128189816]
    assert [s.build for s in cast[:4]] == pytest.approx([1.05, 1.15, 0.95, 1.2])
    assert cast[4].shirt_rgb == pytest.approx((0.45044872, 0.10856160, 0.42956030))
    plain = dataclasses.replace(cast[0], trunk=1.0, arm=1.0, shoulders=1.0, hips=1.0)
    assert plain.leg == 1.0 and cast[0].leg != 1.0

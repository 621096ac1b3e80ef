"""Subjects: persons of different heights, builds, skin tones and clothes.

Bone lengths are fractions of the height after Drillis and Contini (1966, as tabulated by Winter,
*Biomechanics and Motor Control of Human Movement*): ankle 0.039 H above the floor, shin 0.246 H,
thigh 0.245 H, upper arm 0.186 H, forearm 0.146 H, shoulder width 0.259 H, hip width 0.191 H; the
pelvis centre, neck base (vc7), head joint and vertex are placed so they stack up to H. Widths
(hips, shoulders) also scale with the build.

Proportions vary independently of the height, within the spread of adult populations: the
trunk (pelvis centre to vertex, a sitting-height proxy) by +-7 % with the legs taking up the
difference (the sitting-height/stature ratio spans about 0.49-0.55 across adults, mean 0.52;
NASA Anthropometric Source Book, NASA RP-1024, 1978, vol. II), the arms by +-5 %, the
shoulder spacing (biacromial breadth / stature 0.21-0.25, SD about 5 %) and the hip spacing
(bi-iliac breadth / stature, SD about 6 %) by +-10 % each, drawn apart from each other.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from voodoo_cli.motion.motion import LATERAL_FRACTION

#: Fractions of the height (Drillis-Contini) used by :meth:`Subject.bone_lengths`.
ANKLE_HEIGHT = 0.039
SHIN = 0.246
THIGH = 0.245
UPPER_ARM = 0.186
FOREARM = 0.146
HAND = 0.108
FOOT = 0.152
#: The foot reaches this fraction of its length behind the ankle (the rest in front); its sole is
#: the ankle height below the ankle.
HEEL_FRACTION = 0.25
#: Torso (pelvis centre to vc7), neck, head (head joint to the vertex); the pelvis centre sits
#: about 0.015 H above the hip joints (see ``motion.BONE_DIRECTION``).
TORSO = 0.285
NECK = 0.068
HEAD = 0.097
#: Half the distance between the hip joints / shoulder joints at build 1.
HALF_HIP_SPACING = 0.050
HALF_SHOULDER_SPACING = 0.108
#: Range of the build (width factor) of :func:`make_subjects`.
BUILD_RANGE = (0.85, 1.30)
#: Ranges of the proportion factors of :func:`make_subjects` (see the module docstring).
TRUNK_RANGE = (0.93, 1.07)
ARM_RANGE = (0.95, 1.05)
SHOULDER_RANGE = (0.90, 1.10)
HIP_RANGE = (0.90, 1.10)


@dataclass(frozen=True)
class Subject:
    """One person: size, build (width factor 0.85 slim .. 1.3 broad), colours (0..1 RGB), and
    proportions independent of the height: ``trunk`` scales the torso, neck and head (the legs
    change so that the height stays ``height_m``), ``arm`` both arm bones, ``shoulders`` and
    ``hips`` the spacing of those joints (on top of the build). 1.0 is the Drillis-Contini
    person."""

    name: str
    height_m: float
    build: float
    skin_rgb: tuple[float, float, float]
    hair_rgb: tuple[float, float, float]
    shirt_rgb: tuple[float, float, float]
    trousers_rgb: tuple[float, float, float]
    texture_seed: int
    trunk: float = 1.0
    arm: float = 1.0
    shoulders: float = 1.0
    hips: float = 1.0

    @property
    def shoulder_build(self) -> float:
        """Width factor of the shoulders: build times ``shoulders``, kept in :data:`BUILD_RANGE`
        (the product of two extremes would leave the human range)."""
        return float(np.clip(self.build * self.shoulders, *BUILD_RANGE))

    @property
    def hip_build(self) -> float:
        """Width factor of the hips: build times ``hips``, kept in :data:`BUILD_RANGE`."""
        return float(np.clip(self.build * self.hips, *BUILD_RANGE))

    @property
    def leg(self) -> float:
        """Factor on both leg bones that keeps the height when the trunk is longer or shorter."""
        return 1.0 - (self.trunk - 1.0) * (TORSO + NECK + HEAD) / (THIGH + SHIN)

    def bone_lengths(self) -> dict[str, float]:
        """Length (m) of the bone that ends at each joint, by child joint name (15 bones).

        The hips' and shoulders' "bones" are their offsets from the pelvis centre and vc7.
        """
        h = self.height_m
        half_hip = HALF_HIP_SPACING * h * self.hip_build
        half_shoulder = HALF_SHOULDER_SPACING * h * self.shoulder_build
        trunk, leg, arm = self.trunk * h, self.leg * h, self.arm * h
        lengths = {
            "vc7": TORSO * trunk,
            "skullbase": NECK * trunk,
            "skull_vertex": HEAD * trunk,
            "l_elbow": UPPER_ARM * arm,
            "l_wrist": FOREARM * arm,
            "l_knee": THIGH * leg,
            "l_ankle": SHIN * leg,
            "l_shoulder": half_shoulder / LATERAL_FRACTION["l_shoulder"],
            "l_hip": half_hip / LATERAL_FRACTION["l_hip"],
        }
        for name in list(lengths):
            if name.startswith("l_"):
                lengths["r_" + name[2:]] = lengths[name]
        return lengths

    @property
    def ankle_height_m(self) -> float:
        """Height of the ankle joints above the floor when standing (m)."""
        return ANKLE_HEIGHT * self.height_m

    @property
    def hand_length_m(self) -> float:
        """Wrist to finger tip (m)."""
        return HAND * self.height_m

    @property
    def foot_length_m(self) -> float:
        """Heel to toe tip (m); :data:`HEEL_FRACTION` of it behind the ankle."""
        return FOOT * self.height_m


#: Skin tones from light to dark (linear-ish RGB 0..1), interpolated by :func:`make_subjects`.
_SKIN_TONES = np.array([
    [0.93, 0.78, 0.68],
    [0.85, 0.65, 0.52],
    [0.72, 0.52, 0.38],
    [0.55, 0.37, 0.25],
    [0.36, 0.23, 0.15],
])
_HAIR = np.array([[0.08, 0.06, 0.05], [0.25, 0.16, 0.09], [0.55, 0.42, 0.25], [0.6, 0.6, 0.6]])


def is_skin_like(rgb: tuple[float, float, float]) -> bool:
    """True for saturated colours of skin hue (0-50 deg): clothes must not be these."""
    hue, _, saturation = colorsys.rgb_to_hls(*rgb)
    return hue * 360.0 <= 55.0 and saturation > 0.15 or hue * 360.0 >= 340.0 and saturation > 0.3


def _clothing(rng: np.random.Generator) -> tuple[float, float, float]:
    """A clothing colour: a hue in 90..330 deg (greens, blues, purples) or a grey."""
    if rng.random() < 0.3:
        grey = float(rng.uniform(0.15, 0.7))
        return (grey, grey, grey)
    hue = float(rng.uniform(90.0, 330.0)) / 360.0
    light = float(rng.uniform(0.2, 0.55))
    sat = float(rng.uniform(0.3, 0.8))
    r, g, b = colorsys.hls_to_rgb(hue, light, sat)
    return (float(r), float(g), float(b))


def make_subjects(n: int = 10, seed: int = 0, varied: bool = True) -> list[Subject]:
    """``n`` subjects: heights evenly spread over 1.55-1.95 m (subject00 the shortest), builds
    over 0.85-1.3 and skin tones over light..dark in a shuffled order, clothes not
    skin-coloured, proportions (trunk, arm, shoulders, hips) each spread over its range in a
    shuffled order of its own; deterministic by ``seed``.

    The proportions come from a random stream of their own, so heights, builds, colours and
    textures are those of the cast before proportions varied.With ``varied`` false every proportion is 1.0 (the Drillis-Contini person at each
    height): the cast of the default set, which stays as it was generated before.
    """
    rng = np.random.default_rng(seed)
    spread = np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5])
    shape_rng = np.random.default_rng([seed, 1])
    shuffled = [lo + (hi - lo) * shape_rng.permutation(spread)
                for lo, hi in (TRUNK_RANGE, ARM_RANGE, SHOULDER_RANGE, HIP_RANGE)]
    heights = 1.55 + 0.40 * spread
    builds = BUILD_RANGE[0] + (BUILD_RANGE[1] - BUILD_RANGE[0]) * rng.permutation(spread)
    tones = rng.permutation(spread)
    subjects = []
    for i in range(n):
        position = tones[i] * (len(_SKIN_TONES) - 1)
        k = min(int(position), len(_SKIN_TONES) - 2)
        skin = (1 - (position - k)) * _SKIN_TONES[k] + (position - k) * _SKIN_TONES[k + 1]
        hair = _HAIR[rng.integers(len(_HAIR))]
        subjects.append(Subject(
            name=f"subject{i:02d}",
            height_m=float(heights[i]),
            build=float(builds[i]),
            skin_rgb=tuple(float(c) for c in skin),
            hair_rgb=tuple(float(c) for c in hair),
            shirt_rgb=_clothing(rng),
            trousers_rgb=_clothing(rng),
            texture_seed=int(rng.integers(2**31)),
            **({"trunk": float(shuffled[0][i]), "arm": float(shuffled[1][i]),
                "shoulders": float(shuffled[2][i]), "hips": float(shuffled[3][i])} if varied else {}),
        ))
    return subjects

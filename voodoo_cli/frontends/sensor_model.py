"""Each depth sensor's error model, and the weight it gives a 3D point (section IV-C).

The paper weighs every input by a measure of its accuracy. Here that measure is the inverse
variance of a point's depth, normalised so that a ToF point at ``tof.reference_range_m`` weighs
``tof.weight`` (1.0, the paper's 3D point): the paper's face and hand weights stay the reference.

- ToF: range noise grows linearly with range (a return's amplitude falls as 1/r^2, its phase
  noise as 1/sqrt(amplitude)), plus a constant systematic error.
- Stereo: the disparity ``d = f B / z`` is found to ``disparity_noise_px``, so
  ``sigma_z = z^2 sigma_d / (f B)``: the error grows with the square of the distance; a constant
  systematic error adds to it.
All depths ``z`` are metres along the camera's optical axis; arrays of any shape.
"""

from __future__ import annotations

import numpy as np

from voodoo_cli.frontends.config import StereoConfig, TofConfig


def tof_noise(z: np.ndarray, config: TofConfig) -> np.ndarray:
    """Per-frame range noise (1 sigma, metres) of a ToF return at depth ``z``: what differs
    between two frames of the same surface (the background test's scale)."""
    return config.noise_at_2m_m * np.asarray(z, dtype=np.float64) / 2.0


def tof_sigma(z: np.ndarray, config: TofConfig) -> np.ndarray:
    """Total depth error (1 sigma, metres) of a ToF point at depth ``z``: noise and systematic."""
    noise = tof_noise(z, config)
    return np.sqrt(config.accuracy_m**2 + noise * noise)  # np.hypot is several times slower


def stereo_sigma(z: np.ndarray, focal_px: float, baseline_m: float, config: StereoConfig) -> np.ndarray:
    """Total depth error (1 sigma, metres) of a stereo point at depth ``z`` of a rectified pair
    with focal length ``focal_px`` and baseline ``baseline_m`` (full-size pixels). Matched at
    ``match_scale``, a disparity's noise in full-size pixels grows by 1 / ``match_scale``."""
    z = np.asarray(z, dtype=np.float64)
    error = z * z
    error *= config.disparity_noise_px / (config.match_scale * focal_px * baseline_m)
    return np.sqrt(config.accuracy_m**2 + error * error)


def point_weights(sigma: np.ndarray, config: TofConfig) -> np.ndarray:
    """Weights of points with depth errors ``sigma`` (metres): ``weight * sigma_ref^2 / sigma^2``
    with ``sigma_ref`` the ToF error at ``reference_range_m``."""
    reference = float(tof_sigma(config.reference_range_m, config))
    return config.weight * (reference / np.asarray(sigma, dtype=np.float64)) ** 2

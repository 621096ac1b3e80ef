"""Settings of the sensor front-ends (section III-A and IV-A of the paper), one dataclass each.

Defaults follow the paper's sensors: a ToF camera used at 0.5 m to 7.5 m, a stereo head at
320 x 240, a skin-colour tracker of face and hands weighted 30 and 20 against 1.0 for a 3D point.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class TofConfig:
    """Time-of-flight depth image to free 3D points."""

    weight: float = 1.0  # paper: a 3D data point weighs 1.0 (a ToF point at the reference range)
    # Error model (datasheet-like, the paper's "accuracy within a few centimetres"): per-frame
    # range noise grows linearly with range (a return's amplitude falls as 1/r^2, its phase
    # noise as 1/sqrt(amplitude)); a constant systematic error adds to it for the weights.
    noise_at_2m_m: float = 0.01  # range noise (1 sigma) at 2 m
    accuracy_m: float = 0.01  # systematic error (1 sigma), the same at every range
    reference_range_m: float = 2.0  # a ToF point at this depth weighs ``weight``
    min_range_m: float = 0.5  # paper: 0.5 m <= range <= 7.5 m (applied to the depth z)
    max_range_m: float = 7.5
    # A neighbour lies on the same surface when |dz| <= max(edge_min_m, edge_relative * z);
    # a pixel with fewer such neighbours (of 8) is a flying pixel between two surfaces.
    edge_relative: float = 0.02
    edge_min_m: float = 0.02
    min_surface_neighbours: int = 3


@dataclass
class StereoConfig:
    """Stereo pair to free 3D points through OpenCV's semi-global matcher."""

    # Error model: sigma_z = z^2 * disparity_noise_px / (f * baseline) on top of a constant
    # systematic error; a point's weight is the ToF reference's variance over its own.
    disparity_noise_px: float = 0.2  # sub-pixel matching noise of the semi-global matcher (1 sigma)
    accuracy_m: float = 0.01  # systematic error (calibration, matching), 1 sigma
    # A stereo point whose depth seen from the ToF camera lies further than this many combined
    # sigmas in front of or behind the ToF surface at its pixel contradicts the ToF: dropped.
    tof_conflict_sigmas: float = 3.0
    # Stereo points only where the ToF has no return (outside its view, no-return pixels).
    tof_fill_only: bool = True
    tof_cover_px: int = 2  # ... and not within this many ToF pixels of a return (the edge filter's gaps)
    min_disparity: int = 0
    num_disparities: int = 64  # a multiple of 16; covers 0.5 m at 320 x 240 with a ~9 cm baseline
    block_size: int = 5  # odd; small blocks keep the arms' edges at 320 x 240
    p1_factor: int = 8  # P1 = p1_factor * channels * block_size^2 (OpenCV's suggestion)
    p2_factor: int = 32  # P2 = p2_factor * channels * block_size^2
    disp12_max_diff: int = 1  # left-right check, pixels (negative: off)
    pre_filter_cap: int = 31
    uniqueness_ratio: int = 10  # percent
    speckle_window_size: int = 60  # pixels; 0 turns the speckle filter off
    speckle_range: int = 2  # disparity levels (OpenCV multiplies by 16)
    mode: str = "sgbm_3way"  # sgbm, hh, sgbm_3way or hh4
    min_range_m: float = 0.5  # depths outside [min, max] are dropped as far-off matches
    max_range_m: float = 7.5
    # Matching runs only in the image window of the tracked person: every posture point widened
    # by this margin at its depth (at least the tracker's body box margin plus a limb's radius and
    # a frame's motion, and the skin gate). 0: always the whole image.
    person_margin_m: float = 0.5
    # The pair is matched downscaled by this factor (area resampling) and the disparities scaled
    # back: 0.5 matches a quarter of the pixels over half the disparity levels, an eighth of the
    # matcher's work, and gives a point per 2 x 2 pixels. 1: full resolution.
    match_scale: float = 1.0


@dataclass
class SkinConfig:
    """Skin-colour face and hand tracker on the left colour image."""

    face_weight: float = 30.0  # paper: face tracker weight
    hand_weight: float = 20.0  # paper: hand tracker weight
    limb_point_weight: float = 1.0  # a stereo point of a labelled blob (skin3d), times confidence
    # Generic prior of skin in normalised rg chromaticity (r = R/(R+G+B), g = G/(R+G+B)): skin
    # tones from light to dark lie on a line of falling g with rising r that leads on to grey
    # (1/3, 1/3), so the prior is narrow across that line and stops short of grey along it.
    prior_mean_rg: tuple[float, float] = (0.44, 0.318)
    prior_std_rg: tuple[float, float] = (0.028, 0.012)
    prior_corr_rg: float = -0.5
    threshold_sigma: float = 2.8  # Mahalanobis distance that still counts as skin
    min_intensity: float = 15.0  # (R+G+B)/3 below this: too dark to judge the colour
    adaptation_rate: float = 0.1  # share of an accepted frame's blob statistics in the model
    accept_confidence: float = 0.5  # blobs labelled at least this surely adapt the model
    max_drift_sigma: float = 2.5  # an adapted mean further from the prior resets the model
    min_std_scale: float = 0.5  # adapted standard deviations stay within [min, max] x prior
    max_std_scale: float = 2.0
    open_px: int = 3  # morphological opening/closing kernel against single-pixel noise
    min_blob_area_px: int = 20
    # A ray whose 3D data (the ToF surface, else the blob's stereo depth, along the ray) lies
    # further than ray_support_m from the point the ray pulls its model point to (its closest
    # approach to that point in the last posture) weighs (ray_support_m / distance)^2 of its weight.
    ray_support_m: float = 0.3
    max_blobs: int = 24  # the largest blobs considered (skin-coloured furniture breaks into many)
    root_weight: float = 0.25  # weight of a hand blob's distance from its elbow in the label cost (gates^2)
    max_background_share: float = 0.5  # a guessed face more of which lies on the static background ranks lower
    gate_m: float = 0.45  # a blob centre further than this from the predicted point is not it
    depth_gate_m: float = 0.5  # a blob whose stereo depth is further off the predicted one is not it
    face_area_m2: float = 0.025  # expected skin area of a face seen from the front
    hand_area_m2: float = 0.008  # expected skin area of a hand (0.004 edge-on .. 0.012 palm)
    size_tolerance: float = 5.0  # blob area within expected / tol .. expected * tol
    reach_m: float = 0.9  # hands lie within this of the face (for the guess without a prediction)
    person_range_m: tuple[float, float] = (1.0, 6.0)  # where a guessed face may be (by depth or size)
    shared_confidence: float = 0.5  # confidence factor of a label sharing a merged blob
    share_gates: float = 0.5  # a label shares a blob only within this many gates of it and its owner
    split_min_gates: float = 0.15  # a shared blob is split only between predictions this many gates apart
    unpredicted_confidence: float = 0.3  # confidence of a label guessed from the layout alone
    own_track_confidence: float = 0.4  # factor for a label followed from its own last blob, not the posture
    own_track_frames: int = 10  # ... for at most this many frames after the posture last confirmed it
    min_confidence: float = 0.05  # labels below this give no relation
    erode_px: int = 2  # blob erosion before its stereo points are taken (edges mix background)
    max_point_spread_m: float = 0.15  # blob stereo points further than this from its median: out


def _coco_names() -> dict[str, str]:
    """COCO keypoint names of common 2D detectors to the model's H-Anim joint names."""
    return {
        f"{side}_{part}": f"{side[0]}_{part}"
        for side in ("left", "right")
        for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
    }


@dataclass
class ExternalConfig:
    """External 2D keypoints and 3D markers (see voodoo_cli.frontends.external)."""

    keypoint_weight: float = 10.0  # a 2D keypoint ray, times the detector's confidence
    marker_weight: float = 30.0  # a 3D marker position, times its confidence
    min_confidence: float = 0.1  # entries below this are dropped
    name_map: dict[str, str] = field(default_factory=_coco_names)  # detector name -> model point


@dataclass
class BackgroundConfig:
    """The session's static background, per depth pixel, and the floor plane in it.

    See voodoo_cli.frontends.background: where the depth camera does not move, what each pixel
    sees farthest and often enough over the session is the room; points clearly in front of it
    are points on the body.
    """

    enabled: bool = True
    max_frames: int = 48  # the model is built from at most this many depth frames, spread evenly
    min_support: float = 0.05  # a surface seen in at least this share of them can be background
    min_support_frames: int = 2  # ... and in at least this many
    sigmas: float = 3.0  # a point this many noise sigmas (at the background's depth) in front is foreground
    min_neighbours: int = 3  # a foreground pixel with fewer foreground neighbours (of 8) is noise
    # A surface (connected between depth breaks, off the floor) with at least this
    # many foreground pixels is foreground whole: the torso of a person who only moves an arm.
    grow_min_seeds: int = 10  # 0: no growing
    grow_min_share: float = 0.02  # ... and at least this share of its pixels
    grow_floor_m: float = 0.06  # pixels this near the floor plane never join a grown surface
    static_translation_m: float = 0.01  # camera poses differing less are the same (sensor static)
    static_rotation_rad: float = 0.005
    plane_distance_m: float = 0.03  # RANSAC inlier distance of the floor and wall planes
    plane_iterations: int = 500  # RANSAC iterations per plane
    max_planes: int = 4  # planes searched for, largest first
    min_plane_points: int = 300  # a plane has at least this many of the background points
    max_floor_tilt_deg: float = 20.0  # the floor's normal is at most this far from world z
    max_plane_points: int = 20000  # the background cloud is thinned to this many points for RANSAC


@dataclass
class FrontendConfig:
    """Sensor front-end settings, one section per front-end."""

    background: BackgroundConfig = field(default_factory=BackgroundConfig)
    tof: TofConfig = field(default_factory=TofConfig)
    stereo: StereoConfig = field(default_factory=StereoConfig)
    skin: SkinConfig = field(default_factory=SkinConfig)
    external: ExternalConfig = field(default_factory=ExternalConfig)
    prefetch: bool = True  # measure the next frame in a second thread (voodoo_cli/prefetch.py)
    prefetch_process: bool = False  # ... in a forked child process instead (a core of its own; Linux)

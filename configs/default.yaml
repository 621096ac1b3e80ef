# voodoo settings: every parameter with its default. A file given with --config needs only the
# keys it changes. Units: metres, seconds, radians unless a key says otherwise.

recording:
  depth_topic: /tof/depth                        # ToF depth images (sensor_msgs/msg/Image, 16UC1 mm or 32FC1 m); "" = ignore
  depth_info_topic: /tof/camera_info             # ToF calibration (sensor_msgs/msg/CameraInfo)
  left_topic: /stereo/left/image_raw             # left stereo colour images (rgb8, bgr8 or mono8); "" = ignore
  left_info_topic: /stereo/left/camera_info      # left stereo calibration
  right_topic: /stereo/right/image_raw           # right stereo colour images; "" = ignore
  right_info_topic: /stereo/right/camera_info    # right stereo calibration (p[3] = -fx' * baseline)
  tf_static_topic: /tf_static                    # camera poses in world (tf2_msgs/msg/TFMessage)
  ground_truth_topic: /ground_truth/tf           # joint centres for evaluation (tf2_msgs/msg/TFMessage)
  max_pending_frames: 32                         # driving frames that may wait for a stream lagging in file order
  chunk_size_bytes: 1048576                      # uncompressed chunk size of files voodoo writes

frontends:
  tof:                          # time-of-flight depth image -> free 3D points
    weight: 1.0                 # weight of one ToF point (paper: 3D points 1.0)
    min_range_m: 0.5            # valid depth range (paper: 0.5 m .. 7.5 m), on the depth z
    max_range_m: 7.5
    edge_relative: 0.04         # neighbour on the same surface if |dz| <= max(edge_min_m, edge_relative * z)
    edge_min_m: 0.03
    min_surface_neighbours: 3   # fewer such neighbours (of 8): a flying pixel at a depth edge, dropped
  stereo:                       # stereo pair -> OpenCV semi-global matcher -> free 3D points
    weight: 0.5                 # weight of one stereo point (depth error grows with z^2)
    min_disparity: 0            # pixels
    num_disparities: 64         # search range, a multiple of 16 (0.5 m at 320x240, ~9 cm baseline)
    block_size: 5               # odd matching block size, pixels
    p1_factor: 8                # P1 = p1_factor * block_size^2 (smoothness, disparity steps of 1)
    p2_factor: 32               # P2 = p2_factor * block_size^2 (larger disparity steps)
    disp12_max_diff: 1          # left-right consistency check, pixels (negative: off)
    pre_filter_cap: 31          # clip of the x-derivative prefilter
    uniqueness_ratio: 10        # percent margin of the best match over the second best
    speckle_window_size: 60     # largest speckle region removed, pixels (0: off)
    speckle_range: 2            # disparity variation within a speckle region
    mode: sgbm_3way             # sgbm, hh, sgbm_3way or hh4
    min_range_m: 0.5            # depths outside [min, max] are dropped as far-off matches
    max_range_m: 7.5
  skin:                         # skin-colour face and hands on the rectified left image
    face_weight: 30.0           # weight of the face ray (paper: 30), times its confidence
    hand_weight: 20.0           # weight of a hand ray (paper: 20), times its confidence
    limb_point_weight: 1.0      # weight of a stereo point on a face/hand blob (skin3d), times confidence
    prior_mean_rg: [0.46, 0.31] # generic skin prior: mean of normalised r = R/(R+G+B), g = G/(R+G+B)
    prior_std_rg: [0.04, 0.025] # its standard deviations in r and g
    prior_corr_rg: -0.3         # its r-g correlation
    threshold_sigma: 2.8        # Mahalanobis distance from the model that still counts as skin
    min_intensity: 40.0         # (R+G+B)/3 below this is too dark to judge (never skin)
    adaptation_rate: 0.1        # share of one frame's accepted blob pixels in the adapted model
    accept_confidence: 0.5      # labels at least this confident adapt the model
    max_drift_sigma: 2.5        # adapted mean further than this from the prior: back to the prior
    min_std_scale: 0.5          # adapted standard deviations stay within [min, max] x the prior's
    max_std_scale: 2.0
    open_px: 3                  # morphological opening/closing kernel, pixels
    min_blob_area_px: 20        # smaller skin blobs are ignored
    max_blobs: 8                # only the largest blobs are labelled
    gate_m: 0.45                # a blob further than this from its predicted point is not that label
    face_area_m2: 0.025         # expected skin area of a face (for the size check and depth guess)
    hand_area_m2: 0.012         # expected skin area of a hand
    size_tolerance: 5.0         # blob area must lie within expected / tol .. expected * tol
    share_area_ratio: 0.7       # a blob this large x (sum of both expected areas) serves two labels
    shared_confidence: 0.5      # confidence factor of a label that shares a merged blob
    unpredicted_confidence: 0.3 # confidence of labels guessed from the image layout (no prediction)
    min_confidence: 0.05        # labels below this confidence give no relation
    erode_px: 2                 # blob erosion before taking its stereo points, pixels
    max_point_spread_m: 0.15    # blob stereo points further than this from their median are dropped
  external:                     # keypoints / markers of another detector (schema: frontends/external.py)
    keypoint_weight: 10.0       # weight of a 2D keypoint ray, times its confidence
    marker_weight: 30.0         # weight of a 3D marker, times its confidence
    min_confidence: 0.1         # entries less confident than this are dropped
    name_map:                   # detector names -> model point names (COCO keypoints by default)
      left_shoulder: l_shoulder
      left_elbow: l_elbow
      left_wrist: l_wrist
      left_hip: l_hip
      left_knee: l_knee
      left_ankle: l_ankle
      right_shoulder: r_shoulder
      right_elbow: r_elbow
      right_wrist: r_wrist
      right_hip: r_hip
      right_knee: r_knee
      right_ankle: r_ankle

model: {}

tracker: {}

evaluation:
  grace_s: 0.5     # first seconds of a sequence not scored (the tracker initialises there)
  lost_m: 0.20     # a joint further than this from its ground truth is lost in that frame
  recover_s: 2.0   # a loss episode longer than this (or still open at the end) gives class 0
  pck_m: 0.10      # PCK threshold: fraction of joint errors at most this

synth: {}

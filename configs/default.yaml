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
  external_topic: /voodoo/external               # external keypoints/markers, JSON messages (schema: voodoo_cli/frontends/external.py)
  max_pending_frames: 32                         # driving frames that may wait for a stream lagging in file order
  chunk_size_bytes: 1048576                      # uncompressed chunk size of files voodoo writes

frontends:
  background:                   # the session's static background per depth pixel (frontends/background.py)
    enabled: true               # build it in a pre-pass over the depth frames (only where the depth camera does not move)
    max_frames: 48              # depth frames sampled for it, spread evenly over the session (bounds memory)
    min_support: 0.05           # a surface seen in at least this share of them can be background ...
    min_support_frames: 2       # ... and in at least this many; the farthest such surface is the background
    sigmas: 3.0                 # points this many range-noise sigmas in front of the background are on the body
    min_neighbours: 3           # a foreground pixel with fewer foreground neighbours (of 8) is noise
    grow_min_seeds: 10          # a surface (between depth breaks, off the floor) with this many foreground pixels is foreground whole (0: off) ...
    grow_min_share: 0.02        # ... if they are at least this share of its pixels
    grow_floor_m: 0.06          # pixels this near the floor plane never join a grown surface
    static_translation_m: 0.01  # camera poses that differ less are the same (sensor static)
    static_rotation_rad: 0.005
    plane_distance_m: 0.03      # RANSAC inlier distance of floor and wall planes (Open3D segment_plane)
    plane_iterations: 500       # RANSAC iterations per plane
    max_planes: 4               # planes searched for in the background, largest first
    min_plane_points: 300       # a plane has at least this many background points
    max_floor_tilt_deg: 20.0    # the floor's normal lies within this of world z
    max_plane_points: 20000     # the background cloud is thinned evenly to this many points for RANSAC
  tof:                          # time-of-flight depth image -> free 3D points (and points on the body)
    weight: 1.0                 # weight of one ToF point at reference_range_m (paper: 3D points 1.0)
    noise_at_2m_m: 0.01         # range noise (1 sigma) at 2 m, growing linearly with range
    accuracy_m: 0.01            # systematic error (1 sigma) at any range (paper: accuracy within a few cm)
    reference_range_m: 2.0      # points weigh weight * sigma(reference)^2 / sigma(z)^2
    min_range_m: 0.5            # valid depth range (paper: 0.5 m .. 7.5 m), on the depth z
    max_range_m: 7.5
    edge_relative: 0.02         # neighbour on the same surface if |dz| <= max(edge_min_m, edge_relative * z)
    edge_min_m: 0.02            # (a surface slanting more than 2 % of its depth per pixel counts as an edge)
    min_surface_neighbours: 3   # fewer such neighbours (of 8): a flying pixel at a depth edge, dropped
  stereo:                       # stereo pair -> OpenCV semi-global matcher -> free 3D points
    disparity_noise_px: 0.2     # matching noise (1 sigma): depth error z^2 * this / (f * baseline), weight by it
    accuracy_m: 0.01            # systematic error (1 sigma) added to it
    tof_conflict_sigmas: 3.0    # stereo points further than this many combined sigmas off the ToF surface are dropped
    tof_fill_only: true         # stereo points only where the ToF has no return (where both see, the ToF is the measurement)
    tof_cover_px: 2             # ... nor within this many ToF pixels of one (silhouette gaps of the ToF's edge filter)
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
    person_margin_m: 0.5        # match only around the tracked person: posture points widened by this (0: whole image)
    match_scale: 1.0            # match the pair downscaled by this (0.5: an eighth of the work, a point per 2x2 pixels); 1: full resolution
  skin:                         # skin-colour face and hands on the rectified left image
    face_weight: 30.0           # weight of the face ray (paper: 30), times its confidence
    hand_weight: 20.0           # weight of a hand ray (paper: 20), times its confidence
    limb_point_weight: 1.0      # weight of a stereo point on a face/hand blob (skin3d), times confidence
    prior_mean_rg: [0.44, 0.318] # generic skin prior: mean of normalised r = R/(R+G+B), g = G/(R+G+B)
    prior_std_rg: [0.028, 0.012] # its standard deviations in r and g (narrow across the skin line)
    prior_corr_rg: -0.5         # its r-g correlation (g falls as r rises from light to dark skin)
    threshold_sigma: 2.8        # Mahalanobis distance from the model that still counts as skin
    min_intensity: 15.0         # (R+G+B)/3 below this is too dark to judge (never skin)
    adaptation_rate: 0.1        # share of one frame's accepted blob pixels in the adapted model
    accept_confidence: 0.5      # labels at least this confident adapt the model
    max_drift_sigma: 2.5        # adapted mean further than this from the prior: back to the prior
    min_std_scale: 0.5          # adapted standard deviations stay within [min, max] x the prior's
    max_std_scale: 2.0
    open_px: 3                  # morphological opening/closing kernel, pixels
    min_blob_area_px: 20        # smaller skin blobs are ignored
    ray_support_m: 0.3          # a ray whose 3D data lie further than this from the point it pulls its model point to weighs (this / distance)^2
    max_blobs: 24               # only the largest blobs are labelled (furniture may break into many)
    root_weight: 0.25           # hand labels: weight of the blob's distance from the elbow (ties after a clap)
    max_background_share: 0.5   # a face guessed on the static background ranks below one that moved
    gate_m: 0.45                # a blob further than this from its predicted point is not that label
    depth_gate_m: 0.5           # a blob whose stereo depth is further than this off the prediction is not it
    face_area_m2: 0.025         # expected skin area of a face (for the size check and depth guess)
    hand_area_m2: 0.008         # expected skin area of a hand (0.004 edge-on .. 0.012 palm)
    size_tolerance: 5.0         # blob area must lie within expected / tol .. expected * tol
    reach_m: 0.9                # hands lie within this of the face (labels guessed without a prediction)
    person_range_m: [1.0, 6.0]  # a guessed face lies this far from the camera (by stereo depth or its size)
    shared_confidence: 0.5      # confidence factor of a label that shares a merged blob
    share_gates: 0.5            # a label shares a blob only within this many gates of it and of its owner
    split_min_gates: 0.15       # a shared blob is split only between predictions this many gates apart
    unpredicted_confidence: 0.3 # confidence of labels guessed from the image layout (no prediction)
    own_track_confidence: 0.4   # factor for a label followed from its own last blob where the posture lost it
    own_track_frames: 10        # ... for at most this many frames after the posture last confirmed it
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
  prefetch: true                # read and measure the next frame in a second thread while the tracker fits this one (the skin labels and the stereo window then follow the frame before the last)
  prefetch_process: false       # ... in a forked child process instead of a thread: a core of its own (the GIL lets a thread overlap little); Linux only; pays off only where a core is free

model:  # the body model (paper III-C, III-D); limb frames: x forward, y to the person's left, z along the limb
  # joints where H-Anim puts them, at the Drillis-Contini segment lengths (Winter's tables) of a 1.71 m person (table in README)
  scale: 1.0  # global scale of every size and offset below (1.0: a person of about 1.71 m; set from the height at initialisation)
  limbs:  # degenerate cylinders in tree order, parents first (the first one is the root)
  - name: torso  # limb name
    parent: null  # parent limb (null for the root)
    bottom: [0.115, 0.15]  # semi-axes (x, y) of the ellipse at z = 0, m (depths: NASA RP-1024 buttock/chest depth ~23/24 cm)
    top: [0.12, 0.17]  # semi-axes (x, y) of the ellipse at z = length, m
    length: 0.516  # m
    offset: [0.0, 0.0, 0.0]  # origin in the parent frame at rest, m
    rotation: [0.0, 0.0, 0.0]  # rotation vector (axis * angle, rad) parent <- limb at rest (about pi about x: pointing down)
    points: {humanoid_root: [0.0, 0.0, 0.026], vc7: [0.0, 0.0, 0.516], l_shoulder: [0.0, 0.186, 0.479], r_shoulder: [0.0, -0.186, 0.479], l_hip: [0.0, 0.086, 0.0], r_hip: [0.0, -0.086, 0.0]}  # joints and H-Anim feature points in the limb frame, m
  - name: head
    parent: torso
    bottom: [0.06, 0.06]
    top: [0.1, 0.085]
    length: 0.284
    offset: [0.0, 0.0, 0.516]
    rotation: [0.0, 0.0, 0.0]
    points: {vc7: [0.0, 0.0, 0.0], skullbase: [-0.0074, 0.0, 0.117], skull_vertex: [-0.018, 0.0, 0.284], sellion: [0.09, 0.0, 0.17]}
  - name: l_upper_arm
    parent: torso
    bottom: [0.05, 0.05]
    top: [0.04, 0.04]
    length: 0.32
    offset: [0.0, 0.186, 0.479]
    rotation: [3.241592653589793, 0.0, 0.0]
    points: {l_shoulder: [0.0, 0.0, 0.0], l_elbow: [0.0, 0.0, 0.32]}
  - name: l_lower_arm
    parent: l_upper_arm
    bottom: [0.04, 0.04]
    top: [0.035, 0.045]
    length: 0.437
    offset: [0.0, 0.0, 0.32]
    rotation: [0.0, 0.0, 0.0]
    points: {l_elbow: [0.0, 0.0, 0.0], l_wrist: [0.0, 0.0, 0.251], l_metacarpal_phalanx_3: [0.0, 0.0, 0.344]}
  - name: r_upper_arm
    parent: torso
    bottom: [0.05, 0.05]
    top: [0.04, 0.04]
    length: 0.32
    offset: [0.0, -0.186, 0.479]
    rotation: [3.041592653589793, 0.0, 0.0]
    points: {r_shoulder: [0.0, 0.0, 0.0], r_elbow: [0.0, 0.0, 0.32]}
  - name: r_lower_arm
    parent: r_upper_arm
    bottom: [0.04, 0.04]
    top: [0.035, 0.045]
    length: 0.437
    offset: [0.0, 0.0, 0.32]
    rotation: [0.0, 0.0, 0.0]
    points: {r_elbow: [0.0, 0.0, 0.0], r_wrist: [0.0, 0.0, 0.251], r_metacarpal_phalanx_3: [0.0, 0.0, 0.344]}
  - name: l_upper_leg
    parent: torso
    bottom: [0.08, 0.08]
    top: [0.055, 0.055]
    length: 0.421
    offset: [0.0, 0.086, 0.0]
    rotation: [3.141592653589793, 0.0, 0.0]
    points: {l_hip: [0.0, 0.0, 0.0], l_knee: [0.0, 0.0, 0.421]}
  - name: l_lower_leg
    parent: l_upper_leg
    bottom: [0.05, 0.05]
    top: [0.04, 0.04]
    length: 0.49
    offset: [0.0, 0.0, 0.421]
    rotation: [0.0, 0.0, 0.0]
    points: {l_knee: [0.0, 0.0, 0.0], l_ankle: [0.0, 0.0, 0.423]}
  - name: r_upper_leg
    parent: torso
    bottom: [0.08, 0.08]
    top: [0.055, 0.055]
    length: 0.421
    offset: [0.0, -0.086, 0.0]
    rotation: [3.141592653589793, 0.0, 0.0]
    points: {r_hip: [0.0, 0.0, 0.0], r_knee: [0.0, 0.0, 0.421]}
  - name: r_lower_leg
    parent: r_upper_leg
    bottom: [0.05, 0.05]
    top: [0.04, 0.04]
    length: 0.49
    offset: [0.0, 0.0, 0.421]
    rotation: [0.0, 0.0, 0.0]
    points: {r_knee: [0.0, 0.0, 0.0], r_ankle: [0.0, 0.0, 0.423]}
  # joints: elastic bands between adjacent limbs. Limits: ranges of motion after the AAOS tables (Greene and Heckman 1994):
  # elbow flexion 0-150 deg (-5 .. 150 allowed), knee 0-135; shoulder flexion 0-180, extension 0-60, adduction 30-45: a 115 deg
  # cone around out-and-forward; hip flexion 0-120, extension 0-30, abduction 0-45: a 75 deg cone around forward-and-down.
  # A limb past its range is pulled back (artificial correspondences of the joint's stiffness on its axis).
  joints:
  - name: vc7  # the joint point (one of the child's points)
    parent: torso  # parent limb
    child: head  # child limb
    type: elliptic  # universal (one band), hinge (bands along axis), elliptic (bands on an ellipse around axis)
    axis: [0.0, 0.0, 1.0]  # hinge axis / ellipse normal in the child frame
    size: [0.05, 0.05]  # hinge: half-length along the axis; elliptic: semi-axes, m
    bands: 6  # number of bands (hinge, elliptic)
    stiffness: 10.0  # weight of each band's correspondences
    flexion: null  # (lo, hi) rad, the child's turn about axis from rest (+: its z towards its +x); null: no limit
    cone_axis: [0.0, 0.0, -1.0]  # the child's z stays within cone_angle of this unit direction (parent frame, rest)
    cone_angle: null  # rad; null: no limit
  - name: l_shoulder
    parent: torso
    child: l_upper_arm
    type: universal
    axis: [0.0, 1.0, 0.0]
    size: [0.0, 0.0]
    bands: 1
    stiffness: 20.0
    flexion: null
    cone_axis: [0.5, 0.866, 0.0]
    cone_angle: 2.0
  - name: l_elbow
    parent: l_upper_arm
    child: l_lower_arm
    type: hinge
    axis: [0.0, 1.0, 0.0]
    size: [0.04, 0.0]
    bands: 2
    stiffness: 10.0
    flexion: [-0.09, 2.62]
    cone_axis: [0.0, 0.0, -1.0]
    cone_angle: null
  - name: l_hip
    parent: torso
    child: l_upper_leg
    type: universal
    axis: [0.0, 1.0, 0.0]
    size: [0.0, 0.0]
    bands: 1
    stiffness: 20.0
    flexion: null
    cone_axis: [0.707, 0.0, -0.707]
    cone_angle: 1.31
  - name: l_knee
    parent: l_upper_leg
    child: l_lower_leg
    type: hinge
    axis: [0.0, 1.0, 0.0]
    size: [0.05, 0.0]
    bands: 2
    stiffness: 10.0
    flexion: [-2.36, 0.09]
    cone_axis: [0.0, 0.0, -1.0]
    cone_angle: null
  - name: r_shoulder
    parent: torso
    child: r_upper_arm
    type: universal
    axis: [0.0, 1.0, 0.0]
    size: [0.0, 0.0]
    bands: 1
    stiffness: 20.0
    flexion: null
    cone_axis: [0.5, -0.866, 0.0]
    cone_angle: 2.0
  - name: r_elbow
    parent: r_upper_arm
    child: r_lower_arm
    type: hinge
    axis: [0.0, 1.0, 0.0]
    size: [0.04, 0.0]
    bands: 2
    stiffness: 10.0
    flexion: [-0.09, 2.62]
    cone_axis: [0.0, 0.0, -1.0]
    cone_angle: null
  - name: r_hip
    parent: torso
    child: r_upper_leg
    type: universal
    axis: [0.0, 1.0, 0.0]
    size: [0.0, 0.0]
    bands: 1
    stiffness: 20.0
    flexion: null
    cone_axis: [0.707, 0.0, -0.707]
    cone_angle: 1.31
  - name: r_knee
    parent: r_upper_leg
    child: r_lower_leg
    type: hinge
    axis: [0.0, 1.0, 0.0]
    size: [0.05, 0.0]
    bands: 2
    stiffness: 10.0
    flexion: [-2.36, 0.09]
    cone_axis: [0.0, 0.0, -1.0]
    cone_angle: null

tracker:  # the fusion ICP loop (paper IV-B), lost limbs, initialisation
  floor_height: 0.1  # step 1: free points lower than this above the floor (the plane found in the data, else z = 0) are dropped, m
  body_box_margin: 0.2  # step 1: enlargement of the whole-body bounding box, m
  kdtree_prune: true  # step 1: also drop free points far from the model surface (Open3D KD-tree search)
  kdtree_radius: 0.1  # step 1: KD-tree pruning keeps points within this distance of the model surface, m
  kdtree_spacing: 0.05  # step 1: spacing of the model surface samples searched against, m
  limb_box_margin: 0.05  # step 2: enlargement of each limb's bounding box, m (wider lets a swinging leg or arm take its neighbour's points)
  overlap: exclusive  # step 2: points in several limb boxes: shared | exclusive (nearest limb) | adjacent (nearest and its neighbours)
  sampling_factor: 0.5  # step 3: fraction of each limb's points kept, (0, 1]
  min_points_per_limb: 30  # step 3: a limb keeps at least this many points (all it has, if fewer)
  max_points_per_limb: 150  # step 3: a limb keeps at most this many points
  max_distance: 0.1  # step 4: correspondences further than this from the limb surface are dropped, m
  data_end_points: [l_ankle, r_ankle]  # step 4: a limb that carries one of these points takes no data past it along its axis: below the ankle lies the foot, which the model lacks (its points would pull the lower leg forward); []: none
  max_iterations: 10  # steps 1-7 are repeated at most this often per frame (fast limbs, a swinging leg, need more than 8)
  prediction: 0.5  # start each frame this fraction of each limb's last motion ahead (0: from the last poses, 1: constant velocity)
  carry_unheld: true  # a limb without data in the last frame starts where its parent's start pose carries it at its last joint angle
  epsilon: 1.0e-06  # stop when one iteration improves the weighted mean squared distance by less than this, m^2
  prior_weight: 0.5  # weight of six points per limb held in place (keeps underdetermined limbs still)
  lost_min_weight: 8.0  # a limb whose data correspondences weigh less than this in all has a bad frame (a ToF point weighs 1)
  lost_frames: 10  # a limb is lost after this many bad frames in a row
  lost_residual: 0.06  # a limb with a weighted RMS residual above this has a bad frame, m
  limb_free_share: 0.6  # a limb more of whose sensor-facing surface (with evidence) the sensors see through has a bad frame
  limb_free_min_samples: 10  # ... judged only with at least this many surface samples with evidence
  reseat_lost: true  # put a limb back on its parent in the rest posture when it and all below it are lost (all lost: search again)
  limb_recovery: true  # a limb chain (arm, leg) explaining less of the person than lies unexplained within its reach is tried in other postures (tracker/recovery.py)
  limb_recovery_min_gain: 0.03  # ... and re-seated where one explains at least this fraction of the person's points more (truncated least-squares cost), and never less than lost_min_weight points
  limb_recovery_retry_frames: 5  # ... after a trial that changed nothing, the chain waits this many frames (doubled after each further one, to 8 times)
  limb_recovery_lost: true  # ... a chain with a lost limb (no data for lost_frames) is tried too (a leg only where floor_contact_weight is 0: the floor contact is its prior), and re-seated where a trial gives the lost limbs their data back, lands on data (limb_free_min_samples, more seen than seen through), and explains at least lost_min_weight points more
  out_of_view_rest: true  # a part (head, arm; a leg only where it lies in view: out of view floor_contact_weight holds it) whose rest posture on the torso lies outside every sensor's view, and that explains almost nothing of its own (limb_recovery_min_gain), is held at rest on the torso rather than pulled into the visible data; likewise a forearm on its upper arm as fitted
  hip_rotation_deg: 45.0  # an unseen leg's knee points forward (a lower leg its data did not hold in the last frame): turned about its hip-ankle line to within this of the torso's forward direction (hip internal/external rotation 0-45 deg, AAOS); negative: off
  facing_trial_frames: 15  # every this many frames the model turned round (front and back swapped) is tried (0: never) ...
  facing_min_gain: 0.01  # ... and kept where it explains this fraction of the person's points more (never less than lost_min_weight points) (the same model turned: no prior favours either; on real depth the two differ by less than 0.2 % from noise alone)
  face_facing_min_weight: 15.0  # a face ray this heavy (a confident face label: 30 x confidence 0.5) meeting the back of the head of a model facing more than 120 degrees from its camera turns it round, until such a ray seen squarely on the model's face confirms its facing
  initialisation: auto  # auto (find the person in the free points) | config (standing at start_position)
  start_position: [0.0, 2.0]  # initialisation config: (x, y) on the floor, m
  start_yaw: -1.5707963267948966  # initialisation config: facing (cos yaw, sin yaw, 0), rad
  init_floor_height: 0.08  # initialisation auto: points below this are floor, m
  init_max_range: 6.0  # initialisation auto: points further from the world origin (horizontally) are background, m
  init_voxel: 0.05  # initialisation auto: voxel size of the connected-component clustering, m
  init_max_height: 2.3  # initialisation auto: points above this are ignored (no person is taller), m
  init_max_width: 2.0  # initialisation auto: a candidate's horizontal extent is at most this (arms out), m
  init_min_points: 150  # initialisation auto: a candidate cluster has at least this many points
  init_max_candidates: 5  # initialisation auto: at most this many of the largest clusters are tried
  init_plane_distance: 0.03  # initialisation auto, free points only: a point this near a room plane lies on it, m
  init_plane_min_extent: 2.5  # initialisation auto, free points only: a plane wider than this is room (wall, floor), not a person, m
  init_max_planes: 3  # initialisation auto, free points only: at most this many room planes are removed
  init_floor_contact: 0.25  # initialisation auto: a candidate reaching this low stands in view on the floor (scale from its extent if its top is in view too), m
  init_top_points: 5  # initialisation auto: the top of a candidate (the head, for the scale) is the median height of its this many highest points (a percentile sinks with the number of points: the 99.5th lies some rows of pixels below the crown)
  init_arm_raises: [0.0, 1.47, 2.8]  # initialisation auto: arm postures tried, raised sideways from hanging (0: down, 1.47: out, 2.8: up), rad
  init_facings_deg: [0.0, 90.0, -90.0]  # initialisation auto: facings tried, turned from facing the sensor, degrees (depth alone does not tell front from back: 180 is only told from 0 by noise; the walking direction turns the model round)
  init_refine_best: 4  # initialisation auto: this many best-scoring hypotheses are refined by the loop
  init_away_penalty: 0.05  # initialisation auto: facing away must score this much better than facing the sensor to win (depth hardly tells front from back)
  init_unusual_penalty: 0.01  # initialisation auto: ... and each step of arm raise, turn or shift this much (a tie-break where the data cannot tell)
  init_refine_iterations: 4  # initialisation auto: loop iterations refining each of them
  init_fit_distance: 0.1  # a point this near the model surface is explained by it; a model sample this near the data is supported, m
  init_min_supported: 20  # a model with fewer surface samples supported by data scores 0 (not in view)
  init_min_score: 0.7  # initialisation auto: the best start needs explained fraction x surface support of at least this
  init_retry_frames: 2  # initialisation auto: after a search that found nobody, search again in this many frames (1: every frame; the backward pass fills the frames between)
  view_bin: 0.01  # direction bins of the range images that tell supported, occluded and free space, rad
  free_space_margin: 0.15  # a model sample with data this far beyond it is in free space (the sensor saw through it), m
  point_sigma_m: 0.014  # depth error (1 sigma) of a 3D point of weight 1 (frontends: a ToF point at tof.reference_range_m); a point of weight w: this / sqrt(w), m
  evidence_sigmas: 3.0  # this many of a point's depth errors widen init_fit_distance and free_space_margin (in quadrature) for the start and the whole-body check
  loss_min_score: 0.5  # each frame: a model scoring below this (explained body points x surface support) has a bad frame
  loss_frames: 10  # the whole person is lost after this many bad frames in a row (as a limb after lost_frames): no joints, search again
  loss_check_points: 6000  # the per-frame check thins each depth cloud to at most this many points
  init_tof_only: true  # where the ToF is among the inputs the start looks for the person in its points only and judges its hypotheses on its view alone (stereo beyond its view has no background)
  init_ray_distance: 2.5  # initialisation auto, 2D input only: face put this far along its ray where its height crossing is unusable, m
  init_ray_min: 1.0  # initialisation auto, 2D input only: nearest face crossing along the ray that is believed, m
  init_ray_max: 4.0  # initialisation auto, 2D input only: furthest face crossing along the ray that is believed, m
  kernels: numba  # the loop's per-point work: numba (compiled kernels) | numpy (the reference they are tested against; same fit to rounding)
  body_size:  # the person's own proportions, estimated while tracking (voodoo_cli/tracker/body_size.py); ranges are factors on the
    # prior (default proportions at the person's height): adult segment lengths vary ~5 % (1 SD) of their stature-scaled mean,
    # breadths 6-8 % (NASA Anthropometric Source Book, NASA RP-1024, 1978; Drillis-Contini in Winter's tables): about 3 SD
    enabled: true  # false: keep the default proportions (only the global scale is set, at initialisation)
    prior_frames: 3.0  # evidence of the prior, in supporting frames (the estimate moves from it as frames support a dimension)
    window_frames: 8  # a dimension's value is the median of its last this many supporting frames
    min_points: 15  # a limb supports a dimension with at least this many data correspondences ...
    max_residual: 0.03  # ... and a weighted RMS residual at most this, m
    data_iterations: 1  # least-squares steps of each limb alone on its own data before it is measured (1: Horn on the fit's last correspondences; more: an ICP that settles the limb where its data are, see body_size.data_poses)
    data_trim: .inf  # ... leaving out data further than this from the limb in those steps (a misplaced joint lets a limb's box take in its neighbour's surface), m; .inf: none
    facing_spread: 0.7  # widths only while the torso's data span this fraction of its width (facing the sensor)
    min_bend: 0.5  # the upper arm's/leg's share of the limb only with the elbow/knee bent at least this much, rad
    max_standing_tilt: 0.25  # the leg's length from the floor only with the lower leg this near vertical and straight, rad
    min_change: 0.005  # a new model only when a length moved this much (or a ratio or semi-axis 5 %), m
    length_range: [0.8, 1.2]  # torso, head, arm and leg lengths, shoulder height
    width_range: [0.75, 1.25]  # shoulder and hip spacing
    share_range: [0.9, 1.1]  # the upper arm's/leg's share of the arm's/leg's length
  backward_pass: true  # batch: track backwards from a confident frame over the frames before it (not found, lost) and keep the better explained
  backward_max_frames: 100  # batch: at most this many frames are held for the backward pass, and the frames of a track on none of what moved (the body points) are passed on this many frames late (memory bound: about 10 MB a frame at 640 x 480 with stereo)
  backward_agree_m: 0.15  # batch: after a loss the backward pass goes on through the track before it until the two agree (mean joint gap below this, m): a track lost may never have been on the person
  heading_min_speed: 0.5  # a person whose torso moves this fast over heading_window_s walks forward: the model is turned toward the motion, m/s
  heading_window_s: 0.5  # the torso's motion is measured over this span, s
  heading_tolerance_deg: 15.0  # facing this near the walking direction is left alone (the torso twists while walking), degrees
  floor_contact_weight: 10.0  # an ankle whose leg data did not hold in the last frame (out of view, hidden) is held at its standing height above the floor with this weight (a ToF point weighs 1; 0: off)
  heading_gain: 1.0  # before each fit the model turns this fraction of the excess toward the walking direction (0: never; 1: to within heading_tolerance_deg; the fit's data may turn it back, as where a person steps sideways seen from the front); facing against it (120 deg off): turned round at once
  heading_path_order: 2  # the walking velocity from the torso's path over heading_window_s: 1 its mean (the ends' difference: half the window late, 45 degrees behind a walker turning 90 degrees a second), 2 the velocity now of the least-squares constant-acceleration path
  walk_prediction: true  # where the torso walks (heading_min_speed over heading_window_s), each fit starts with the torso moved on by its velocity over that window and the other limbs hanging from it at their joints (else prediction times the last frame's motion: a walker is left behind)
  walk_uncross_legs: true  # where the torso walks, a fit whose feet cross (the left ankle right of the right one, across the hips' line) is tried with each leg re-aimed at the other's foot, refined by init_refine_iterations, and kept where it explains the person's points no worse: walking feet never cross the midline, a leg taking the other's data does
  nearer_person: true  # while tracking, body points (what moved) outside the model's box and nearer the sensor than its torso are searched for a start (init_min_points of them, the start's score); one found replaces the track: the person meeting the robot is the nearest, as at the start

evaluation:
  grace_s: 0.5     # first seconds of a sequence not scored (the tracker initialises there)
  lost_m: 0.20     # a joint further than this from its ground truth is lost in that frame
  recover_s: 2.0   # a loss episode longer than this (or still open at the end) gives class 0
  pck_m: 0.10      # PCK threshold: fraction of joint errors at most this

tracks:  # what tracks.mcap names and draws (joints, poses and tracks.csv are always complete)
  frame_prefix: voodoo/  # before every TF frame of the track (voodoo/l_elbow): apart from the session's frames
  max_lines: 0           # correspondence lines drawn per frame, shared fairly between kinds; 0 = none
  mesh_segments: 12      # points around each ellipse of a limb's frustum mesh (4 x this triangles a limb)

render:  # voodoo render: pictures like the paper's Fig. 4 (colour | depth | 3D view)
  panel_width: 480          # width of each of the three panels, pixels (even)
  panel_height: 360         # height of the picture, pixels (even)
  depth_min: 0.5            # depth drawn brightest, m
  depth_max: 7.5            # depth drawn darkest, m
  depth_colormap: bone      # OpenCV colour map of the depth panel (bone, jet, turbo, ...)
  fill_alpha: 0.35          # opacity of the limb silhouettes over the colour image
  ellipse_samples: 24       # points sampled around each limb ellipse
  view_azimuth_deg: 40.0    # 3D view: turned about the vertical from the direction towards the robot
  view_elevation_deg: 20.0  # 3D view: raised above the horizontal
  view_distance: 3.2        # 3D view: distance from the person's root, m
  view_fov_deg: 50.0        # 3D view: horizontal field of view
  grid_spacing: 0.5         # floor grid line spacing, m
  grid_extent: 3.0          # floor grid reach around the person, m
  ray_overshoot: 0.5        # measured rays drawn this far past their model point, m
  video_fps: 0.0            # video frame rate; 0: from the stamps of the rendered frames

synth:
  sequence_set: default  # the set `voodoo synth OUT` writes: default (movements x subjects) or wide
  movements: []          # movements of the generated set; empty = all ten of the motion library
  subjects: 10           # subjects of the generated set (the first N of the ten)
  duration_s: 12.0       # length of each generated sequence
  seed: 0                # everything generated is deterministic by this seed
  threads: 1             # ray-casting threads per process (the set runs one process per core)
  tof:
    width: 160           # pixels (SwissRanger)
    height: 124
    fov_x_deg: 47.5      # horizontal field of view; square pixels give the vertical one
    range_min_m: 0.5     # nearer returns are dropped
    range_max_m: 7.5     # farther returns are dropped; also the unambiguous range (phase wrap)
    rate_hz: 20.0        # ToF frames per second (drives the frames and the ground truth)
    edge_subsamples: 3   # sub-rays per side at depth edges; their phases mix into flying pixels
    edge_threshold_m: 0.04  # a 3x3 neighbourhood spanning more range than this is a depth edge
    noise_at_2m_m: 0.01  # range noise std of a frontal target of IR reflectivity 0.5 at 2 m (std ~ 1/sqrt(amplitude))
    min_amplitude: 0.015 # no return below this amplitude (relative to that target at 2 m)
    dropout_rate: 0.003  # fraction of pixels without return at random
  stereo:
    width: 320           # pixels (mega-d)
    height: 240
    fov_x_deg: 58.0      # horizontal field of view
    baseline_m: 0.09     # distance between the rectified cameras
    rate_hz: 20.0        # stereo frames per second
    blur_px: 0.6         # optical blur, Gaussian std in pixels
    noise_levels: 2.0    # sensor noise std in grey levels (0..255)
    right_encoding: mono8  # rgb8 or mono8 for the right image (grey: a third of the bytes)
  head:
    height_m: 1.4        # sensor head above the floor (robot at the origin, looking along +x)
    pitch_deg: 10.0      # how far the head looks down
    tof_offset_m: [0.0, -0.045, -0.07]  # ToF camera from the left camera (head frame: x fwd, y left, z up)
  scene:
    distance_m: [2.3, 3.2]  # range of the person's start distance in front of the robot
    lateral_m: 0.3       # at most this far to the side
    yaw_jitter_deg: 15.0 # at most this far from facing the robot
    start_stamp_s: 1767225600.0  # stamp of the first frame (seconds since the epoch)
  demo:
    movement: wave       # movement of recordings/demo.mcap
    subject: 3           # its subject index
    seed: 7              # its seed
    duration_s: 5.0      # its length (ToF at 20 Hz: about 3.3 MB)
    stereo_rate_hz: 4.0  # every 5th frame (about 0.25 MB each): the file stays under 10 MB
    right_encoding: mono8  # grey right image: a third of the bytes of rgb8
  wide:                  # the wide set (--set wide): drawn per sequence, deterministic by synth.seed
    sequences: 40        # sequences of the set (a set of N is the first N of a longer one)
    duration_s: 6.0      # length of each sequence (640 x 480 depth costs: keep it short)
    head_height_m: [0.8, 1.8]  # sensor head above the floor
    pitch_deg: [0.0, 25.0]     # how far the head looks down
    distance_m: [1.0, 5.0]     # the person's pelvis in front of the robot at the first frame
    close_range_m: [1.0, 1.6]  # distances of the upper-body-only view
    yaw_jitter_deg: 35.0       # standing people face the robot within this
    walk_speed_m_s: [0.8, 1.4] # straight walks towards the robot
    second_person_behind_m: [0.8, 2.0]  # a second person crosses this far behind the first one
    stereo_max_rate_hz: 15.0   # stereo at the ToF rate / the smallest whole number that brings it below this
    subjects: []               # subject indices of the cast to draw from; empty = all ten
    # Decks: sequence i takes entry i mod len of a seeded shuffle (reshuffled each round), so every
    # entry appears once the set is as long as the list; list an entry twice to have it twice as often.
    movements: [point, walk, wave, shake_hands, bow, clap, sit_down, raise_arms, squat, turn,
                walk_toward, walk_toward, walk_in, walk_in]  # walk_toward: straight at the robot; walk_in: across from outside the view
    views: [full, full, head_out, legs_out, upper_body]  # of standing movements (walks show what their path shows)
    rooms: [bare, one_box, cluttered]  # bare: floor, walls and ceiling only
    start_poses: [arms_down, arms_down, arms_up, arms_sideways]
    second_person: [false, false, true]  # someone walking across behind the person
    cameras:             # depth cameras (ToF topic); one of the rates is drawn per sequence
      - {name: swissranger_176x144, width: 176, height: 144, fov_x_deg: 43.6, rates_hz: [15.0, 20.0, 25.0]}
      - {name: swissranger_160x120, width: 160, height: 120, fov_x_deg: 47.5, rates_hz: [15.0, 20.0, 25.0, 30.0]}
      - {name: kinect_320x240, width: 320, height: 240, fov_x_deg: 57.0, rates_hz: [30.0, 15.0]}
      - {name: kinect_640x480, width: 640, height: 480, fov_x_deg: 57.0, rates_hz: [15.0, 30.0]}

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

frontends: {}

model: {}

tracker: {}

evaluation:
  grace_s: 0.5     # first seconds of a sequence not scored (the tracker initialises there)
  lost_m: 0.20     # a joint further than this from its ground truth is lost in that frame
  recover_s: 2.0   # a loss episode longer than this (or still open at the end) gives class 0
  pck_m: 0.10      # PCK threshold: fraction of joint errors at most this

synth: {}

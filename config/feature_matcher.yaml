# feature_matcher parameters at their defaults (written by python tools/write_reference.py).
# Load with: --ros-args --params-file feature_matcher.yaml
/**:
  ros__parameters:
    search_radius: 80.0  # most px a point moves between frames; 0 = unbounded (brute force) [0.0 .. 10000.0]
    min_gap: 0  # reject matches whose second-best minus best L1 distance is smaller [0 .. 4212]
    max_ratio: 1.0  # reject matches with best > max_ratio x second-best L1 distance (1 = off) [0.01 .. 1.0]
    detector: 'harris'  # keypoint detector [one of: harris, gftt, fast, akaze, sift]
    max_keypoints: 1000  # most keypoints kept per frame [1 .. 20000]
    grid_rows: 4  # bucketing grid rows [1 .. 64]
    grid_cols: 8  # bucketing grid columns [1 .. 64]
    quality: 0.001  # harris/gftt: weakest corner kept, as a fraction of the strongest [1e-06 .. 0.5]
    min_distance: 3  # harris/gftt: side of the non-maximum suppression square, px (odd and at least 3: 1-3 are the same, an even side rounds up) [1 .. 99]
    fast_threshold: 12  # fast: intensity threshold [1 .. 255]
    subpixel: false  # harris/gftt: refine corners with cornerSubPix
    max_pixels: 518400  # frames of more pixels than this are shrunk to at most that many before matching, aspect kept (518400 = 960x540); the field is in the shrunk frame's px (0 = never) [0 .. 100000000]
    refine: true  # polish matched points to sub-pixel with a Lucas-Kanade track
    refine_max_shift: 1.0  # drop a match the polish moves further than this, px [0.1 .. 10.0]
    refine_max_backtrack: 0.3  # drop a match whose polished point tracks back further than this from its previous point, px [0.05 .. 10.0]
    refine_window: 9  # Lucas-Kanade window side for the polish, px (odd) [3 .. 31]
    keyframe_frames: 1  # most frames a field may span: while a field's motion stays under keyframe_motion_px, the next frame is matched against the same older frame (1 = consecutive pairs only) [1 .. 30]
    keyframe_motion_px: 0.5  # a field whose upper quartile of vector lengths is under this keeps its start frame for the next field (with keyframe_frames > 1), px [0.0 .. 100.0]
    skip_repeated: true  # skip a frame that repeats the last one (frame-rate conversion): the next frame pairs with the one kept
    repeated_ratio: 0.1  # a frame repeats the last one kept when their mean absolute difference is under this share of the stream's recent median difference [0.001 .. 1.0]
    image_transport: 'raw'  # camera input: 'raw' subscribes `image` (sensor_msgs/Image), 'compressed' `image/compressed` [one of: raw, compressed]
    max_stamp_jump: 0.5  # start over when consecutive stamps are further apart than this, s (a stamp going backwards always does) [0.001 .. 3600.0]
    debug_image: true  # draw the field on ~/debug/image (only while someone subscribes)
    health:
      period_s: 1.0  # seconds between the health reports on /diagnostics [0.1 .. 60.0]
      stale_input_s: 3.0  # WARN when no message arrived for this long, s [0.1 .. 3600.0]
      max_load: 0.9  # WARN when processing takes more than this share of the time (1 = slower than the input) [0.05 .. 1.0]
      max_reject_fraction: 0.5  # ERROR when more than this share of the last period's messages was rejected as bad input [0.0 .. 1.0]

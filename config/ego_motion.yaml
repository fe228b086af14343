# ego_motion parameters at their defaults (written by python -m syba_ros.ros.reference).
# Load with: --ros-args --params-file ego_motion.yaml
/**:
  ros__parameters:
    bin_width_deg: 10.0  # orientation histogram bin width, deg (divides 360) [1.0 .. 90.0]
    min_magnitude_px: 1.0  # vectors shorter than this do not vote (the motion floor), px [0.0 .. 1000.0]
    split_x: 0.5  # left/right split line as a fraction of the image width [0.1 .. 0.9]
    weighting: 'magnitude'  # histogram votes: vector length (magnitude) or one per vector (count, as in the paper) [one of: magnitude, count]
    peak_tolerance_deg: 45.0  # a histogram peak within this of -90/+90 counts as pointing left/right, deg [5.0 .. 85.0]
    peak_window_deg: 60.0  # the peak is the vote-weighted mean direction of the densest sector this wide (one bin width = the plain histogram peak), deg [1.0 .. 180.0]
    min_support: 0.5  # weakest share of a half's votes within the tolerance of its row's direction; below it the pair is uncertain [0.0 .. 1.0]
    min_vectors: 10  # fewest vectors in the field, and fewest moving vectors per half, for a decision [1 .. 100000]
    stationary_fraction: 0.3  # stationary when fewer than this share of the vectors move beyond the floor [0.0 .. 1.0]
    smoothing_pairs: 1  # classifier: pool the histograms of the last N pairs (1 = per pair) [1 .. 100]
    history_pairs: 5  # classifier: recent raw pairs abrupt motion is judged against [1 .. 100]
    min_history: 3  # classifier: fewest pairs of history before abrupt warnings [1 .. 100]
    magnitude_jump_ratio: 2.5  # abrupt when the median vector length changes by this factor against history [1.01 .. 1000.0]
    orientation_jump_deg: 60.0  # abrupt when a half's peak turns by more than this against history, deg [1.0 .. 180.0]
    max_stamp_jump: 0.5  # start over when consecutive stamps are further apart than this, s (a stamp going backwards always does) [0.001 .. 3600.0]
    depth:
      thresholds_px: [2.0, 5.0, 10.0, 20.0]  # vector lengths separating the depth classes, increasing, px [0.0 .. 10000.0]
      cell_px: 32  # side of the square cells of the depth map, px [4 .. 1024]
      min_vectors_per_cell: 2  # fewest vectors for a cell to get a class (else unknown) or a time to contact [1 .. 1000]
      ttc_min_radius_px: 20.0  # time to contact ignores vectors closer than this to the focus of expansion, px [0.0 .. 10000.0]
      foe_min_expanding: 0.7  # share of the vectors at least the first threshold long that must point away from the focus of expansion to accept it [0.5 .. 1.0]
      remove_common_motion: true  # measure lengths after subtracting the motion both image halves share (a turn's rotation)
      foe_margin: 0.5  # the focus of expansion may lie outside the image by this fraction of its size [0.0 .. 10.0]
    health:
      period_s: 1.0  # seconds between the health reports on /diagnostics [0.1 .. 60.0]
      stale_input_s: 3.0  # WARN when no message arrived for this long, s [0.1 .. 3600.0]
      max_load: 0.9  # WARN when processing takes more than this share of the time (1 = slower than the input) [0.05 .. 1.0]
      max_reject_fraction: 0.5  # ERROR when more than this share of the last period's messages was rejected as bad input [0.0 .. 1.0]

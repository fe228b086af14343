"""
The detection stage's parameters (``DetectionConfig``), shared by every cue and by ``detect``.

See docs/monitoring.md, "Detection (DetectionConfig)", for each parameter.
"""
from dataclasses import dataclass

from .config import check, setting


@dataclass(frozen=True)
class DetectionConfig:
    blur_size: int = setting(5, 'Gaussian blur of both frames before differencing, px (odd; '
                                '1 = off)', 1, 31)
    threshold: int = setting(20, 'difference above which a pixel changed (fixed mode), gray '
                                 'levels', 1, 255)
    adaptive: bool = setting(False, 'threshold at adaptive_k x the robust noise level of the '
                                    'difference instead of the fixed threshold')
    adaptive_k: float = setting(6.0, 'adaptive mode: threshold in robust standard deviations',
                                1.0, 50.0)
    adaptive_floor: int = setting(12, 'adaptive mode: lowest threshold, gray levels', 1, 255)
    open_size: int = setting(3, 'opening kernel side that removes speckle, px (1 = off)', 1, 31)
    close_size: int = setting(5, 'closing kernel side that fills small holes, px (1 = off)',
                              1, 63)
    group_fraction: float = setting(0.025, 'changed fragments closer than this fraction of the '
                                           'image width are one object', 0.0, 0.5)
    min_area: int = setting(120, 'smallest changed component kept as a candidate, px', 1,
                            1000000)
    outlier_threshold: float = setting(2.0, 'residual beyond which a vector moves against the '
                                            'background, px', 0.1, 100.0)
    min_outlier_vectors: int = setting(2, 'moving camera: outlier vectors a candidate needs',
                                       1, 1000)
    min_outlier_share: float = setting(0.25, 'moving camera: least share of the vectors inside a '
                                             'candidate that must be outliers', 0.0, 1.0)
    outlier_margin: int = setting(8, 'px a candidate box grows when counting its outlier '
                                     'vectors', 0, 200)
    parallax_angle: float = setting(40.0, 'moving camera: an outlier whose residual points '
                                          'away from the focus of expansion (above the '
                                          'horizon: or towards it) within this angle is static '
                                          'parallax, no support, deg (0 = off; receding '
                                          'vectors use the same cone)', 0.0, 90.0)
    still_motion: float = setting(0.5, 'a vector shorter than this keeps still, and the camera '
                                       'is still for the background model only while the '
                                       'median vector of enough of the scene is shorter '
                                       '(still_cell_share), px', 0.0, 20.0)
    still_cell_share: float = setting(0.1, 'still camera: least share of the grid cells '
                                           '(evidence_rows x evidence_cols) holding vectors '
                                           'whose median vector is shorter than still_motion, '
                                           'for the camera to be still', 0.0, 1.0)
    still_hold_s: float = setting(0.5, 'still camera: longest it stays still while the '
                                       'ego-motion class says it moves, or a pair has no '
                                       'camera model, but the scene keeps still '
                                       '(still_cell_share), as when a vehicle misleads the '
                                       'class or takes the features, s', 0.0, 10.0)
    moving_sigmas: float = setting(4.0, 'moving camera: a vector departs from the static scene '
                                        'when its motion across the line through the focus of '
                                        'expansion, or towards the focus, exceeds this many of '
                                        "the camera model's noise levels", 1.0, 100.0)
    strong_evidence: float = setting(3.0, 'moving camera: how many times the supporting vectors '
                                          'a thin or elongated box, or one centred above the '
                                          'horizon, needs (poles, rails, lane marks, the sky)',
                                     1.0, 100.0)
    road_share: float = setting(0.5, 'moving camera: a vector below the horizon is slower than '
                                     'the road when it expands by less than this share of the '
                                     "road's own motion at its row (the flat-road model's "
                                     'error grows with the motion, the noise does not); the '
                                     "road's profile stays within that band of the flat road",
                                0.0, 0.95)
    lane_road_share: float = setting(0.6, 'moving camera: what stands in the ego lane is '
                                          'told from the road by a band of this share about '
                                          "the road's motion at each row, as the pair's road "
                                          'profile reads it on the lanes beside (a sag ahead '
                                          "rises in it; the profile's error, not the flat "
                                          "road's, is left); a pair without a profile keeps "
                                          'road_share', 0.0, 0.95)
    decisive_ratio: float = setting(1.0, 'moving camera: a vector is radial evidence '
                                         '(towards the FOE, slower than the road, standing in '
                                         "the path or the lane) only when its match's "
                                         'second-best candidate is at least this many times '
                                         'its own L1 distance further (a repeated texture, '
                                         'such as guard-rail posts, matches its neighbour '
                                         'about as well); 0 = every match', 0.0, 10.0)
    max_aspect: float = setting(3.0, 'moving camera: a box longer than this many times its '
                                     'width (or wider than this many times its height) is '
                                     'thin', 1.0, 100.0)
    expansion_k: float = setting(5.0, 'moving camera: a candidate is also a vehicle (its box '
                                      'grown to it) when the vectors standing on it expand '
                                      'this many standard errors slower than a static object '
                                      'there would. The vectors in a tracked box ahead, this '
                                      'many standard errors faster, must allow contact within '
                                      '1 / min_scale_rate for slowing_ahead and within '
                                      'ttc_error_s for an ERROR; this many slower, reaching '
                                      'contact within 1 / min_scale_rate and spanning half '
                                      'the box, they make it slowing_ahead however the box '
                                      'grows. 0 = off: the boxes alone decide', 0.0, 100.0)
    expansion_vectors: int = setting(8, 'moving camera: fewest vectors of one rigid expansion '
                                        'the expansion test (and the check of a tracked box '
                                        'ahead) needs', 3, 1000)
    expansion_road_rate: float = setting(0.02, 'moving camera: least expansion per frame of '
                                               "the road at a candidate's foot for the "
                                               'expansion test (1 / its time to contact in '
                                               'frames; below it the fitted plane is not the '
                                               'road, or the foot too far)', 0.0, 1.0)
    expansion_tolerance: float = setting(0.5, 'moving camera: farthest a vector may be from a '
                                              'rigid expansion and belong to it, px', 0.05, 10.0)
    receding_vectors: int = setting(8, 'moving camera: fewest receding vectors (moving towards '
                                       "the focus of expansion beyond the camera's rotation, "
                                       'within parallax_angle of straight at it, as nothing '
                                       'static does) that make a vehicle box on their own '
                                       '(0 = off)', 0, 1000)
    receding_group: float = setting(0.05, 'moving camera: receding vectors closer than this '
                                          'fraction of the image width are one vehicle', 0.0,
                                    0.5)
    lane_ttc_s: float = setting(4.0, 'moving camera: pool the vectors of the ego lane and box '
                                     'what stands in it when it would be reached within this '
                                     'time, s (a lead car near the focus of expansion moves '
                                     'too little per vector; 0 = off)', 0.0, 60.0)
    lane_pool_s: float = setting(0.2, 'moving camera: the ego lane is pooled over the pairs '
                                      'of the last this many seconds (0 = the pair alone)',
                                 0.0, 5.0)
    lane_corners: int = setting(250, 'moving camera: most corners of the ego lane tracked '
                                     'from the first frame of the lane pool to the current '
                                     'one and pooled with its pairs, what stands in the lane '
                                     'then boxed by their evidence (one match over the span '
                                     'moves a far lead car by all of it: earlier '
                                     'forward-collision warnings; 0 = off)', 0, 1000)
    lane_track_s: float = setting(0.32, "moving camera: the span the lane's corners are "
                                        "tracked across, s, at least the lane pool's and at "
                                        'most the frames a moving camera keeps (20 pairs): a '
                                        'track reads a lead car closing at a constant speed '
                                        "exactly across it, where the pool's pairs each read "
                                        'it at their own time (0.32: 8 pairs at 25 fps)',
                                  0.0, 5.0)
    background_frames: int = setting(500, 'still camera: frames the background model averages '
                                          'over (0 = off: frame differencing only)', 0, 100000)
    background_warmup: int = setting(50, 'still camera: frames the background model learns '
                                         'from before its silhouettes replace frame '
                                         'differencing', 1, 100000)
    background_ghost_s: float = setting(0.1, 'still camera: a silhouette no frame difference '
                                             'confirms (a ghost of a car that was there when '
                                             'the model started or has left, a car that '
                                             'stopped) is learnt into the background with '
                                             'this time constant, s (0 = at the rate of '
                                             'background_frames)', 0.0, 60.0)
    shadow_darkest: float = setting(0.7, 'still camera with colour frames: a silhouette '
                                         "pixel whose colour is the background's dimmed to "
                                         'no less than this share of its brightness (to '
                                         'within background_k of its noise) is a shadow, not '
                                         'part of the vehicle (1 = no shadow test)', 0.0, 1.0)
    background_k: float = setting(4.0, 'still camera: a pixel departing from the background '
                                       'mean by more than this many of its standard deviations '
                                       'is foreground', 1.0, 50.0)

    def validate(self):
        check(self)
        if self.blur_size % 2 == 0:
            raise ValueError(f'blur_size must be odd, got {self.blur_size}')
        return self

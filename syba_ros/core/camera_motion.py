"""
The camera's own motion between two frames, estimated from the whole motion field.

One ``CameraMotion`` per pair, fitted as the instantaneous motion of a pinhole camera.
See docs/ego_motion.md, "The camera-motion model (one `CameraMotion` per pair)".
"""
from dataclasses import dataclass, replace
import math
from typing import Optional

import numpy as np

from .cells import cell_index, cell_lengths
from .config import check, setting
from .images import resize_matrix, shrink_factors
from .motion_field import chain_links, MotionField

OK, TOO_FEW_VECTORS = 'ok', 'too_few_vectors'
FOE_LIMIT = 10.0  # the FOE is kept within this many focal lengths of the principal point
FOE_PRIOR_WEIGHT = 1e-3  # the FOE's pull towards its prior, as a share of the field's own
RADIAL_MIN = 0.05  # radial components count from this share of the image's larger side
REFINE_ROUNDS = 4
OVERLAY_FOE_DISTANCE = 0.25  # a cell this share of the larger side from the FOE can be overlay
OVERLAY_TOLERANCE_S = 1e-9  # s: evidence summed from pair spans in floating point
EXPANSION_SIGMAS = 3.0  # a point's expansion is measured when its radial motion is this many sigma
CONTRADICTION_SIGMAS = 3.0  # a rotation that moves a still cell this far contradicts it
PRIOR_SIGN_Z = 3.0  # a prior this significant carries its direction of travel over
SIGN_MARGIN = 1.5  # ... unless the other direction's cost is less than 1 / this of its own
EXPANSION_Z = 5.0  # an expansion this significant may be an assumed focal length's error
FOCAL_MISPLACEMENT = 3.0  # of the focal flow, the most a focal length in range misplaces
FOCAL_FACTORS = np.geomspace(0.5, 2.0, 6)  # focal lengths a pure rotation is tried at, over
# the assumed one (at 80 deg: fields of view of about 120 to 45 deg), then refined
FOCAL_ROUNDS = 10  # golden-section steps of that refinement (to about 0.5 % of the focal)
FOCAL_VECTORS = 256  # most vectors the focal length is searched with
GRID_MISPLACEMENT = 0.35  # of the focal flow, the most half a step of FOCAL_FACTORS misplaces


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's focal lengths and principal point, px."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self):
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError(f'intrinsics must be finite numbers, got {values}')
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f'focal lengths must be positive, got fx={self.fx}, fy={self.fy}')

    @classmethod
    def from_matrix(cls, matrix):
        """Return the intrinsics of a 3x3 camera matrix K (or its 9 row-major values)."""
        k = np.asarray(matrix, np.float64).reshape(3, 3)
        if not np.isfinite(k).all():
            raise ValueError(f'camera matrix values must be finite numbers, got '
                             f'{k.ravel().tolist()}')
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]))

    @classmethod
    def assumed(cls, image_size, hfov_deg: float):
        """Return a camera with the given horizontal field of view, its principal point centred."""
        width, height = image_size
        focal = 0.5 * width / math.tan(math.radians(0.5 * hfov_deg))
        return cls(focal, focal, 0.5 * (width - 1), 0.5 * (height - 1))

    @property
    def matrix(self) -> np.ndarray:
        """Return the 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def focal_scaled(self, factor: float) -> 'Intrinsics':
        """Return these intrinsics with both focal lengths times ``factor``."""
        return replace(self, fx=self.fx * factor, fy=self.fy * factor)

    def resized(self, factors) -> 'Intrinsics':
        """Return these intrinsics for the frames resized by ``factors`` (sx, sy)."""
        return Intrinsics.from_matrix(resize_matrix(factors) @ self.matrix)

    def for_frames(self, calibrated_size, image_size) -> Optional['Intrinsics']:
        """
        Return these intrinsics (of frames of ``calibrated_size``) for frames of ``image_size``.

        The same for the same size, scaled for those frames shrunk (``images.shrink_factors``:
        a field of the estimator's ``max_pixels``), None for any other size.
        """
        width, height = calibrated_size
        factors = shrink_factors((height, width), image_size)
        if factors is None:
            return None
        return self if factors == (1.0, 1.0) else self.resized(factors)

    def normalised(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, np.float64)
        return np.stack([(points[:, 0] - self.cx) / self.fx, (points[:, 1] - self.cy) / self.fy],
                        axis=1)

    def pixels(self, normalised) -> np.ndarray:
        normalised = np.asarray(normalised, np.float64)
        return np.stack([normalised[..., 0] * self.fx + self.cx,
                         normalised[..., 1] * self.fy + self.cy], axis=-1)


@dataclass(frozen=True)
class CameraMotionConfig:
    evidence_rows: int = setting(6, 'camera model: rows of the grid whose cells are the units '
                                    'of independent evidence', 1, 64)
    evidence_cols: int = setting(8, 'camera model: columns of that grid', 1, 64)
    cell_vectors: float = setting(4.0, 'camera model: vectors of one grid cell that weigh in '
                                       'full; a cell with more shares that weight, so a '
                                       'textured car or a text overlay cannot outvote the '
                                       'scene', 1.0, 10000.0)
    min_noise_px: float = setting(0.1, 'camera model: least noise of a vector, px (matches on '
                                       'static overlays are more precise than on the moving '
                                       'scene)', 0.001, 10.0)
    inlier_sigmas: float = setting(2.5, 'camera model: a vector further than this many noise '
                                        'levels from the model is not static scene', 1.0, 10.0)
    assumed_hfov_deg: float = setting(80.0, 'camera model: horizontal field of view assumed '
                                            'without intrinsics, deg', 10.0, 170.0)
    min_inliers: int = setting(10, 'camera model: fewest vectors, and fewest inliers, to fit',
                               5, 100000)
    frozen_share: float = setting(0.03, 'camera model: a field in which fewer than this share '
                                        'of the vectors move beyond the noise is frozen (a '
                                        'repeated frame, or nothing moves at all)', 0.0, 1.0)
    overlay_s: float = setting(1.2, 'camera model: time of moving pairs of evidence before a '
                                    'grid cell whose vectors keep still while the camera '
                                    'moves is taken as part of the car (bonnet, mount, '
                                    'burnt-in text) and ignored, and the time constant its '
                                    'evidence decays with, s (1.2: 30 pairs at 25 fps; 0 = '
                                    'off)', 0.0, 600.0)
    overlay_share: float = setting(0.9, 'camera model: share of that time in which the cell '
                                        'kept still', 0.5, 1.0)
    misplaced_quantile: float = setting(0.75, 'camera model: how much of the rotational flow '
                                              'that depends on the focal length a pair misplaces '
                                              '(an assumed focal length, a distorting lens) is '
                                              "this quantile of its vectors' errors over that "
                                              'flow: robust to one less this share of them '
                                              'moving (0 = not read)', 0.0, 1.0)

    def validate(self):
        return check(self)


@dataclass(frozen=True)
class CameraMotion:
    """
    One pair's camera motion; rates are per pair of frames.

    The camera's rotation (pitch, yaw, roll), the focus of expansion (FOE) and expansion rate of
    its translation, which vectors belong to the static scene (inliers), and the field's own
    noise level. The model is the instantaneous motion of a pinhole camera (Longuet-Higgins and
    Prazdny): a static point at normalised image position x moves by B(x) w + s (x - e), a
    rotational flow that depends only on the rotation w, plus a translational flow radial about
    the FOE e whose rate s = Vz / Z is the point's own (its inverse time to contact, in frames).
    Every vector thus constrains only the direction of its derotated motion: it must lie along
    the line through e. Without intrinsics the focal length is taken from ``assumed_hfov_deg``
    and the principal point is the image centre; rates then stay in px per frame. A turn that
    a rotation alone explains at another focal length is fitted at that one (``_estimate``):
    ``intrinsics`` are then the pair's own and ``nominal`` the assumed ones, so only
    ``yaw_px`` and ``pitch_px``, not ``rotation`` in rad, compare with other pairs.
    """

    status: str  # OK or TOO_FEW_VECTORS
    image_size: tuple  # (width, height) of the frames, px
    intrinsics: Intrinsics
    calibrated: bool  # intrinsics given, not assumed
    rotation: np.ndarray  # (3,) rad per pair about x, y, z: pitch (+ up), yaw (+ right), roll
    foe: Optional[tuple]  # (x, y) px, None when the translation is not determined
    expansion_rate: float  # median static point's expansion, 1/pair (> 0: approaching)
    noise_px: float  # robust sigma of the inliers' residual, at least min_noise_px
    inliers: np.ndarray  # (N,) bool over the field's vectors
    usable: np.ndarray  # (N,) bool: finite and not in a cell ignored as overlay
    radial_px: np.ndarray  # (N,) derotated motion away from the FOE, px
    epipolar_px: np.ndarray  # (N,) derotated motion across the line through the FOE, px
    point_expansion: np.ndarray  # (N,) each inlier's expansion, 1/pair; nan where not measured
    cells: int  # grid cells holding inliers (the units of evidence)
    z_expansion: float  # median radial component of the inliers in standard errors
    z_yaw: float  # yaw flow at the principal point in standard errors
    z_pitch: float
    translational_px: float  # median |radial| of the inliers: the translation's image motion
    frozen: bool  # (nearly) nothing in the field moves beyond the noise
    rotation_contradicted: bool  # the rotation moves cells the field shows standing still
    cell_occupied: np.ndarray  # (cells,) bool: the grid cells holding vectors
    cell_still: np.ndarray  # (cells,) bool: ... whose median vector stays within the noise
    overlay_cells: int = 0  # cells ignored as part of the car
    fitted_foe: Optional[tuple] = None  # (x, y) px the residuals are about, known or not
    misplaced_share: float = 0.0  # of the focal flow, that the model misplaces (see focal_flow_px)
    nominal: Optional[Intrinsics] = None  # the given or assumed intrinsics (None: intrinsics)

    @property
    def nominal_intrinsics(self) -> Intrinsics:
        """Return the intrinsics given, or assumed from ``assumed_hfov_deg``, not a turn's own."""
        return self.nominal or self.intrinsics

    @property
    def ok(self) -> bool:
        return self.status == OK

    @property
    def yaw_px(self) -> float:
        """Yaw as image motion of the principal point, px per pair (> 0: turning right)."""
        return float(self.rotation[1] * self.intrinsics.fx)

    @property
    def pitch_px(self) -> float:
        """Pitch as image motion of the principal point, px per pair (> 0: nose up)."""
        return float(self.rotation[0] * self.intrinsics.fy)

    def foe_inside(self, margin: float) -> bool:
        """Whether the FOE lies within the image grown by margin of its size on each side."""
        if self.foe is None:
            return False
        width, height = self.image_size
        x, y = self.foe
        return (-margin * width <= x <= width - 1 + margin * width
                and -margin * height <= y <= height - 1 + margin * height)

    def rotational_flow(self, points) -> np.ndarray:
        """(N, 2) px: how the rotation alone moves points (px, previous frame)."""
        x = self.intrinsics.normalised(np.asarray(points, np.float64).reshape(-1, 2))
        flow = _rotation_basis(x) @ self.rotation
        return flow * np.array([self.intrinsics.fx, self.intrinsics.fy])

    def focal_flow_px(self, points) -> np.ndarray:
        """
        (N,) px: the part of the rotational flow at points that scales with 1 / focal length.

        The quadratic terms of yaw and pitch; the flow at the principal point and the roll's do
        not depend on the focal length. The fit holds the flow at the principal point, so a
        model whose focal length is off by a small share e misplaces the flow by about 2 e times
        this (``misplaced_share`` reads what a pair shows). Without intrinsics the focal length
        is a guess; a lens's distortion grows towards the edges alike.
        """
        x = self.intrinsics.normalised(np.asarray(points, np.float64).reshape(-1, 2))
        return _focal_flow(x, self.rotation, self.intrinsics)

    def derotated(self, field: MotionField) -> np.ndarray:
        """(N, 2) px: each vector's motion without the rotation (the translation's part)."""
        midpoints = 0.5 * (field.prev_points + field.cur_points)
        return field.displacement - self.rotational_flow(midpoints)

    def residuals_px(self, prev_points, cur_points) -> tuple:
        """
        Return ((N,) epipolar, (N,) radial) px of any vectors against this model.

        As ``epipolar_px`` and ``radial_px`` are for the field's own vectors: a candidate
        match can be judged like them. NaN without a fitted model.
        """
        prev_points = np.asarray(prev_points, np.float64).reshape(-1, 2)
        cur_points = np.asarray(cur_points, np.float64).reshape(-1, 2)
        if self.fitted_foe is None:
            return (np.full(len(prev_points), np.nan),) * 2
        scale = np.array([self.intrinsics.fx, self.intrinsics.fy])
        x = self.intrinsics.normalised(0.5 * (prev_points + cur_points))
        foe = self.intrinsics.normalised(np.array([self.fitted_foe]))[0]
        epipolar, radial, _, _ = _residuals(x, _rotation_basis(x), (cur_points - prev_points)
                                            / scale, self.rotation, foe)
        focal = min(self.intrinsics.fx, self.intrinsics.fy)
        return epipolar * focal, radial * focal


def _focal_flow(x: np.ndarray, rotation: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(N,) px: ``CameraMotion.focal_flow_px`` at normalised points x."""
    u, v = x[:, 0], x[:, 1]
    pitch, yaw = rotation[0], rotation[1]
    return np.hypot((u * v * pitch - u * u * yaw) * intrinsics.fx,
                    (v * v * pitch - u * v * yaw) * intrinsics.fy)


def _misplaced_share(problem, errors_px: np.ndarray, rotation, noise_px: float) -> float:
    """
    Return the share of its focal flow the model misplaces in a pair (``misplaced_quantile``).

    The quantile of the usable vectors' errors (less the noise) over their focal flow, among
    those whose focal flow is beyond ``inlier_sigmas`` noise levels, at most 1 (a focal length
    off by half); 0 unless those are most of the usable vectors and at least ``min_inliers``:
    a turn slight enough to move only the image's edges that far says nothing, and there the
    vehicles alongside would be read as the model's error. Under translation each static
    point's depth is free and takes up most of a wrong focal length's misplacement; turning on
    the spot nothing does.
    """
    quantile = problem.config.misplaced_quantile
    flow = _focal_flow(problem.x, rotation, problem.intrinsics)
    measured = problem.usable & (flow > problem.config.inlier_sigmas * noise_px)
    count = int(measured.sum())
    if quantile <= 0 or count < max(problem.config.min_inliers, 0.5 * problem.usable.sum()):
        return 0.0
    excess = np.sqrt(np.maximum(errors_px[measured] ** 2 - noise_px ** 2, 0.0))
    return min(float(np.quantile(excess / flow[measured], quantile)), 1.0)


def _rotation_basis(x: np.ndarray) -> np.ndarray:
    """(N, 2, 3) the rotational flow per unit rotation about x, y, z at normalised points."""
    u, v = x[:, 0], x[:, 1]
    basis = np.empty((len(x), 2, 3))
    basis[:, 0, 0], basis[:, 0, 1], basis[:, 0, 2] = u * v, -(1.0 + u * u), v
    basis[:, 1, 0], basis[:, 1, 1], basis[:, 1, 2] = 1.0 + v * v, -u * v, -u
    return basis


def _weighted_rotation(basis: np.ndarray, d: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Return (3,) the weighted least-squares rotation whose flow (``basis`` @ w) is ``d``."""
    weighted = basis * weights[:, None, None]
    normal = np.einsum('nij,nik->jk', weighted, basis)
    return np.linalg.solve(normal + 1e-12 * (np.trace(normal) + 1e-12) * np.eye(3),
                           np.einsum('nij,ni->j', weighted, d))


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _residuals(x, basis, d, rotation, foe):
    """
    (epipolar, radial, distance from the FOE, derotated motion) per vector, normalised.

    At normalised points x with rotation basis and motion d; rotation (H, 3) and foe (H, 2)
    give (H, N) arrays.
    """
    rotation = np.asarray(rotation)
    flow = (basis @ rotation if rotation.ndim == 1
            else np.einsum('nij,hj->hni', basis, rotation))
    derotated = d - flow
    offset = x - np.asarray(foe)[..., None, :]
    distance = np.maximum(np.hypot(offset[..., 0], offset[..., 1]), 1e-12)
    unit = offset / distance[..., None]
    return _cross(derotated, unit), np.sum(derotated * unit, -1), distance, derotated


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """
    Weighted median along the last axis (0 where the weights are all zero).

    Weights broadcast against values.
    """
    if values.ndim == 1:
        order = np.argsort(values)
        cumulative = np.cumsum(weights[order])
        if cumulative[-1] <= 0:
            return 0.0
        return float(values[order[np.searchsorted(cumulative, 0.5 * cumulative[-1])]])
    weights = np.broadcast_to(weights, values.shape)
    order = np.argsort(values, axis=-1)
    cumulative = np.cumsum(np.take_along_axis(weights, order, -1), axis=-1)
    total = cumulative[..., -1:]
    index = np.argmax(cumulative >= 0.5 * total, axis=-1)[..., None]
    median = np.take_along_axis(np.take_along_axis(values, order, -1), index, -1)[..., 0]
    return np.where(total[..., 0] > 0, median, 0.0)


class _Problem:
    """One field in the model's normalised coordinates, with its cells and weights."""

    def __init__(self, field: MotionField, intrinsics: Intrinsics, config: CameraMotionConfig,
                 ignored_cells: np.ndarray):
        self.intrinsics, self.config = intrinsics, config
        midpoints = 0.5 * (field.prev_points.astype(np.float64)
                           + field.cur_points.astype(np.float64))
        self.x = intrinsics.normalised(midpoints)
        self.d = field.displacement.astype(np.float64) / np.array([intrinsics.fx, intrinsics.fy])
        self.basis = _rotation_basis(self.x)
        self.basis_columns = np.ascontiguousarray(np.transpose(self.basis, (0, 2, 1)))
        self.cell = cell_index(midpoints, field.image_size, config.evidence_rows,
                               config.evidence_cols)
        self.n_cells = config.evidence_rows * config.evidence_cols
        self.usable = ~ignored_cells[self.cell] if ignored_cells is not None else (
            np.ones(len(field), bool))
        self.balance = self.cell_weights(self.usable)
        self.scale = min(intrinsics.fx, intrinsics.fy)  # px per normalised unit
        rows, cols = np.divmod(np.arange(self.n_cells), config.evidence_cols)
        width, height = field.image_size
        self.cell_centres = intrinsics.normalised(np.stack(
            [(cols + 0.5) * width / config.evidence_cols,
             (rows + 0.5) * height / config.evidence_rows], axis=1))
        self.overlay_cells = int(ignored_cells.sum()) if ignored_cells is not None else 0
        self.usable_cells = (np.ones(self.n_cells, bool) if ignored_cells is None
                             else ~ignored_cells)
        self.floor = config.min_noise_px / self.scale
        self.radial_min = RADIAL_MIN * max(field.image_size) / self.scale

    def cutoff(self, sigma: float) -> float:
        """Return the error beyond which a vector is no inlier: ``inlier_sigmas`` noise levels."""
        return self.config.inlier_sigmas * sigma

    def cell_weights(self, mask: np.ndarray) -> np.ndarray:
        """Weights of the masked vectors: a cell's sum at most ``cell_vectors``."""
        counts = np.bincount(self.cell[mask], minlength=self.n_cells)
        weights = np.zeros(len(mask))
        weights[mask] = np.minimum(1.0, self.config.cell_vectors / counts[self.cell[mask]])
        return weights

    def residuals(self, rotation, foe):
        """
        (epipolar, radial, distance from the FOE, derotated motion) per vector.

        Rotation (H, 3) and foe (H, 2) give (H, N) arrays.
        """
        return _residuals(self.x, self.basis, self.d, rotation, foe)

    @staticmethod
    def errors_of(epipolar, radial, weights, sign=None):
        """
        Per-vector error of a hypothesis from its residuals.

        The epipolar residual, or the motion towards the FOE when the scene moves away from it (and
        the other way round): a static scene moves all one way, as all its points lie in front of
        the camera. The way is ``sign`` (+1: away), or by default the weighted median's.
        """
        if sign is None:
            sign = np.where(_weighted_median(radial, weights) >= 0, 1.0, -1.0)[..., None]
        return np.maximum(np.abs(epipolar), np.maximum(-sign * radial, 0.0))

    def rotation_only(self):
        """Return the least-squares rotation of the balanced field, as if nothing translated."""
        return _weighted_rotation(self.basis, self.d, self.balance)

    def refine(self, rotation, foe, prior_foe, sigma, sign):
        """
        Alternate the rotation (lines through the FOE fixed) and the FOE (rotation fixed).

        Each is a weighted least-squares step over the current inliers.
        """
        epipolar, radial, distance, _ = self.residuals(rotation, foe)
        previous = None
        for _ in range(REFINE_ROUNDS):
            inliers = self.usable & (self.errors_of(epipolar, radial, self.balance, sign)
                                     < self.cutoff(sigma))
            if inliers.sum() < self.config.min_inliers or (
                    previous is not None and np.array_equal(inliers, previous)):
                break
            previous = inliers
            weights = self.cell_weights(inliers)
            unit = (self.x - foe) / distance[:, None]
            # epipolar = d x u - (B w) x u: linear in w
            columns = _cross(self.basis_columns, unit[:, None, :])
            weighted = columns * weights[:, None]
            normal = weighted.T @ columns
            rotation = np.linalg.solve(normal + 1e-12 * (np.trace(normal) + 1e-12) * np.eye(3),
                                       weighted.T @ _cross(self.d, unit))
            # g x (x - e) = 0 for the derotated g: linear in e, divided by |x - e|
            derotated = self.d - self.basis @ rotation
            rows = np.stack([-derotated[:, 1], derotated[:, 0]], axis=1)
            weighted = rows * (weights / distance ** 2)[:, None]
            normal = weighted.T @ rows
            ridge = FOE_PRIOR_WEIGHT * np.trace(normal) + 1e-18
            foe = np.clip(np.linalg.solve(normal + ridge * np.eye(2),
                                          weighted.T @ _cross(derotated, self.x)
                                          + ridge * prior_foe), -FOE_LIMIT, FOE_LIMIT)
            epipolar, radial, distance, _ = self.residuals(rotation, foe)
            sigma = max(1.4826 * float(_weighted_median(np.abs(epipolar), weights)), self.floor)
        return rotation, foe, sigma


def _no_motion(field, intrinsics, calibrated, config, overlay_cells):
    n = len(field)
    zeros = np.zeros(n)
    lengths = cell_lengths(field, config.evidence_rows, config.evidence_cols)
    occupied = ~np.isnan(lengths)
    still = occupied & (np.nan_to_num(lengths) <= config.inlier_sigmas * config.min_noise_px)
    return CameraMotion(TOO_FEW_VECTORS, field.image_size, intrinsics, calibrated, np.zeros(3),
                        None, 0.0, config.min_noise_px, np.zeros(n, bool), np.ones(n, bool),
                        zeros, zeros,
                        np.full(n, np.nan), 0, 0.0, 0.0, 0.0, 0.0, False, False, occupied, still,
                        overlay_cells)


def estimate_camera_motion(field: MotionField, config: CameraMotionConfig = None,
                           intrinsics: Intrinsics = None, prior: CameraMotion = None,
                           ignored_cells: np.ndarray = None) -> CameraMotion:
    """
    Return the camera motion of one pair (see ``CameraMotion`` and docs/ego_motion.md).

    ``prior``: the previous pair's motion, a starting hypothesis and the FOE's weak prior.
    ``ignored_cells``: (evidence_rows * evidence_cols,) bool, cells whose vectors ride with the
    camera. The per-vector arrays of the result follow the field's vectors; a vector that is
    not finite is no inlier and has nan residuals.
    """
    finite = (np.isfinite(field.prev_points).all(axis=1)
              & np.isfinite(field.cur_points).all(axis=1)
              & np.isfinite(field.displacement).all(axis=1))
    if finite.all():
        return _estimate(field, config, intrinsics, prior, ignored_cells)
    motion = _estimate(field.select(finite), config, intrinsics, prior, ignored_cells)

    def spread(values, fill):
        full = np.full(len(field), fill, values.dtype)
        full[finite] = values
        return full

    return replace(motion, inliers=spread(motion.inliers, False),
                   usable=spread(motion.usable, False),
                   radial_px=spread(motion.radial_px, np.nan),
                   epipolar_px=spread(motion.epipolar_px, np.nan),
                   point_expansion=spread(motion.point_expansion, np.nan))


def _estimate(field, config, intrinsics, prior, ignored_cells) -> CameraMotion:
    """
    Fit one pair; without intrinsics, refit at the focal length a pure rotation shows.

    An assumed focal length misplaces a turn's rotational flow, and the model's free depths take
    the misplacement up as an expansion: turning on the spot reads as driving. When the
    expansion is significant (``EXPANSION_Z``) but the translation's image motion is within what
    a focal length in range could misplace (``FOCAL_MISPLACEMENT`` of the median focal flow),
    and a rotation alone explains the field to within
    ``inlier_sigmas`` of its noise at some focal length (``_rotation_focal``), the camera did
    not translate measurably: the pair is fitted again with that focal length, and its
    translation is none.
    """
    config = (config or CameraMotionConfig()).validate()
    width, height = field.image_size
    if width <= 0 or height <= 0:
        raise ValueError('motion field has no image size: the camera model needs it')
    calibrated = intrinsics is not None
    intrinsics = intrinsics or Intrinsics.assumed(field.image_size, config.assumed_hfov_deg)
    problem = _Problem(field, intrinsics, config, ignored_cells)
    motion = _fit(field, problem, calibrated, prior)
    if calibrated or not motion.ok or abs(motion.z_expansion) < EXPANSION_Z:
        return motion
    focal_flow = _weighted_median(_focal_flow(problem.x, motion.rotation, intrinsics),
                                  problem.balance)
    if motion.translational_px > FOCAL_MISPLACEMENT * focal_flow:
        return motion  # more translation than any focal length in range could misplace
    explained_px = config.inlier_sigmas * motion.noise_px
    factor, residual_px = _rotation_focal(problem, explained_px, focal_flow)
    if residual_px > explained_px:
        return motion  # a translation no rotation explains, whatever the focal length
    refit = _fit(field, _Problem(field, intrinsics.focal_scaled(factor), config, ignored_cells),
                 False, prior)
    if not refit.ok:
        return motion
    # the field holds no translation beyond what the rotation explains (its residuals about
    # the fitted FOE are within the noise there)
    return replace(refit, foe=None, expansion_rate=0.0, z_expansion=0.0, translational_px=0.0,
                   point_expansion=np.full(len(field), np.nan), nominal=intrinsics)


def _rotation_focal(problem, scale_px: float, focal_flow_px: float) -> tuple:
    """
    Return (focal factor, px) of the rotation alone that best explains the field.

    For focal lengths ``factor`` times the problem's, the least-squares rotation of the
    balanced field with no translation, scored by a robust (Cauchy) cost of the vectors' whole
    residuals whose scale is ``scale_px`` or what half a grid step misplaces, whichever is
    larger: ``FOCAL_FACTORS``, then golden-section steps about the best.
    The px are the weighted median residual at the factor found. Up to ``FOCAL_VECTORS`` of
    the usable vectors, evenly spread over the field's order, take part. When the best of the
    grid leaves more than ``scale_px`` plus the focal flow (``focal_flow_px``, its median) a
    focal length between two of the grid's misplaces (``GRID_MISPLACEMENT``), no refinement
    can explain the field, and the grid's best is returned.
    """
    used = np.flatnonzero(problem.balance > 0)
    if not len(used):
        return 1.0, math.inf
    used = used[np.linspace(0, len(used) - 1, min(len(used), FOCAL_VECTORS)).astype(int)]
    weights, focal = problem.balance[used], problem.scale
    x0, d0 = problem.x[used], problem.d[used]

    def residuals(factor):
        x, d = x0 / factor, d0 / factor
        basis = _rotation_basis(x)
        rotation = _weighted_rotation(basis, d, weights)
        return np.linalg.norm(d - basis @ rotation, axis=1) * factor * focal

    spread_px = max(scale_px, GRID_MISPLACEMENT * focal_flow_px)  # smooth over the grid's steps

    def robust_cost(residual_px):
        return float(np.sum(weights * np.log1p((residual_px / spread_px) ** 2)))

    def cost(factor):
        return robust_cost(residuals(factor))

    grid = [residuals(f) for f in FOCAL_FACTORS]
    best = int(np.argmin([robust_cost(r) for r in grid]))
    nearest_px = float(_weighted_median(grid[best], weights))
    if nearest_px > scale_px + GRID_MISPLACEMENT * focal_flow_px:
        return float(FOCAL_FACTORS[best]), nearest_px  # beyond what a finer focal could remove
    low = math.log(FOCAL_FACTORS[max(best - 1, 0)])
    high = math.log(FOCAL_FACTORS[min(best + 1, len(FOCAL_FACTORS) - 1)])
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = high - ratio * (high - low), low + ratio * (high - low)
    cost_a, cost_b = cost(math.exp(a)), cost(math.exp(b))
    for _ in range(FOCAL_ROUNDS):
        if cost_a < cost_b:
            high, b, cost_b = b, a, cost_a
            a = high - ratio * (high - low)
            cost_a = cost(math.exp(a))
        else:
            low, a, cost_a = a, b, cost_b
            b = low + ratio * (high - low)
            cost_b = cost(math.exp(b))
    factor = math.exp(0.5 * (low + high))
    refined_px = float(_weighted_median(residuals(factor), weights))
    if refined_px > nearest_px:  # the robust cost's minimum is not the median's
        return float(FOCAL_FACTORS[best]), nearest_px
    return factor, refined_px


def _fit(field, problem, calibrated, prior) -> CameraMotion:
    """Fit one pair's camera motion at the problem's intrinsics (``estimate_camera_motion``)."""
    config, intrinsics = problem.config, problem.intrinsics
    overlay_cells = problem.overlay_cells
    if problem.usable.sum() < config.min_inliers:
        return _no_motion(field, intrinsics, calibrated, config, overlay_cells)
    centre = np.zeros(2)
    prior_foe = centre
    rotations, foes = [np.zeros(3), problem.rotation_only()], [centre, centre]
    if prior is not None and prior.ok:
        prior_foe = (intrinsics.normalised(np.array([prior.foe]))[0] if prior.foe is not None
                     else centre)
        rotations.append(prior.rotation)
        foes.append(prior_foe)
    rotations, foes = np.array(rotations), np.array(foes)
    epipolar, radial, _, _ = problem.residuals(rotations, foes)
    errors = problem.errors_of(epipolar, radial, problem.balance)
    medians = _weighted_median(errors, problem.balance)
    sigma = max(1.4826 * float(medians.min()), problem.floor)
    cutoff = problem.cutoff(sigma)
    costs = np.sum(problem.balance * np.minimum(errors, cutoff) ** 2, axis=1)
    if prior is not None and prior.ok and abs(prior.z_expansion) >= PRIOR_SIGN_Z:
        # The direction of travel carries over unless the other explains the field far
        # better, and as long as the field still expands significantly that way: on a
        # field of noise, a sign kept would select its own evidence.
        prior_sign = 1.0 if prior.z_expansion > 0 else -1.0
        kept = np.sum(problem.balance * np.minimum(
            problem.errors_of(epipolar, radial, problem.balance, prior_sign), cutoff) ** 2,
            axis=1)
        if kept.min() <= SIGN_MARGIN * costs.min():
            best = int(np.argmin(kept))
            motion = _summary(field, problem, intrinsics, calibrated, *problem.refine(
                rotations[best], foes[best], prior_foe, sigma, prior_sign), overlay_cells,
                prior_sign)
            if motion.ok and motion.z_expansion * prior_sign >= PRIOR_SIGN_Z:
                return motion
    best = int(np.argmin(costs))
    rotation, foe, sigma = problem.refine(rotations[best], foes[best], prior_foe, sigma, None)
    return _summary(field, problem, intrinsics, calibrated, rotation, foe, sigma, overlay_cells,
                    None)


def _summary(field, problem, intrinsics, calibrated, rotation, foe, sigma, overlay_cells, sign):
    config = problem.config
    epipolar, radial, distance, _ = problem.residuals(rotation, foe)
    errors = problem.errors_of(epipolar, radial, problem.balance, sign)
    inliers = problem.usable & (errors < problem.cutoff(sigma))
    if inliers.sum() < config.min_inliers:
        return _no_motion(field, intrinsics, calibrated, config, overlay_cells)
    weights = problem.cell_weights(inliers)
    counted = weights * (distance >= problem.radial_min)
    cells = int(np.count_nonzero(np.bincount(problem.cell[inliers], minlength=problem.n_cells)))
    standard_error = sigma / math.sqrt(cells)  # per component, normalised units
    median_radial = float(_weighted_median(radial, counted))
    expansion = float(_weighted_median(radial / distance, counted))
    z_expansion = median_radial / (1.2533 * standard_error) if counted.any() else 0.0
    flow_at_centre = _rotation_basis(np.zeros((1, 2)))[0] @ rotation  # (-yaw, pitch)
    noise_px = sigma * problem.scale
    length = np.hypot(*field.displacement.T)  # frozen against the least noise: nothing moves
    frozen = bool(np.mean(length > config.inlier_sigmas * config.min_noise_px)
                  < config.frozen_share)
    foe_known = abs(z_expansion) > 1.0 and bool(np.all(np.abs(foe) < FOE_LIMIT))
    measured = (inliers & (distance >= problem.radial_min)
                & (np.abs(radial) >= EXPANSION_SIGMAS * sigma))
    point_expansion = np.where(measured, radial / distance, np.nan)
    lengths = cell_lengths(field, config.evidence_rows, config.evidence_cols, problem.cell)
    occupied = ~np.isnan(lengths)
    return CameraMotion(
        OK, field.image_size, intrinsics, calibrated, rotation,
        tuple(intrinsics.pixels(foe)) if foe_known else None, expansion, noise_px, inliers,
        problem.usable, radial * problem.scale, epipolar * problem.scale, point_expansion, cells,
        z_expansion, float(-flow_at_centre[0] / standard_error),
        float(flow_at_centre[1] / standard_error), float(_weighted_median(
            np.abs(radial), weights)) * problem.scale, frozen,
        _rotation_contradicted(problem, rotation, lengths, noise_px), occupied,
        occupied & (np.nan_to_num(lengths) <= config.inlier_sigmas * noise_px), overlay_cells,
        tuple(intrinsics.pixels(foe)),
        _misplaced_share(problem, errors * problem.scale, rotation, noise_px))


def _rotation_contradicted(problem, rotation, lengths, noise_px) -> bool:
    """
    Return whether the field's still cells contradict the rotation.

    True when at least a quarter of the occupied cells (not ignored) keep their median vector
    within the noise where the rotation would move them (at their centres) by several noise
    levels: then the rotation is an object's, not the camera's.
    """
    occupied = ~np.isnan(lengths) & problem.usable_cells
    if not occupied.any():
        return False
    predicted = np.linalg.norm(_rotation_basis(problem.cell_centres) @ rotation, axis=1)
    contradicting = (occupied & (np.nan_to_num(lengths) < noise_px)
                     & (predicted * problem.scale > CONTRADICTION_SIGMAS * noise_px))
    return bool(contradicting.sum() >= 0.25 * occupied.sum())


def robust_spread(values, centre: float = None) -> float:
    """
    Return the standard deviation a normal sample would have, from its median absolute deviation.

    Outliers do not inflate it. The deviations are about ``centre`` when given (a residual whose
    mean is known), else about the sample's median.
    """
    values = np.asarray(values, np.float64)
    middle = np.median(values) if centre is None else centre
    return 1.4826 * float(np.median(np.abs(values - middle)))


def expansion_change(previous_ends: np.ndarray, previous_expansion: np.ndarray,
                     field: MotionField, motion: CameraMotion):
    """
    Return the change of the camera's speed from the same static points in two pairs.

    (median log ratio, its standard error, points) of the expansion of the same static points
    in this pair against the previous one: the change of the camera's speed, whatever the depth
    of the scene (a bridge overhead brings near points, not a change of speed).

    ``previous_ends`` (M, 2): the previous pair's vector ends; ``previous_expansion`` (M,) their
    expansion per frame (nan where not measured); ``motion.point_expansion`` per frame, too.
    A vector links to the previous one that ended within ``LINK_DISTANCE`` px of its start
    (``chain_links``).
    """
    known = ~np.isnan(previous_expansion)
    current = motion.point_expansion
    if not known.any() or not np.any(~np.isnan(current)):
        return 0.0, math.inf, 0
    measured = ~np.isnan(current)  # finite vectors only
    links = chain_links(field.prev_points[measured], previous_ends[known])
    before = previous_expansion[known][links[:, 1]]
    now = current[measured][links[:, 0]]
    same_sign = np.sign(before) == np.sign(now)
    ratios = np.log(now[same_sign] / before[same_sign])
    if len(ratios) < 5:
        return 0.0, math.inf, len(ratios)
    median = float(np.median(ratios))
    spread = robust_spread(ratios)
    return median, 1.2533 * max(spread, 1e-12) / math.sqrt(len(ratios)), len(ratios)


class CameraMotionEstimator:
    """
    Camera motion over a stream.

    The previous pair as prior, and the cells that ride with the camera (bonnet, dashboard, mirror
    mount, burnt-in text) learnt and ignored.

    A cell counts as riding with the camera once, over at least ``overlay_s`` of pairs in
    which the camera moved (``learn_overlay``: the classifier says which), its vectors kept
    still (median length within the noise) in ``overlay_share`` of that time while it lay away
    from the FOE (far scenery near the FOE also keeps still). Evidence decays with the same
    time constant, so a cell that starts moving is taken back. Counted in seconds, so a camera
    at 50 fps learns a bonnet, and a car keeping exactly its pace, no sooner than one at 25.
    """

    def __init__(self, config: CameraMotionConfig = None, intrinsics: Intrinsics = None):
        self.config = (config or CameraMotionConfig()).validate()
        self.intrinsics = intrinsics
        self.reset()

    def reset(self):
        """Forget the prior and the learnt cells (a new stream, a new resolution)."""
        self._prior = None
        self._size = None
        n_cells = self.config.evidence_rows * self.config.evidence_cols
        self._seen_s = np.zeros(n_cells)
        self._still_s = np.zeros(n_cells)

    @property
    def overlay(self) -> np.ndarray:
        """(cells,) bool: the cells taken as riding with the camera."""
        seconds = self.config.overlay_s
        if seconds <= 0:
            return np.zeros_like(self._seen_s, bool)
        return (self._seen_s >= seconds * (1.0 - math.exp(-1.0)) - OVERLAY_TOLERANCE_S) & (
            self._still_s >= self.config.overlay_share * self._seen_s)

    def update(self, field: MotionField) -> CameraMotion:
        """Return this pair's motion; the next pair takes it as its prior."""
        if field.image_size != self._size:
            self.reset()
            self._size = field.image_size
        overlay = self.overlay
        motion = estimate_camera_motion(field, self.config, self.intrinsics, self._prior,
                                        overlay if overlay.any() else None)
        if motion.ok:
            self._prior = motion
        return motion

    def learn_overlay(self, motion: CameraMotion, pair_s: Optional[float]):
        """
        Count a pair in which the camera moved (the caller decides), spanning ``pair_s`` s.

        Records which cells away from the FOE kept still, for the pair's time; a pair whose
        span is unknown (None, nan) or not positive teaches nothing.
        """
        config = self.config
        if config.overlay_s <= 0 or motion.frozen or pair_s is None or not pair_s > 0:
            return
        n_cells = len(self._seen_s)
        rows, cols = np.divmod(np.arange(n_cells), config.evidence_cols)
        width, height = motion.image_size
        centres = np.stack([(cols + 0.5) * width / config.evidence_cols,
                            (rows + 0.5) * height / config.evidence_rows], axis=1)
        far = np.hypot(*(centres - np.asarray(motion.foe or (width / 2, height / 2))).T) >= (
            OVERLAY_FOE_DISTANCE * max(width, height))
        decay = math.exp(-pair_s / config.overlay_s)
        self._seen_s *= decay
        self._still_s *= decay
        self._seen_s[motion.cell_occupied & far] += pair_s
        self._still_s[motion.cell_still & far] += pair_s

"""
Synthetic road scenes with exact ground truth for the surrounding monitor.

One scenario per event, a textured box vehicle on a known trajectory (``Scene``).
See docs/monitoring.md, "Evaluation (`syba_ros bench monitor`)".
"""
from dataclasses import dataclass

import cv2
import numpy as np

CAMERA_HEIGHT = 1.5  # m above the road
LANE_WIDTH = 3.6  # m
SIZE = (640, 360)  # px, the scenes' default frames
VEHICLE_SIZE = (1.8, 1.4, 4.5)  # width, height, length, m
NEAR = 0.3  # m, near clipping plane
TEXEL = 0.025  # m per road-texture pixel
ROAD_PERIOD = 12.0  # m, lane-marking dash period (the texture tiles along the road)
SUPERSAMPLE = 2
MIN_BOX_SIDE = 4  # px: a vehicle seen narrower or lower than this gets no truth box
BONNET_GRAY = 215  # a light bonnet: its edge against the road is the strongest one there
# (distance m, blur sigma in texels) of the road's detail levels, near to far: about one
# rendered pixel's footprint along the road at that distance.
ROAD_LEVELS = ((5.0, 0.0), (10.0, 3.0), (20.0, 8.0), (40.0, 20.0), (200.0, 60.0))
SCENARIOS = ('passing', 'changing_lane', 'approaching_from_behind', 'slowing_ahead', 'empty')
# Static roadside structure (``Scene(props=PROPS)``): lamp poles on both verges, a guard rail on
# the right one. World-fixed, so under forward motion they are parallax, never vehicles.
PROPS = ('poles', 'rail')
POLE_SIZE = (0.2, 7.0)  # width, height above the road, m
POLE_SPACING = 25.0  # m between poles along the road
POLE_X = 1.5 * LANE_WIDTH + 1.5  # m from the lane centre, both sides
RAIL_X = 1.5 * LANE_WIDTH + 0.8  # m to the right of the ego lane's centre
RAIL_SPAN = (0.45, 0.8)  # m above the road: the rail's bottom and top edges
RAIL_PERIOD = 2.0  # m between the rail's posts (its texture tiles along the road)
PROP_RANGE = (NEAR, 150.0)  # m ahead in which props are drawn
JOIN_CLEARANCE = 5.0  # m a grade change stays ahead of the camera (its row within a 16:9 frame)


@dataclass(frozen=True)
class TruthBox:
    vehicle_id: int
    event: str
    x: float
    y: float
    width: float
    height: float
    moving: bool  # moves in the image since the previous frame (> min_motion px)


@dataclass(frozen=True)
class SceneFrame:
    index: int
    stamp_ns: int
    image: np.ndarray  # BGR uint8
    truth: list  # TruthBox per visible vehicle


@dataclass(frozen=True)
class Trajectory:
    """A vehicle's centre-line x and rear z relative to the camera, per frame (m)."""

    event: str
    x: np.ndarray
    z_rear: np.ndarray


def intrinsics(size) -> np.ndarray:
    """Return a level forward camera with a ~65 degree horizontal field of view, centred."""
    width, height = size
    focal = 0.78 * width
    return np.array([[focal, 0, width / 2.0], [0, focal, height / 2.0], [0, 0, 1.0]])


def _speckle(rng, shape, sigma, mean, spread):
    noise = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
    noise /= max(float(noise.std()), 1e-6)
    return np.clip(mean + spread * noise, 0, 255)


def road_texture(rng) -> np.ndarray:
    """
    Asphalt lanes with dashed markings between grass verges; x spans 60 m, z one period.

    Fine grain, tar patches and stones give the corners a real road gives a detector, so the
    background (not a vehicle) holds most of the field's vectors.
    """
    width, length = int(60.0 / TEXEL), int(ROAD_PERIOD / TEXEL)
    x = (np.arange(width) + 0.5) * TEXEL - 30.0
    z = (np.arange(length) + 0.5) * TEXEL
    texture = (_speckle(rng, (length, width), 6.0, 95, 12)
               + _speckle(rng, (length, width), 1.0, 0, 10))
    for _ in range(6000):  # patches and stones, 10-50 cm
        r, c = rng.integers(0, length - 20), rng.integers(0, width - 20)
        texture[r:r + rng.integers(4, 20), c:c + rng.integers(4, 20)] = rng.uniform(20, 200)
    verge = np.abs(x) > 1.5 * LANE_WIDTH + 0.5
    texture[:, verge] = _speckle(rng, (length, width), 2.0, 80, 30)[:, verge]
    line = 0.15 / 2
    dashed = (np.abs(np.abs(x) - LANE_WIDTH / 2) < line)[None, :] & (z < 3.0)[:, None]
    solid = np.broadcast_to((np.abs(np.abs(x) - 1.5 * LANE_WIDTH) < line)[None, :],
                            texture.shape)
    texture[dashed | solid] = 225
    return np.clip(texture, 0, 255).astype(np.uint8)


def vehicle_textures(rng, size_px=(96, 80)):
    """(rear, side) textures: body colour, windows, lights, wheels, random panel detail."""
    width, height = size_px
    body = rng.choice([rng.uniform(35, 60), rng.uniform(150, 210)])  # dark or light paint
    rear = _speckle(rng, (height, width), 1.5, body, 12)
    rear[int(0.12 * height):int(0.45 * height), int(0.12 * width):int(0.88 * width)] = 35
    for x0 in (0.05, 0.8):
        rear[int(0.55 * height):int(0.7 * height), int(x0 * width):int((x0 + 0.15) * width)] = 230
    rear[int(0.72 * height):int(0.82 * height), int(0.38 * width):int(0.62 * width)] = 240
    rear[int(0.9 * height):, :] = 25
    side = _speckle(rng, (height, 2 * width), 1.5, body, 12)
    length = 2 * width
    for x0 in (0.1, 0.45):  # windows
        side[int(0.12 * height):int(0.42 * height), int(x0 * length):int((x0 + 0.3) * length)] = 40
    for x0 in (0.12, 0.72):  # wheels
        side[int(0.65 * height):, int(x0 * length):int((x0 + 0.16) * length)] = 20
    for texture in (rear, side):  # panel seams and stickers give corners to match
        th, tw = texture.shape
        for _ in range(6):
            y, x = rng.integers(0, th - 6), rng.integers(0, tw - 6)
            texture[y:y + rng.integers(3, 8), x:x + rng.integers(3, 10)] = rng.uniform(0, 255)
    return rear.astype(np.uint8), side.astype(np.uint8)


def pole_texture(rng, size_px=(8, 280)) -> np.ndarray:
    """Return a galvanised pole: light grey with dark bands and bolts, as corners to match."""
    width, height = size_px
    pole = _speckle(rng, (height, width), 1.0, 170, 15)
    for row in rng.integers(0, height - 6, 12):
        pole[row:row + rng.integers(2, 6), :] = rng.uniform(30, 90)
    return pole.astype(np.uint8)


def rail_texture(rng, size_px=(80, 14)) -> np.ndarray:
    """Return one post-to-post period of a guard rail: a bright beam, a dark post, bolts."""
    length, height = size_px
    rail = _speckle(rng, (height, length), 1.0, 185, 12)
    rail[:, :6] = 45  # the post
    rail[height // 2 - 1:height // 2 + 1, :] = 120  # the beam's fold
    for column in rng.integers(8, length - 4, 3):
        rail[2:5, column:column + 3] = 60  # bolts
    return rail.astype(np.uint8)


def backdrop(size, rng) -> np.ndarray:
    """Sky and distant hills: at infinity (no motion under translation), low contrast."""
    width, height = size
    rows = np.linspace(0, 1, height, dtype=np.float32)[:, None]
    sky = np.broadcast_to(200 - 40 * rows, (height, width)).copy()
    ridge = height / 2 - 0.06 * height * (1 + np.sin(np.linspace(0, 5, width) + rng.uniform(0, 6)))
    sky[np.arange(height)[:, None] > ridge[None, :]] = 120
    return cv2.GaussianBlur(sky, (0, 0), 2.0).astype(np.uint8)


def scenario_trajectory(event: str, frames: int) -> Trajectory:
    """Relative x (lane centre -3.6 left, 0 ego, 3.6 right) and rear z of one scenario's car."""
    t = np.arange(frames, dtype=np.float64)
    if event == 'passing':
        return Trajectory(event, np.full(frames, -LANE_WIDTH), 6.0 + 0.25 * t)
    if event == 'changing_lane':
        lateral = t / max(frames - 1, 1)
        return Trajectory(event, -LANE_WIDTH * (1 - lateral), 16.0 + 0.05 * t)
    if event == 'approaching_from_behind':
        return Trajectory(event, np.full(frames, LANE_WIDTH), -0.6 + 4.7 * t / frames)
    if event == 'slowing_ahead':
        return Trajectory(event, np.zeros(frames), 24.0 - 0.38 * t)
    with_vehicle = [name for name in SCENARIOS if name != 'empty']
    raise ValueError(f'no vehicle trajectory for {event!r}; expected one of '
                     f'{", ".join(with_vehicle)}')


def _clip_near(points: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clip of a 3-D polygon (camera frame) to z >= NEAR."""
    out = []
    for a, b in zip(points, np.roll(points, -1, axis=0)):
        if a[2] >= NEAR:
            out.append(a)
        if (a[2] >= NEAR) != (b[2] >= NEAR):
            s = (NEAR - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


def _plane_homography(K, origin, axis_u, axis_v, texture_shape, extent):
    """Texture pixel -> image pixel for a plane origin + u axis_u + v axis_v (camera frame)."""
    th, tw = texture_shape
    to_plane = np.diag([extent[0] / tw, extent[1] / th, 1.0])
    return K @ np.column_stack([axis_u, axis_v, origin]) @ to_plane


def _paint(canvas, texture, homography, polygon_px, border=cv2.BORDER_REPLICATE):
    """Warp texture into canvas inside the (convex) image polygon; only its bounding rect."""
    height, width = canvas.shape
    x0, y0 = np.floor(polygon_px.min(axis=0)).astype(int)
    x1, y1 = np.ceil(polygon_px.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return
    shift = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1.0]])
    patch = cv2.warpPerspective(texture, shift @ homography, (x1 - x0, y1 - y0),
                                flags=cv2.INTER_LINEAR, borderMode=border)
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, np.rint((polygon_px - [x0, y0]) * 16).astype(np.int32), 255,
                       cv2.LINE_8, 4)
    region = canvas[y0:y1, x0:x1]
    region[mask > 0] = patch[mask > 0]


def _project(K, points):
    p = points @ K.T
    return p[:, :2] / p[:, 2:3]


class Scene:
    """
    One scenario seen by a moving (ego_speed > 0) or still camera; iterate for frames.

    A level pinhole camera 1.5 m above a textured road (lanes 3.6 m wide, the ego vehicle in
    the middle one) drives forward at ``ego_speed`` m/frame (0: a still camera). Vehicles are
    textured boxes on known trajectories relative to the camera, one scenario per event:

    * ``passing``: beside on the left, pulling ahead;
    * ``changing_lane``: ahead in the left lane, moving across into the ego lane;
    * ``approaching_from_behind``: coming up from behind on the right, entering the view;
    * ``slowing_ahead``: ahead in the ego lane, closing in;
    * ``empty``: no vehicle (everything that is detected is false).

    Every visible face is rendered exactly by warping its texture through the face plane's
    homography ``K [A B O]`` (the road tiles with a wrapping border), masked by the face
    polygon clipped to the near plane, at 2x and then area-downsampled (anti-aliasing). The
    road far away is drawn from blurred copies of its texture, as a real lens would average
    it. Ground truth per frame: each vehicle's box (bounding rectangle of its visible faces,
    clipped to the image and, with a bonnet, at the bonnet's lowest edge over the box's
    columns), its event label, and whether it moves in the image (assumption 3 of
    the paper: a vehicle keeping the ego vehicle's speed is background).
    """

    def __init__(self, event='passing', moving_camera=True, size=SIZE, frames=40,
                 fps=25.0, ego_speed=1.0, seed=0, min_motion=1.0, trajectory=None,
                 props=(), yaw_rate=0.0, bonnet=0.0, grade=None):
        """
        Set up the scenario's road, backdrop and vehicle.

        ``trajectory``: the scenario's vehicle drives this ``Trajectory`` instead of the
        scenario's own (at least ``frames`` long; its event is the truth label). ``props``:
        the static structures of PROPS that stand beside the road (no truth boxes; vehicles
        are drawn over them). ``yaw_rate`` (rad/frame, positive to the right): the camera
        turns at this rate, heading straight down the road at the middle frame, so it stays
        near its lane; vehicles' trajectories stay relative to the camera. ``bonnet``: the share
        of the image height, from the bottom, that the ego car's bonnet covers at the image's
        sides (its edge bows up to 0.3 more of that in the middle): a plain surface fixed in the
        image, riding with the camera, drawn over everything (0: none). ``grade``: (at m, rise
        per m): the road is flat up to ``at`` m ahead of the first frame's camera and rises (a
        sag; falls where negative, a crest) at that grade beyond it: at once, the worst case
        of a vertical curve, which takes a hundred metres or more (None: flat throughout; only
        with a straight drive that stays ``JOIN_CLEARANCE`` before the join).
        """
        driven = (ego_speed if moving_camera else 0.0) * (frames - 1)
        if grade is not None and yaw_rate:
            raise ValueError('a grade change needs a straight drive: yaw_rate 0')
        if grade is not None and grade[0] <= driven + JOIN_CLEARANCE:
            raise ValueError(f'a grade change must stay at least {JOIN_CLEARANCE} m ahead: at '
                             f'{grade[0]} m, {driven:.1f} m driven')
        self.grade = grade
        unknown = set(props) - set(PROPS)
        if unknown:
            raise ValueError(f'unknown props {sorted(unknown)}; expected some of {PROPS}')
        if event not in SCENARIOS:
            raise ValueError(f'unknown scenario {event!r}; expected one of {", ".join(SCENARIOS)}')
        rng = np.random.default_rng(seed)
        self.event, self.size, self.frames, self.fps = event, tuple(size), frames, fps
        self.ego_speed = ego_speed if moving_camera else 0.0
        self.min_motion = min_motion
        if not 0.0 <= bonnet < 0.5:
            raise ValueError(f'the bonnet covers a share of the image height in [0, 0.5), not '
                             f'{bonnet}')
        columns = (np.arange(size[0]) + 0.5) / (size[0] / 2.0) - 1.0
        self.bonnet_edge = size[1] * (1.0 - bonnet * (1.3 - 0.3 * columns ** 2))  # per column
        self.bonnet = np.arange(size[1])[:, None] >= self.bonnet_edge[None, :]
        self.K = intrinsics(size)
        self.K_render = np.diag([SUPERSAMPLE, SUPERSAMPLE, 1.0]) @ self.K
        self.headings = yaw_rate * (np.arange(frames) - (frames - 1) / 2.0)
        steps = np.column_stack([np.sin(self.headings), np.cos(self.headings)])[:-1]
        self.positions = self.ego_speed * np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
        road = road_texture(rng)
        self.road_levels = [road if sigma == 0 else
                            cv2.GaussianBlur(road, (0, 0), sigma, borderType=cv2.BORDER_WRAP)
                            for _, sigma in ROAD_LEVELS]
        # the backdrop is at infinity: a turning camera sees it through K R K^-1, so it is
        # drawn wider by what the largest heading brings into view
        turn = float(np.max(np.abs(self.headings), initial=0.0))
        focal, centre = self.K_render[0, 0], self.K_render[0, 2]
        if np.degrees(turn + np.arctan(centre / focal)) >= 80.0:
            raise ValueError(f'a turn of {np.degrees(turn):.0f} deg either way looks along the '
                             f'backdrop: keep yaw_rate * frames / 2 plus half the field of view '
                             f'under 80 deg')
        self.backdrop_margin = int(np.ceil(
            focal * np.tan(np.arctan(centre / focal) + turn) - centre)) + 2 if turn else 0
        self.backdrop = backdrop((size[0] * SUPERSAMPLE + 2 * self.backdrop_margin,
                                  size[1] * SUPERSAMPLE), rng)
        if trajectory is not None and len(trajectory.z_rear) < frames:
            raise ValueError(f'the trajectory has {len(trajectory.z_rear)} frames, not {frames}')
        path = trajectory or (None if event == 'empty' else scenario_trajectory(event, frames))
        self.vehicles = [] if path is None else [(path, vehicle_textures(rng))]
        # the props draw from their own stream: a scene's road and vehicle stay as without them
        prop_rng = np.random.default_rng([seed, 1])
        self.props = tuple(props)
        self.pole, self.rail = (pole_texture(prop_rng), rail_texture(prop_rng)) if props else (
            None, None)

    def _world_to_camera(self, index):
        """Return the rotation from world to frame index's camera frame (a yaw)."""
        cos, sin = np.cos(self.headings[index]), np.sin(self.headings[index])
        return np.array([[cos, 0, -sin], [0, 1.0, 0], [sin, 0, cos]])

    def _to_camera(self, index, point, axes=()):
        """Return a world point and world directions in frame index's camera frame."""
        world_to_camera = self._world_to_camera(index)
        x, z = self.positions[index]
        return (world_to_camera @ (point - np.array([x, 0.0, z])),
                *(world_to_camera @ axis for axis in axes))

    def _road(self, canvas, index):
        """
        Paint the road texture at its world position, and beyond a grade change its graded part.

        Each row blends the two detail levels nearest its footprint along the road, so a road
        point's look changes smoothly as it comes closer. Along the road's direction (0, -g, 1)
        (rows grow downwards) the plane through the join, ``at`` m ahead and J = ``at`` - z from
        the camera, holds row v at depth Z = L / (v - cy + f g), L = f (h + g J), and a row spans
        Z^2 / L m of it: as much as the flat road (g = 0, L = f h) spans at Z sqrt(f h / L), the
        depth whose detail level it takes. A plane falling away faster than the line of sight
        over the join (L <= 0) is hidden by it.
        """
        height = canvas.shape[0]
        focal, cy = self.K_render[1, 1], self.K_render[1, 2]
        texture_shape = self.road_levels[0].shape
        extent = (texture_shape[1] * TEXEL, texture_shape[0] * TEXEL)
        across, farthest = np.array([1.0, 0, 0]), ROAD_LEVELS[-1][0]
        flat_l = focal * CAMERA_HEIGHT

        def row_of(plane_l, rise, depth):
            return int(np.ceil(cy + plane_l / depth - focal * rise))

        def paint(origin, rise, plane_l, top, bottom):
            homography = _plane_homography(self.K_render, *self._to_camera(
                index, origin, (across, np.array([0, -rise, 1.0]))), texture_shape, extent)
            flat_equivalent = np.sqrt(flat_l / plane_l)
            self._road_rows(canvas, homography, max(top, 0), min(bottom, height),
                            lambda v: flat_equivalent * plane_l / (v - cy + focal * rise))

        ego_z = self.positions[index, 1]
        flat_origin = np.array([-30.0, CAMERA_HEIGHT, ROAD_PERIOD * np.floor(ego_z / ROAD_PERIOD)])
        join = farthest if self.grade is None else self.grade[0] - ego_z  # m from the camera
        join_row = row_of(flat_l, 0.0, min(join, farthest))
        paint(flat_origin, 0.0, flat_l, join_row, height)
        if self.grade is None or join >= farthest:
            return
        at, rise = self.grade
        plane_l = focal * (CAMERA_HEIGHT + rise * join)
        if plane_l > 0:
            back = at % ROAD_PERIOD  # the texture's phase at the join is the flat road's
            paint(np.array([-30.0, CAMERA_HEIGHT + rise * back, at - back]), rise, plane_l,
                  row_of(plane_l, rise, farthest), join_row)

    def _road_rows(self, canvas, homography, top: int, bottom: int, depth_of):
        """
        Paint rows top..bottom of a road plane (texture -> canvas ``homography``).

        ``depth_of``: the depth of the flat road whose footprint a row has, m (its detail level).
        """
        if bottom <= top:
            return
        width = canvas.shape[1]
        distances = [distance for distance, _ in ROAD_LEVELS]
        depth = depth_of(np.arange(top, bottom) + 0.5)
        position = np.interp(depth, distances, np.arange(len(distances)))
        road = np.zeros((bottom - top, width), np.float32)
        for level, texture in enumerate(self.road_levels):
            weight = np.clip(1 - np.abs(position - level), 0, None)
            used = np.nonzero(weight > 0)[0]
            if not len(used):
                continue
            r0, r1 = used[0], used[-1] + 1
            shift = np.array([[1, 0, 0], [0, 1, -(top + r0)], [0, 0, 1.0]])
            patch = cv2.warpPerspective(texture, shift @ homography, (width, r1 - r0),
                                        flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
            road[r0:r1] += weight[r0:r1, None] * patch
        canvas[top:bottom] = np.clip(road, 0, 255).astype(np.uint8)

    def _vehicle_faces(self, x_centre, z_rear):
        """Visible (corners, origin, u axis, v axis, which texture) faces, camera frame."""
        w, h, length = VEHICLE_SIZE
        left, right = x_centre - w / 2, x_centre + w / 2
        top = CAMERA_HEIGHT - h
        front = z_rear + length
        faces = []
        if z_rear > 0:  # the camera sees the rear
            faces.append((np.array([left, top, z_rear]), np.array([1.0, 0, 0]) * w,
                          np.array([0, 1.0, 0]) * h, 0))
        if left > 0:  # vehicle on the right: its left side faces the camera
            faces.append((np.array([left, top, z_rear]), np.array([0, 0, 1.0]) * length,
                          np.array([0, 1.0, 0]) * h, 1))
        if right < 0:
            faces.append((np.array([right, top, front]), np.array([0, 0, -1.0]) * length,
                          np.array([0, 1.0, 0]) * h, 1))
        return faces

    def _vehicle(self, canvas, trajectory, textures, index):
        """Paint one vehicle; return its clipped image box at 1x (x0, y0, x1, y1) or None."""
        corners_px = []
        for origin, u, v, which in self._vehicle_faces(trajectory.x[index],
                                                       trajectory.z_rear[index]):
            polygon_px = self._face(canvas, textures[which], origin, u, v,
                                    (np.linalg.norm(u), np.linalg.norm(v)))
            if polygon_px is not None:
                corners_px.append(polygon_px / SUPERSAMPLE)
        if not corners_px:
            return None
        points = np.vstack(corners_px)
        width, height = self.size
        x0, y0 = np.clip(points.min(axis=0), 0, [width, height])
        x1, y1 = np.clip(points.max(axis=0), 0, [width, height])
        return (x0, y0, x1, y1) if min(x1 - x0, y1 - y0) >= MIN_BOX_SIDE else None

    def _face(self, canvas, texture, origin, u, v, extent, border=cv2.BORDER_REPLICATE):
        """
        Paint a textured rectangle origin + [0, 1] u + [0, 1] v (camera frame, m).

        Return its image polygon (render scale) once clipped to the near plane, or None when
        nothing of it is in front of the camera.
        """
        polygon = _clip_near(np.array([origin, origin + u, origin + u + v, origin + v]))
        if len(polygon) < 3:
            return None
        homography = _plane_homography(self.K_render, origin, u / np.linalg.norm(u),
                                       v / np.linalg.norm(v), texture.shape, extent)
        polygon_px = _project(self.K_render, polygon)
        _paint(canvas, texture, homography, polygon_px, border)
        return polygon_px

    def _props(self, canvas, index):
        """Paint the guard rail, then the poles far to near, world-fixed along the road."""
        near, far = PROP_RANGE
        ego_z = self.positions[index, 1]
        if 'rail' in self.props:
            bottom, top = CAMERA_HEIGHT - RAIL_SPAN[0], CAMERA_HEIGHT - RAIL_SPAN[1]
            start = RAIL_PERIOD * np.floor((ego_z + near) / RAIL_PERIOD)  # at a post
            self._face(canvas, self.rail, *self._to_camera(
                index, np.array([RAIL_X, top, start]),
                (np.array([0, 0, ego_z + far - start]), np.array([0, bottom - top, 0]))),
                (RAIL_PERIOD, bottom - top), cv2.BORDER_WRAP)
        if 'poles' not in self.props:
            return
        first = POLE_SPACING * np.ceil((ego_z + near) / POLE_SPACING)
        width, height = POLE_SIZE
        for z_world in np.arange(first, ego_z + far, POLE_SPACING)[::-1]:
            for side in (-1.0, 1.0):
                origin = np.array([side * POLE_X - width / 2, CAMERA_HEIGHT - height, z_world])
                self._face(canvas, self.pole, *self._to_camera(
                    index, origin, (np.array([width, 0, 0]), np.array([0, height, 0]))),
                    (width, height))

    def _backdrop(self, index):
        """Return the backdrop as the camera sees it at frame index (at infinity: K R K^-1)."""
        if not self.backdrop_margin:
            return self.backdrop.copy()
        K = self.K_render
        shift = np.array([[1, 0, self.backdrop_margin], [0, 1, 0], [0, 0, 1.0]])
        camera_to_reference = shift @ K @ self._world_to_camera(index).T @ np.linalg.inv(K)
        height, width = self.backdrop.shape
        return cv2.warpPerspective(self.backdrop, camera_to_reference,
                                   (width - 2 * self.backdrop_margin, height),
                                   flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                   borderMode=cv2.BORDER_REPLICATE)

    def render(self, index):
        """(BGR image, [(vehicle_id, event, (x0, y0, x1, y1))]) of frame index."""
        canvas = self._backdrop(index)
        self._road(canvas, index)
        if self.props:
            self._props(canvas, index)
        boxes = []
        order = sorted(range(len(self.vehicles)),
                       key=lambda i: -self.vehicles[i][0].z_rear[index])  # far ones first
        for i in order:
            trajectory, textures = self.vehicles[i]
            box = self._vehicle(canvas, trajectory, textures, index)
            if box is not None:
                boxes.append((i, trajectory.event, box))
        width, height = self.size
        image = cv2.resize(canvas, (width, height), interpolation=cv2.INTER_AREA)
        if self.bonnet.any():
            image[self.bonnet] = BONNET_GRAY
            seen = []
            for i, event, (x0, y0, x1, y1) in boxes:
                bottom = float(min(y1, self._bonnet_top(x0, x1)))
                if bottom - y0 >= MIN_BOX_SIDE:  # not (nearly) wholly behind the bonnet
                    seen.append((i, event, (x0, y0, x1, bottom)))
            boxes = seen
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), boxes

    def _bonnet_top(self, x0, x1) -> int:
        """Return the end (exclusive) of the rows the bonnet leaves in view in columns x0..x1."""
        first = int(np.clip(np.floor(x0), 0, self.size[0] - 1))
        last = int(np.clip(np.ceil(x1), first + 1, self.size[0]))
        return int(np.ceil(self.bonnet_edge[first:last].max()))

    def __len__(self):
        return self.frames

    def __iter__(self):
        previous = {}
        period_ns = int(round(1e9 / self.fps))
        for index in range(self.frames):
            image, boxes = self.render(index)
            truth = []
            for vehicle_id, event, box in boxes:
                last = previous.get(vehicle_id)
                motion = np.inf if last is None else float(np.max(np.abs(np.subtract(box, last))))
                truth.append(TruthBox(vehicle_id, event, box[0], box[1], box[2] - box[0],
                                      box[3] - box[1], motion > self.min_motion))
            previous = {vehicle_id: box for vehicle_id, _, box in boxes}
            yield SceneFrame(index, index * period_ns, image, truth)

"""
Synthetic motion fields of a camera driving through a static scene, with exact ground truth.

Used by the ego-motion benchmark (steps in yaw rate or speed) and the tests.
See docs/ego_motion.md, "Evaluation" (the abrupt-motion warnings on synthetic drives).
"""
from dataclasses import dataclass

import numpy as np

from ..core.motion_field import MotionField

SCENE = ((-40.0, 40.0), (-8.0, 1.5), (6.0, 120.0))  # x, y (down: the road at +1.5 m), z, m
NEAR = 2.0  # m: a point nearer than this is respawned


@dataclass(frozen=True)
class DriveConfig:
    image_size: tuple = (1240, 380)
    focal_px: float = 700.0
    points: int = 800
    noise_px: float = 0.1
    seed: int = 0

    @property
    def camera_matrix(self) -> np.ndarray:
        width, height = self.image_size
        return np.array([[self.focal_px, 0.0, 0.5 * (width - 1)],
                         [0.0, self.focal_px, 0.5 * (height - 1)], [0.0, 0.0, 1.0]])


def yaw_matrix(angle: float) -> np.ndarray:
    """Camera-to-world rotation of a heading turned right by angle (rad) about the y axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def drive(yaw_rates, speeds, config: DriveConfig = DriveConfig()) -> list:
    """
    Return the MotionField of every pair of a drive.

    Pair k turns the heading by yaw_rates[k] (rad, > 0 right) while moving speeds[k] m along it
    (half before, half after the turn).

    A pinhole camera (x right, y down, z forward) moves through a cloud of static points; every
    point is projected exactly into each frame (a real rotation, not the instantaneous model),
    with its own Gaussian pixel noise per frame, so the end of one pair's vector is the start of
    the next pair's: the fields link as a real stream's do. Points that fall behind the camera
    or leave the view are respawned ahead.
    """
    rng = np.random.default_rng(config.seed)
    low, high = np.array(SCENE).T

    position, heading = np.zeros(3), 0.0
    world = rng.uniform(low, high, size=(config.points, 3))
    noise = rng.normal(0.0, config.noise_px, size=(config.points, 2))
    matrix = config.camera_matrix
    width, height = config.image_size

    def view(points, position, heading):
        camera = (points - position) @ yaw_matrix(heading)  # world -> camera: R^T (X - p)
        with np.errstate(divide='ignore', invalid='ignore'):
            pixels = (camera @ matrix.T)[:, :2] / camera[:, 2:3]
        visible = (camera[:, 2] > NEAR) & (pixels[:, 0] >= 0) & (pixels[:, 0] < width) & (
            pixels[:, 1] >= 0) & (pixels[:, 1] < height)
        return pixels, visible

    def forward(angle):
        return np.array([np.sin(angle), 0.0, np.cos(angle)])

    fields = []
    for yaw_rate, speed in zip(yaw_rates, speeds):
        before, seen = view(world, position, heading)
        position = position + 0.5 * speed * forward(heading)
        heading += yaw_rate
        position = position + 0.5 * speed * forward(heading)
        after, seen_after = view(world, position, heading)
        new_noise = rng.normal(0.0, config.noise_px, size=noise.shape)
        both = seen & seen_after
        fields.append(MotionField(
            (before + noise)[both].astype(np.float32),
            (after + new_noise)[both].astype(np.float32),
            np.zeros(both.sum(), np.int32), np.zeros(both.sum(), np.int32), config.image_size))
        noise = new_noise
        lost = ~seen_after  # respawned ahead of the camera, in its own frame
        if lost.any():
            local = rng.uniform(low, high, size=(int(lost.sum()), 3))
            world[lost] = local @ yaw_matrix(heading).T + position
            noise[lost] = rng.normal(0.0, config.noise_px, size=(int(lost.sum()), 2))
    return fields

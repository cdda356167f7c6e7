"""Shared geometry types: poses and pinhole intrinsics, in the map frame of REP-103/105.

These are the only types that the simulator, the mapping layer and the planners all speak, so they live
outside ``agent/sim`` (which mapping, policy and planning may not import).

Conventions: map frame x forward, y left, z up, metres; yaw counter-clockwise from +x, radians. Camera
optical frame (OpenCV): +x right, +y down, +z forward; pixel (u, v) has u along columns, v along rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle_rad(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar robot pose in the map frame."""

    x_m: float
    """Position along map +x, metres."""
    y_m: float
    """Position along map +y, metres."""
    yaw_rad: float
    """Heading, counter-clockwise from map +x, radians."""

    def xy(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m], dtype=np.float64)


@dataclass(frozen=True, slots=True)
class CameraPose:
    """The camera's pose: the robot's planar pose plus camera height and tilt."""

    x_m: float
    y_m: float
    yaw_rad: float
    height_m: float
    """Optical centre height above the floor, metres."""
    tilt_rad: float
    """Pitch of the optical axis; positive looks up, negative looks down, radians."""

    def R_map_optical(self) -> np.ndarray:
        """3x3 rotation taking optical-frame vectors (+x right, +y down, +z forward) into the map frame."""
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        ct, st = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
        forward = np.array([cy * ct, sy * ct, st])
        left = np.array([-sy, cy, 0.0])
        up = np.cross(forward, left)
        # optical x = right = -left, optical y = down = -up, optical z = forward
        return np.stack([-left, -up, forward], axis=1)

    def t_map_optical(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.height_m], dtype=np.float64)


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_rad: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view ``hfov_rad``."""
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        if not 0.0 < hfov_rad < math.pi:
            raise ValueError(f"hfov_rad must be in (0, pi), got {hfov_rad}")
        f = (width / 2.0) / math.tan(hfov_rad / 2.0)
        return cls(width=width, height=height, fx=f, fy=f, cx=width / 2.0, cy=height / 2.0)

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan(self.width / (2.0 * self.fx))

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan(self.height / (2.0 * self.fy))

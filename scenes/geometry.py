"""World coordinates -> candidate frames of eq. (1) (paper section 3.2, Table 2).

Convention (docs/scene-format.md, "Angle convention"): for candidate object j the frame has its
origin at the object x^O_nj and its +y axis along f^O_nj, the unit vector from the object towards
the robot; +x is +y rotated 90 degrees clockwise, so (x, y) is right-handed. With
x' = R(f)^T (trainer - object), the distance is l = |x'| and the angle is measured from +y,
counter-clockwise positive: theta = atan2(-x'_x, x'_y), wrapped to [0, 2 pi). Equivalently
theta = angle(object->trainer) - angle(object->robot), and x' = l (-sin theta, cos theta).
"""

from __future__ import annotations

import numpy as np

__all__ = ["relative_location", "relative_to_local", "wrap_angle"]

TWO_PI = 2.0 * np.pi


def wrap_angle(angle):
    """Wrap radians to [0, 2 pi) (float64; never returns exactly 2 pi)."""
    a = np.mod(np.asarray(angle, dtype=np.float64), TWO_PI)
    return np.where(a >= TWO_PI, 0.0, a)


def relative_location(robot, trainer, objects) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (1) inverted: (distance l_nj, angle theta_nj) of the trainer for every object j.

    ``robot``/``trainer`` are [2] world points, ``objects`` is [J, 2]. Returns two float64 [J]
    arrays, angle wrapped to [0, 2 pi). The robot must not coincide with an object (f undefined).
    """
    robot = np.asarray(robot, dtype=np.float64)
    trainer = np.asarray(trainer, dtype=np.float64)
    objects = np.asarray(objects, dtype=np.float64).reshape(-1, 2)
    f = robot - objects                                   # y axis direction f^O_nj
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    d = trainer - objects                                 # trainer relative to object, world axes
    local_y = np.sum(d * f, axis=1)                        # component along +y'
    local_x = d[:, 0] * f[:, 1] - d[:, 1] * f[:, 0]        # along +x' = (f_y, -f_x)
    return np.hypot(local_x, local_y), wrap_angle(np.arctan2(-local_x, local_y))


def relative_to_local(distance, angle) -> np.ndarray:
    """x'_nj of eq. (1) from (l, theta): [..., 2] = l * (-sin theta, cos theta)."""
    distance = np.asarray(distance, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    return np.stack([-distance * np.sin(angle), distance * np.cos(angle)], axis=-1)

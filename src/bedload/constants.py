"""Physical constants shared by every model (SI) and the frame of the tilted channel."""

import math

GRAVITY = 9.81
"""Acceleration of gravity g (m/s^2)."""

VON_KARMAN = 0.41
"""von Karman constant kappa (-), paper eq. (mixingLength)."""


def tilted_gravity(slope: float, g: float = GRAVITY) -> tuple[float, float, float]:
    """Gravity (m/s^2) in the frame of a cell tilted by ``slope`` (rad): x down the slope, z wall-normal,
    g (sin a, 0, -cos a)."""
    return (g * math.sin(slope), 0.0, -g * math.cos(slope))

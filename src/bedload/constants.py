"""Physical constants shared by every model (SI)."""

GRAVITY = 9.81
"""Acceleration of gravity g (m/s^2)."""

VON_KARMAN = 0.41
"""von Karman constant kappa (-), paper eq. (mixingLength)."""

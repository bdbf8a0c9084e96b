"""Line-of-sight geometry between the aircraft and a ground radar."""

from __future__ import annotations

import casadi as ca
import numpy as np


def relative_aspect(x, y, heading, radar_x, radar_y):
    """Cosine and sine of the radar's azimuth from the nose, in the horizontal plane.

    The azimuth is measured from the nose, positive toward starboard (clockwise seen
    from above), so a radar dead ahead is 0 and one off the right wing is +90 deg.
    ``heading`` is the ground-track angle counter-clockwise from the x (east) axis, as in
    the dynamics.  Working with (cos, sin) instead of an angle avoids any wrap-around:
    the result is smooth everywhere except at the radar site itself.
    """
    dx = radar_x - x
    dy = radar_y - y
    sqrt, cos, sin = (ca.sqrt, ca.cos, ca.sin) if isinstance(x, (ca.SX, ca.MX)) else (
        np.sqrt, np.cos, np.sin)
    # A millimetre floor keeps the expression finite if the aircraft passes overhead.
    horizontal = sqrt(dx**2 + dy**2 + 1e-6)
    cos_az = (cos(heading) * dx + sin(heading) * dy) / horizontal
    sin_az = (sin(heading) * dx - cos(heading) * dy) / horizontal
    return cos_az, sin_az


def azimuth_deg(cos_az, sin_az):
    """Azimuth in [0, 360) deg from its cosine and sine (numeric only)."""
    return np.mod(np.degrees(np.arctan2(sin_az, cos_az)), 360.0)

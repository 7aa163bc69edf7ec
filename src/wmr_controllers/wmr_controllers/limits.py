"""The paper's motion limits (Section 4.2), applied alike by every controller.

A controller computes the wheel accelerations U it wants (eq. 8); they map to the body
accelerations (v', omega') = J U. Before the torques are computed (eq. 6) those are limited so that
over the coming control period T (torques are held constant over it):

1. angular acceleration:  |omega'| <= max_angular_accel;
2. lateral acceleration:  |v omega_next| <= max_lateral_accel, omega_next = omega + omega' T,
   as far as the angular-acceleration limit allows reaching that band in one period;
3. speed:  |v_next| <= min(max_speed, max_lateral_accel / |omega_next|), v_next = v + v' T.
   The paper sets no limit on the forward acceleration, so a speed above the bound is brought back
   to it within one period.

Each limit is a clip of the requested value, so an unsaturated command passes unchanged and the
closed loop is exactly the linear one of eq. (8) while no limit is active.
"""
from __future__ import annotations

from wmr_common.shared import Limits

from . import core


def limit_accelerations(limits: Limits, v: float, omega: float, v_dot: float, omega_dot: float,
                        period: float) -> tuple[float, float]:
    """Limit the requested body accelerations (v', omega') [m/s^2, rad/s^2] for state (v, omega).

    Returns the admissible (v', omega') closest to the request in the order described above (the
    compiled rule every controller runs: :func:`core.limit_accelerations`).
    """
    return core.limit_accelerations(limits.max_angular_accel, limits.max_lateral_accel,
                                    limits.max_speed, float(period), float(v), float(omega),
                                    float(v_dot), float(omega_dot))

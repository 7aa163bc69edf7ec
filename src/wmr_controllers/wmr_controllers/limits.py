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


def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


def limit_accelerations(limits: Limits, v: float, omega: float, v_dot: float, omega_dot: float,
                        period: float) -> tuple[float, float]:
    """Limit the requested body accelerations (v', omega') [m/s^2, rad/s^2] for state (v, omega).

    Returns the admissible (v', omega') closest to the request in the order described above.
    """
    a_max = limits.max_angular_accel
    omega_dot = _clip(omega_dot, -a_max, a_max)

    if v != 0.0:
        omega_cap = limits.max_lateral_accel / abs(v)
        # omega' that keeps omega_next in [-omega_cap, omega_cap], within the angular limit
        low = max(-a_max, (-omega_cap - omega) / period)
        high = min(a_max, (omega_cap - omega) / period)
        if low <= high:
            omega_dot = _clip(omega_dot, low, high)
        else:  # |omega| is beyond the band by more than one period can correct: brake at the limit
            omega_dot = -a_max if omega > 0.0 else a_max

    omega_next = omega + omega_dot * period
    v_cap = limits.max_speed
    if omega_next != 0.0:
        v_cap = min(v_cap, limits.max_lateral_accel / abs(omega_next))
    v_dot = _clip(v_dot, (-v_cap - v) / period, (v_cap - v) / period)
    return v_dot, omega_dot

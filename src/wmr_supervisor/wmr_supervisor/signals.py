"""The signals the automaton's guards are written over, computed each step from the measurement and
the reference (no rclpy). The supervisor node and the offline runner both use this class.

| signal | meaning | unit |
|---|---|---|
| heading_error | wrap(phi_r - phi) | rad |
| abs_heading_error | abs(heading_error) | rad |
| reference_heading_rate | max(abs(phi_r'), abs(wrap(phi_r(k) - phi_r(k-1))) / T): large at a corner | rad/s |
| abs_heading_rate | abs(omega), the robot's yaw rate | rad/s |
| speed | abs(v), forward speed of P_o | m/s |
| position_error | distance of P_c from the reference point | m |
| reference_held | 1 while the reference is held (reset hold_reference), else 0 | - |
| V.<mode> | the Lyapunov function of each mode's controller | - |

The automaton core adds ``V`` (the active mode's V), ``time_in_mode`` and ``mlf``.
"""
from __future__ import annotations

import math
from typing import Mapping

from wmr_common.conventions import Measurement, Reference, wrap_angle

BASE_SIGNALS = ('heading_error', 'abs_heading_error', 'reference_heading_rate', 'abs_heading_rate',
                'speed', 'position_error', 'reference_held')


def signal_names(modes) -> tuple[str, ...]:
    """Every signal a guard may use for an automaton with these modes (before the core's own)."""
    return BASE_SIGNALS + tuple(f'V.{mode}' for mode in modes) + ('V', 'time_in_mode', 'mlf')


class SignalComputer:
    """Computes the signals of one step; keeps the previous reference heading for its rate."""

    def __init__(self, d: float, period: float, lyapunov_by_mode: Mapping[str, object]):
        """``lyapunov_by_mode``: mode name -> an object with ``lyapunov(measurement, reference)``
        (the mode's controller core)."""
        self.d = d
        self.period = period
        self.lyapunov_by_mode = dict(lyapunov_by_mode)
        self._previous_yaw: float | None = None

    def compute(self, m: Measurement, ref: Reference, held: bool) -> dict[str, float]:
        heading_error = wrap_angle(ref.yaw - m.yaw)
        rate = abs(ref.yaw_rate)
        if self._previous_yaw is not None:
            rate = max(rate, abs(wrap_angle(ref.yaw - self._previous_yaw)) / self.period)
        self._previous_yaw = ref.yaw
        px, py = m.centre_of_mass(self.d)
        signals = {
            'heading_error': heading_error,
            'abs_heading_error': abs(heading_error),
            'reference_heading_rate': rate,
            'abs_heading_rate': abs(m.omega),
            'speed': abs(m.v),
            'position_error': math.hypot(px - ref.x, py - ref.y),
            'reference_held': 1.0 if held else 0.0,
        }
        for mode, controller in self.lyapunov_by_mode.items():
            signals[f'V.{mode}'] = controller.lyapunov(m, ref)
        return signals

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
| time_to_turn | time until the reference's turn window at the next corner begins (below) | s |
| time_past_turn | time since the turn window of the last corner passed ended (below) | s |
| V.<mode> | the Lyapunov function of each mode's controller | - |

The automaton core adds ``V`` (the active mode's V), ``time_in_mode`` and ``mlf``.

The two corner signals read what the reference tells in advance: its corners (progress p_c and
headings, ``Trajectory.corners``). At corner rate r* (the rate of the automaton's ``corner_rate``
reset) the reference's heading turns over the progress window [p_c - r* h_c, p_c + r* h_c]
(``Trajectory.turn_heading``), h_c = ``turn_half_time(turn of c, alpha)``, alpha the
angular-acceleration limit. With p the reference progress and r the rate the progress runs at now
(r* once a ``corner_rate`` reset is in force, 1 before and after a ``full_rate``)::

    time_to_turn   = (p_c - r* h_c - p) / r    c: the first corner whose window ends after p
    time_past_turn = (p - p_c - r* h_c) / r    c: the last corner whose window began at or before p

So ``time_to_turn <= 0`` holds from the window's first step and ``time_past_turn >= 0`` from its
last. Both are NaN where there is no such corner (every predicate on NaN is false). An automaton
that reads them needs the trajectory (:class:`CornerSignals`) and names one corner rate.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from wmr_common.conventions import Measurement, Reference
from wmr_common.protocol import parse_rate_reset, resets_corner_rate
from wmr_trajectory.trajectories import turn_half_time

from . import guards

BASE_SIGNALS = ('heading_error', 'abs_heading_error', 'reference_heading_rate', 'abs_heading_rate',
                'speed', 'position_error', 'reference_held')
CORNER_SIGNALS = ('time_to_turn', 'time_past_turn')


def signal_names(modes) -> tuple[str, ...]:
    """Every signal a guard may use for an automaton with these modes (before the core's own)."""
    return (BASE_SIGNALS + CORNER_SIGNALS + tuple(f'V.{mode}' for mode in modes)
            + ('V', 'time_in_mode', 'mlf'))


def uses_corner_signals(automaton) -> bool:
    """Whether a guard of ``automaton`` reads a corner signal (then the signals need the
    trajectory)."""
    return any(edge.signals & set(CORNER_SIGNALS) for edge in automaton.edges)


def corner_rate_of(automaton) -> float | None:
    """r*, the one corner rate the resets of ``automaton`` set, if its guards read a corner
    signal; None if they read none. Raises ValueError when they do and the resets set no corner
    rate or more than one."""
    if not uses_corner_signals(automaton):
        return None
    rates = {resets_corner_rate([reset], None) for edge in automaton.edges
             for reset in edge.reset if parse_rate_reset(reset)[0]} - {None}
    if len(rates) != 1:
        raise ValueError('guards that read time_to_turn or time_past_turn need exactly one '
                         'corner_rate reset value (got '
                         f'{sorted(rates) or "none"})')  # type: ignore[type-var]  # None is taken out
    return rates.pop()


class CornerSignals:
    """``time_to_turn`` and ``time_past_turn`` from the trajectory's corners (module docstring).

    ``trajectory``: a ``wmr_trajectory.trajectories.Trajectory``; ``alpha``: the
    angular-acceleration limit [rad/s^2]; ``corner_rate``: r*, in (0, 1]."""

    def __init__(self, trajectory, alpha: float, corner_rate: float):
        self.trajectory = trajectory
        self.alpha = float(alpha)
        self.corner_rate = float(corner_rate)
        corners = trajectory.corners()
        half = [self.corner_rate * turn_half_time(c.turn, self.alpha) for c in corners]
        self.starts = np.array([c.progress - h for c, h in zip(corners, half)], dtype=float)
        self.ends = np.array([c.progress + h for c, h in zip(corners, half)], dtype=float)

    @classmethod
    def for_automaton(cls, automaton, trajectory, alpha: float) -> 'CornerSignals | None':
        """The corner signals of ``automaton`` (None if no guard reads them), at the corner rate
        its resets set (:func:`corner_rate_of`)."""
        rate = corner_rate_of(automaton)
        return None if rate is None else cls(trajectory, alpha, rate)

    def compute(self, progress: float, corner_rate: float | None) -> dict[str, float]:
        """The two signals at reference ``progress`` [s], the rate resets having set
        ``corner_rate`` (None: the full rate)."""
        rate = 1.0 if corner_rate is None else corner_rate
        to_turn, past = guards.corner_times(self.starts, self.ends, float(progress), float(rate))
        return {'time_to_turn': to_turn, 'time_past_turn': past}


class SignalComputer:
    """Computes the signals of one step; keeps the previous reference heading for its rate."""

    def __init__(self, d: float, period: float, lyapunov_by_mode: Mapping[str, Any],
                 corners: CornerSignals | None = None):
        """``lyapunov_by_mode``: mode name -> an object with ``lyapunov(measurement, reference)``
        (the mode's controller core); ``corners``: the corner signals, or None (an automaton
        that reads none of them: they are then not computed)."""
        self.d = d
        self.period = period
        self.lyapunov_by_mode = dict(lyapunov_by_mode)
        self.corners = corners
        self._previous_yaw: float | None = None

    def compute(self, m: Measurement, ref: Reference, held: bool,
                corner_rate: float | None = None) -> dict[str, float]:
        previous = self._previous_yaw
        values = guards.base_signals(self.d, self.period, previous is not None,
                                     0.0 if previous is None else previous, float(m.x),
                                     float(m.y), float(m.yaw), float(m.v), float(m.omega),
                                     float(ref.x), float(ref.y), float(ref.yaw),
                                     float(ref.yaw_rate), bool(held))
        self._previous_yaw = ref.yaw
        signals = dict(zip(guards.BASE_SIGNAL_NAMES, values))
        if self.corners is not None:
            signals.update(self.corners.compute(ref.progress, corner_rate))
        for mode, controller in self.lyapunov_by_mode.items():
            signals[f'V.{mode}'] = controller.lyapunov(m, ref)
        return signals

"""The rules of a step that more than one role applies (no rclpy).

The offline runner and the nodes of the graph call these functions, so a rule has one home
(docs/architecture.md, "Where each rule of a step lives"):

* :class:`ReferenceProgress` -- the reference progress and the time it has been held: the trajectory
  generator keeps one per run (its ``/reference``), the offline runner one, the scenario monitor one
  (from the ``reference_held`` of every ``/supervisor/state``);
* :data:`RESET_HOLD` and :func:`resets_hold` -- what each hold reset of an automaton edge does to
  the reference (the supervisor calls the generator's ``hold`` service with it; the offline runner
  applies it directly); :func:`parse_rate_reset` and :func:`resets_corner_rate` -- what each rate
  reset does (``corner_rate <r>``: the progress rate ramps to r and the reference turns its
  heading ahead of each corner; ``full_rate``: back to rate 1 and the path's own heading; the
  supervisor sets the generator's ``corner_rate`` parameter with it); :data:`KNOWN_RESETS`, every
  reset an edge may name;
* :func:`reference_finished` -- when the reference has reached the end of the trajectory;
* :func:`goal_reached` -- when the robot has reached the goal (the reference finished, P_c within
  the tolerance), whatever its speed; :func:`at_rest` -- when it is at rest;
* :func:`run_complete` and :func:`run_failed` -- when a run is complete (at rest at the goal),
  and when it can no longer be (the monitor's verdict, the offline runner's stop, the metrics'
  completion).

Times are integer nanoseconds where they accumulate (so that they are exact) and float seconds
where the cores compare them.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Iterable, Iterator

# What each reset of an automaton edge asks of the reference: hold (True) or release (False).
RESET_HOLD = {'hold_reference': True, 'release_reference': False}
# The rate resets: ``corner_rate <r>`` (0 < r <= 1) and ``full_rate`` (docs/architecture.md,
# "The reference rate at a corner").
CORNER_RATE = 'corner_rate'
FULL_RATE = 'full_rate'
RESETS = tuple(RESET_HOLD) + (FULL_RATE,)
_CORNER_RATE = re.compile(r'\s*corner_rate\s+([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*\Z')

# A progress within this many seconds of the trajectory's duration counts as the end. Progress is
# a whole number of nanoseconds, so any tolerance below 1 ns and above the rounding of its
# conversion to seconds gives the same answer.
END_TOLERANCE = 1e-12


class ResetError(ValueError):
    """An automaton edge names a reset that no role can carry out."""


def parse_rate_reset(reset: str) -> tuple[bool, float | None]:
    """Whether ``reset`` is a rate reset, and the corner rate it sets: ``corner_rate <r>`` gives
    (True, r), ``full_rate`` (True, None), a hold reset (False, None).

    Raises ResetError for any other text, and for a corner rate that is not a number in (0, 1].
    """
    if reset in RESET_HOLD:
        return False, None
    if reset == FULL_RATE:
        return True, None
    match = _CORNER_RATE.match(reset) if isinstance(reset, str) else None
    if match is None:
        raise ResetError(f"unknown reset {reset!r} (known: {', '.join(sorted(KNOWN_RESETS))})")
    rate = float(match.group(1))
    if not (math.isfinite(rate) and 0.0 < rate <= 1.0):
        raise ResetError(f'{reset!r}: the corner rate must be in (0, 1] (got {rate!r})')
    return True, rate


class _ResetVocabulary:
    """Every reset an automaton edge may name (a collection: ``reset in KNOWN_RESETS``); iterating
    gives the forms, ``corner_rate <r>`` standing for any rate r in (0, 1]."""

    def __contains__(self, reset) -> bool:
        try:
            parse_rate_reset(reset)
        except ResetError:
            return False
        return True

    def __iter__(self) -> Iterator[str]:
        return iter(RESETS + (f'{CORNER_RATE} <r>',))

    @staticmethod
    def refusal(reset) -> str:
        """Why ``reset`` is refused (the message of :func:`parse_rate_reset`)."""
        try:
            parse_rate_reset(reset)
        except ResetError as exc:
            return str(exc)
        return ''


    def __len__(self) -> int:
        return len(RESETS) + 1


KNOWN_RESETS = _ResetVocabulary()


def resets_hold(resets: Iterable[str], held: bool) -> bool:
    """Whether the reference is held after an edge's ``resets`` (in order) starting from ``held``;
    rate resets leave it as it is.

    Raises ResetError for a reset not in :data:`KNOWN_RESETS` (the automaton's loader refuses
    such an edge before a run starts; this guards every other caller).
    """
    for reset in resets:
        if reset in RESET_HOLD:
            held = RESET_HOLD[reset]
        else:
            parse_rate_reset(reset)
    return held


def resets_corner_rate(resets: Iterable[str], corner_rate: float | None) -> float | None:
    """The corner rate after an edge's ``resets`` (in order) starting from ``corner_rate`` (None:
    full rate); hold resets leave it as it is. Raises ResetError like :func:`resets_hold`."""
    for reset in resets:
        is_rate, rate = parse_rate_reset(reset)
        if is_rate:
            corner_rate = rate
    return corner_rate


def reference_finished(progress, duration: float):
    """Whether the reference progress [s] has reached the trajectory's ``duration`` [s]. Works on
    a float or elementwise on a numpy array of progress values."""
    return progress >= duration - END_TOLERANCE


def goal_reached(progress, duration: float, distance, goal_tolerance: float):
    """The reference has finished and P_c is within ``goal_tolerance`` [m] of the goal
    (``distance`` [m]): the robot has *reached* the goal, whatever its speed (the paper's "time to
    reach the goal"). Works on floats or elementwise on numpy arrays (one value per step)."""
    return reference_finished(progress, duration) & (distance <= goal_tolerance)


def at_rest(v, omega, rest_speed: float, rest_rate: float):
    """The robot is at rest: its forward speed |v| [m/s] below ``rest_speed`` and its turning rate
    |omega| [rad/s] below ``rest_rate``. Works on floats or elementwise on numpy arrays."""
    return (abs(v) < rest_speed) & (abs(omega) < rest_rate)


def run_complete(progress, duration: float, distance, v, omega, *, goal_tolerance: float,
                 rest_speed: float, rest_rate: float):
    """A run is complete at the first step at which the robot is *at rest at the goal*: it has
    reached the goal (:func:`goal_reached`: the reference has finished, P_c within
    ``goal_tolerance`` [m]) and is at rest (:func:`at_rest`: |v| < ``rest_speed`` [m/s], |omega|
    < ``rest_rate`` [rad/s]) at that step. ``v`` and ``omega`` are the step's /odom twist. Works
    on floats or elementwise on numpy arrays of progress, distance, v and omega (one per step)."""
    return (goal_reached(progress, duration, distance, goal_tolerance)
            & at_rest(v, omega, rest_speed, rest_rate))


def run_failed(stamp: float, duration: float, held_total: float, current_hold: float,
               settle_time: float) -> bool:
    """True once a run can no longer count as complete: ``settle_time`` [s] after the reference
    ended (its ``duration`` plus all the time it was held, ``held_total``), or when the current hold
    has lasted longer than ``settle_time`` (``current_hold``: the robot does not finish its turn).
    All in seconds of simulated time; ``stamp`` is the step's."""
    return stamp > duration + held_total + settle_time or current_hold > settle_time


def rate_slope(rate: float, target: float, rate_change: float) -> float:
    """The slope [1/s] of a progress rate ``rate`` moving towards ``target`` by ``rate_change``
    per second: +-``rate_change`` while they differ, else 0."""
    gap = target - rate
    return 0.0 if gap == 0.0 else math.copysign(rate_change, gap)


def advance_progress(held: bool, progress_ns: int, held_ns: int, hold_ns: int, lost_ns: int,
                     rate: float, target: float, rate_change: float, elapsed_ns: int):
    """:meth:`ReferenceProgress.advance` on plain numbers (the batch kernel compiles it): the
    progress, held, current-hold and lost times [ns] and the rate after ``elapsed_ns``.

    The rate ramps linearly towards ``target`` until it reaches it, then stays; the progress
    covered is the exact integral of the rate, rounded to the nanosecond (exactly ``elapsed_ns``
    at rate 1)."""
    if rate == target:
        covered = elapsed_ns if rate == 1.0 else round(rate * elapsed_ns)
    else:  # the ramp until it reaches the target, then the target rate
        dt = elapsed_ns * 1e-9
        to_target = abs(target - rate) / rate_change
        if to_target <= dt:
            covered_s = 0.5 * (rate + target) * to_target + target * (dt - to_target)
            end = target
        else:
            end = rate + rate_slope(rate, target, rate_change) * dt
            covered_s = 0.5 * (rate + end) * dt
        covered = round(covered_s * 1e9)
        rate = end
    if held:
        return progress_ns, held_ns + elapsed_ns, hold_ns + elapsed_ns, lost_ns + elapsed_ns, rate
    return progress_ns + covered, held_ns, 0, lost_ns + elapsed_ns - covered, rate


@dataclass
class ReferenceProgress:
    """The reference progress of a run and the time it has been held, in integer nanoseconds.

    ``progress_ns`` advances with simulated time while the reference runs and stops while it is
    held; ``held_ns`` is all the time held so far, ``hold_ns`` the length of the current hold (0
    while running). A hold or release takes effect from the next advance: a reset decided at step k
    holds the progress from step k + 1 on (docs/architecture.md, lockstep).

    The progress advances at ``rate`` progress seconds per second (1 unless a rate reset changed
    it). ``corner_rate`` (None, or r in (0, 1]) is set by the rate resets; the rate moves towards
    its target (r, or 1 when ``corner_rate`` is None) linearly, by ``rate_change`` per second, and
    the progress integrates it (each step's share rounded to the nanosecond). ``rate_dot`` is the
    rate's slope over the coming step. At rate 1 with no ramp the progress advances by exactly the
    elapsed time. ``lost_ns`` is the time the reference has lost on the clock,
    held or slowed (elapsed time minus progress): without rate resets it equals ``held_ns``; the
    scenario monitor measures the same (simulated time minus progress) for the settle deadline.
    """

    progress_ns: int = 0
    held: bool = False
    held_ns: int = 0
    hold_ns: int = 0
    lost_ns: int = 0
    corner_rate: float | None = None
    rate: float = 1.0
    rate_change: float = 3.0

    @property
    def target_rate(self) -> float:
        """The rate the progress moves towards: ``corner_rate``, or 1."""
        return 1.0 if self.corner_rate is None else self.corner_rate

    @property
    def rate_dot(self) -> float:
        """The rate's slope [1/s] over the coming step: +-``rate_change`` while it ramps, else 0."""
        return rate_slope(self.rate, self.target_rate, self.rate_change)

    @property
    def progress(self) -> float:
        """The progress in seconds, the number the cores see (``progress_ns * 1e-9``)."""
        return self.progress_ns * 1e-9

    def advance(self, elapsed_ns: int) -> None:
        """Simulated time moved on by ``elapsed_ns`` (>= 0): the progress follows at the rate
        unless held; the rate ramps towards its target meanwhile (:func:`advance_progress`)."""
        (self.progress_ns, self.held_ns, self.hold_ns, self.lost_ns,
         self.rate) = advance_progress(self.held, self.progress_ns, self.held_ns, self.hold_ns,
                                       self.lost_ns, self.rate, self.target_rate,
                                       self.rate_change, elapsed_ns)

    def set_held(self, held: bool) -> bool:
        """Hold (True) or release (False) the progress from the next advance; whether that changed
        the state."""
        changed = held != self.held
        self.held = held
        return changed

    def set_corner_rate(self, corner_rate: float | None) -> bool:
        """Set the corner rate (None: full rate) from the next advance; whether that changed it.
        Raises ValueError for a rate outside (0, 1]."""
        if corner_rate is not None and not (math.isfinite(corner_rate) and 0.0 < corner_rate <= 1.0):
            raise ValueError(f'the corner rate must be in (0, 1] or None (got {corner_rate!r})')
        changed = corner_rate != self.corner_rate
        self.corner_rate = corner_rate
        return changed

    def apply_resets(self, resets: Iterable[str]) -> bool:
        """Carry out an edge's resets (:func:`resets_hold`, :func:`resets_corner_rate`); whether
        the hold state or the corner rate changed."""
        resets = list(resets)
        held = self.set_held(resets_hold(resets, self.held))
        rate = self.set_corner_rate(resets_corner_rate(resets, self.corner_rate))
        return held or rate

    def failed(self, stamp: float, duration: float, settle_time: float) -> bool:
        """:func:`run_failed` at ``stamp`` with the time this progress lost (held or slowed: the
        reference ends that much after its duration) and its current hold."""
        return run_failed(stamp, duration, self.lost_ns * 1e-9, self.hold_ns * 1e-9, settle_time)

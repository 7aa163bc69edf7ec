"""The rules of a step that more than one role applies (no rclpy).

The offline runner and the nodes of the graph call these functions, so a rule has one home
(docs/architecture.md, "Where each rule of a step lives"):

* :class:`ReferenceProgress` -- the reference progress and the time it has been held: the trajectory
  generator keeps one per run (its ``/reference``), the offline runner one, the scenario monitor one
  (from the ``reference_held`` of every ``/supervisor/state``);
* :data:`RESET_HOLD` and :func:`resets_hold` -- what each reset of an automaton edge does to the
  reference (the supervisor calls the generator's ``hold`` service with it; the offline runner
  applies it directly);
* :func:`reference_finished` -- when the reference has reached the end of the trajectory;
* :func:`run_complete` and :func:`run_failed` -- when a run is complete, and when it can no longer
  be (the monitor's verdict, the offline runner's stop, the metrics' completion).

Times are integer nanoseconds where they accumulate (so that they are exact) and float seconds
where the cores compare them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

# What each reset of an automaton edge asks of the reference: hold (True) or release (False).
RESET_HOLD = {'hold_reference': True, 'release_reference': False}
RESETS = tuple(RESET_HOLD)

# A progress within this many seconds of the trajectory's duration counts as the end. Progress is
# a whole number of nanoseconds, so any tolerance below 1 ns and above the rounding of its
# conversion to seconds gives the same answer.
END_TOLERANCE = 1e-12


class ResetError(ValueError):
    """An automaton edge names a reset that no role can carry out."""


def resets_hold(resets: Iterable[str], held: bool) -> bool:
    """Whether the reference is held after an edge's ``resets`` (in order) starting from ``held``.

    Raises ResetError for a reset not in :data:`RESETS` (the automaton's loader refuses such an
    edge before a run starts; this guards every other caller).
    """
    for reset in resets:
        try:
            held = RESET_HOLD[reset]
        except KeyError:
            raise ResetError(f"unknown reset {reset!r} (known: {', '.join(RESETS)})") from None
    return held


def reference_finished(progress, duration: float):
    """Whether the reference progress [s] has reached the trajectory's ``duration`` [s]. Works on
    a float or elementwise on a numpy array of progress values."""
    return progress >= duration - END_TOLERANCE


def run_complete(progress, duration: float, distance, goal_tolerance: float):
    """A run is complete at the first step at which the reference has finished and P_c is within
    ``goal_tolerance`` [m] of the goal (``distance`` [m]). Works on floats or elementwise on numpy
    arrays of progress and distance (one per step)."""
    return reference_finished(progress, duration) & (distance <= goal_tolerance)


def run_failed(stamp: float, duration: float, held_total: float, current_hold: float,
               settle_time: float) -> bool:
    """True once a run can no longer count as complete: ``settle_time`` [s] after the reference
    ended (its ``duration`` plus all the time it was held, ``held_total``), or when the current hold
    has lasted longer than ``settle_time`` (``current_hold``: the robot does not finish its turn).
    All in seconds of simulated time; ``stamp`` is the step's."""
    return stamp > duration + held_total + settle_time or current_hold > settle_time


@dataclass
class ReferenceProgress:
    """The reference progress of a run and the time it has been held, in integer nanoseconds.

    ``progress_ns`` advances with simulated time while the reference runs and stops while it is
    held; ``held_ns`` is all the time held so far, ``hold_ns`` the length of the current hold (0
    while running). A hold or release takes effect from the next advance: a reset decided at step k
    holds the progress from step k + 1 on (docs/architecture.md, lockstep).
    """

    progress_ns: int = 0
    held: bool = False
    held_ns: int = 0
    hold_ns: int = 0

    @property
    def progress(self) -> float:
        """The progress in seconds, the number the cores see (``progress_ns * 1e-9``)."""
        return self.progress_ns * 1e-9

    def advance(self, elapsed_ns: int) -> None:
        """Simulated time moved on by ``elapsed_ns`` (>= 0): the progress follows unless held."""
        if self.held:
            self.held_ns += elapsed_ns
            self.hold_ns += elapsed_ns
        else:
            self.progress_ns += elapsed_ns
            self.hold_ns = 0

    def set_held(self, held: bool) -> bool:
        """Hold (True) or release (False) the progress from the next advance; whether that changed
        the state."""
        changed = held != self.held
        self.held = held
        return changed

    def apply_resets(self, resets: Iterable[str]) -> bool:
        """Carry out an edge's resets (:func:`resets_hold`); whether the hold state changed."""
        return self.set_held(resets_hold(resets, self.held))

    def failed(self, stamp: float, duration: float, settle_time: float) -> bool:
        """:func:`run_failed` at ``stamp`` with the hold times of this progress."""
        return run_failed(stamp, duration, self.held_ns * 1e-9, self.hold_ns * 1e-9, settle_time)

"""The figures of a run, computed from its per-step record (no rclpy).

The offline runner and the bag analysis both build a :class:`~wmr_scenario.run_data.RunData` --
the offline runner from its loop, ``analyze`` from the recorded ``/odom``, ``/reference``,
``/reference_path``, ``/wheel_states`` and ``/supervisor/state`` -- and call
:func:`compute_metrics`, so a lockstep bag and an offline run of the same scenario give the same
figures.

Definitions (docs/results.md):

- the goal reached: the first step at which the reference has reached its end and P_c is within
  ``goal_tolerance`` of the goal (``wmr_common.protocol.goal_reached``, over every step at once);
  ``goal_reached_time_s`` is its stamp (the robot may still be moving fast: the paper's "time to
  reach the goal");
- completion, at rest at the goal: the first step at which the goal is reached and the robot is at
  rest, |v| < ``rest_speed`` and |omega| < ``rest_rate`` (``wmr_common.protocol.run_complete``);
  ``completion_time_s`` is its stamp;
- ``average_speed_mps``: path length from start to goal over the completion time (at rest), and
  ``goal_reached_average_speed_mps`` over the time the goal was reached (the paper's definition);
- ``goal_overshoot_m``: how far P_c went past the goal along the direction of the path's last
  segment u after it first reached the goal, max (P_c - goal) . u over the samples from the goal
  reached to completion (0 if it never went beyond; a sideways offset does not count);
- ``max_corner_overshoot_m``: over all corners, the largest distance of P_c from the reference path
  among the samples whose closest point of the path lies within ``corner_window`` of the corner,
  along the path (a sample that cuts a corner counts for it however far it passes);
- ``rms_path_error_m``: RMS distance of P_c from the reference path;
- ``max_speed_mps``, ``max_lateral_accel_mps2`` (max |v omega|), ``max_angular_accel_radps2``
  (max |omega_k+1 - omega_k| / T) over the samples of /odom: the robot's true motion, as it feels
  it;
- with a measured twist in the record (the offline runner's, under a perturbation's measurement
  noise), ``measured_max_speed_mps``, ``measured_max_lateral_accel_mps2`` and
  ``measured_max_angular_accel_radps2``: the same over the twist the controllers received, as a
  sensor sees it (equal to the true ones without noise);
- ``switch_count`` and ``mlf_condition_held`` (the MLF condition held at every switch).

All figures cover the samples from the start up to completion (the whole run if it never completed).
"""
from __future__ import annotations

import math

import numpy as np

from wmr_common.protocol import goal_reached, reference_finished, run_complete
from wmr_common.shared import ScenarioParams
from wmr_scenario.run_data import RunData
from wmr_trajectory.geometry import corner_overshoot, distance_to_polyline

METRIC_KEYS = ('completion_time_s', 'goal_reached_time_s', 'average_speed_mps',
               'goal_reached_average_speed_mps', 'goal_overshoot_m', 'max_corner_overshoot_m',
               'rms_path_error_m', 'switch_count', 'mlf_condition_held', 'max_speed_mps',
               'max_lateral_accel_mps2', 'max_angular_accel_radps2')

# Section 4.2 of the paper.
PAPER = {
    ('sparse', '1'): {'completion_time_s': 163.2, 'average_speed_mps': 0.980},
    ('sparse', '2'): {'completion_time_s': 160.6, 'average_speed_mps': 0.996},
    ('dense', '1'): {'completion_time_s': 27.2, 'average_speed_mps': 0.882},
    ('dense', '2'): {'completion_time_s': 24.6, 'average_speed_mps': 0.976},
}


def _goal_distance(run: RunData) -> np.ndarray:
    pc = run.pc
    return np.hypot(pc[:, 0] - run.goal[0], pc[:, 1] - run.goal[1])


def _first(hits: np.ndarray) -> int | None:
    found = np.flatnonzero(hits)
    return int(found[0]) if found.size else None


def goal_reached_index(run: RunData, goal_tolerance: float) -> int | None:
    """Index of the first step at which the goal is reached (moving or not), or None."""
    return _first(goal_reached(run.progress, run.duration, _goal_distance(run), goal_tolerance))


def completion_index(run: RunData, scenario: ScenarioParams) -> int | None:
    """Index of the first step at which the run is complete (at rest at the goal), or None."""
    return _first(run_complete(run.progress, run.duration, _goal_distance(run), run.v, run.omega,
                               goal_tolerance=scenario.goal_tolerance,
                               rest_speed=scenario.rest_speed, rest_rate=scenario.rest_rate))


def goal_overshoot(pc: np.ndarray, goal, direction, reached: int | None) -> float:
    """How far P_c went past the goal after it first reached it: the largest (P_c - goal) . u over
    ``pc[reached:]`` ((N, 2) [m]; u the unit vector of ``direction``, the path's last segment), 0
    if no sample lies beyond the goal or ``reached`` is None (never reached)."""
    norm = math.hypot(float(direction[0]), float(direction[1]))
    if reached is None or norm == 0.0 or reached >= len(pc):
        return 0.0
    tail = pc[reached:]
    along = ((tail[:, 0] - goal[0]) * (float(direction[0]) / norm)
             + (tail[:, 1] - goal[1]) * (float(direction[1]) / norm))
    return max(0.0, float(along.max()))


def last_segment_direction(path: np.ndarray) -> np.ndarray:
    """The direction of the path's last segment (its last two distinct points), (2,)."""
    end = path[-1]
    for point in path[-2::-1]:
        if point[0] != end[0] or point[1] != end[1]:
            return end - point
    return np.zeros(2)


def incompletion_reason(run: RunData, scenario: ScenarioParams) -> str | None:
    """Why ``run`` did not complete (None if it did): the reference never finished (it was held:
    a turn that did not end), P_c did not come within ``goal_tolerance`` of the goal, or it did but
    the robot was not at rest there before the run was given up (``scenario.settle_time`` later)."""
    if completion_index(run, scenario) is not None:
        return None
    pc = run.pc[-1]
    distance = float(np.hypot(pc[0] - run.goal[0], pc[1] - run.goal[1]))
    if not reference_finished(run.progress[-1], run.duration):
        return (f'the reference never finished (held at progress {run.progress[-1]:.2f} s of '
                f'{run.duration:.2f} s at t={run.t[-1]:.2f} s: a turn that did not end)')
    if goal_reached_index(run, scenario.goal_tolerance) is not None:
        return (f'P_c reached the goal but the robot was not at rest within {scenario.goal_tolerance:g} m '
                f'of it (|v| < {scenario.rest_speed:g} m/s, |omega| < {scenario.rest_rate:g} rad/s) '
                f'by t={run.t[-1]:.2f} s, when the run was given up (at the end: {distance:.3f} m, '
                f'v {run.v[-1]:.3f} m/s, omega {run.omega[-1]:.3f} rad/s)')
    return (f'P_c was still {distance:.3f} m from the goal (tolerance {scenario.goal_tolerance:g} m) at '
            f't={run.t[-1]:.2f} s, when the run was given up')


def compute_metrics(run: RunData, scenario: ScenarioParams) -> dict:
    """The figures of ``run`` (keys ``METRIC_KEYS`` plus ``trajectory``, ``scheme``, ``completed``,
    ``corner_overshoots_m``) under the scenario's definitions of the goal, of rest and of a
    corner (``goal_tolerance``, ``rest_speed``, ``rest_rate``, ``corner_window``)."""
    done = completion_index(run, scenario)
    reached = goal_reached_index(run, scenario.goal_tolerance)
    end = (done + 1) if done is not None else len(run.t)
    pc = run.pc[:end]
    errors = distance_to_polyline(pc, run.path)
    overshoots = corner_overshoot(pc, run.path, list(run.corners), scenario.corner_window)
    speed, lateral, angular = motion_maxima(run.v[:end], run.omega[:end], run.period)
    completion = float(run.t[done]) if done is not None else None
    reached_time = float(run.t[reached]) if reached is not None else None
    transitions = [tr for tr in run.transitions if tr['stamp'] <= run.t[end - 1] + 1e-12]
    return {
        'trajectory': run.trajectory,
        'scheme': run.scheme,
        'completed': done is not None,
        'completion_time_s': completion,
        'goal_reached_time_s': reached_time,
        'average_speed_mps': (run.length / completion) if completion else None,
        'goal_reached_average_speed_mps': (run.length / reached_time) if reached_time else None,
        'goal_overshoot_m': goal_overshoot(pc, run.goal, last_segment_direction(run.path), reached),
        'max_corner_overshoot_m': float(max(overshoots)) if overshoots else 0.0,
        'rms_path_error_m': float(math.sqrt(np.mean(errors ** 2))) if errors.size else 0.0,
        'switch_count': len(transitions),
        'mlf_condition_held': all(bool(tr['mlf_held']) for tr in transitions),
        'max_speed_mps': speed,
        'max_lateral_accel_mps2': lateral,
        'max_angular_accel_radps2': angular,
        'corner_overshoots_m': [float(o) for o in overshoots],
        **measured_limits(run, end),
    }


def motion_maxima(v: np.ndarray, omega: np.ndarray, period: float) -> tuple[float, float, float]:
    """max |v|, max |v omega| and max |omega_k+1 - omega_k| / T of a twist series."""
    accel = np.abs(np.diff(omega)) / period if len(omega) > 1 else np.zeros(1)
    return float(np.max(np.abs(v))), float(np.max(np.abs(v * omega))), float(np.max(accel))


def measured_limits(run: RunData, end: int) -> dict:
    """The ``measured_*`` figures of the first ``end`` steps (none without a measured twist)."""
    if run.v_measured is None or run.omega_measured is None:
        return {}
    speed, lateral, angular = motion_maxima(run.v_measured[:end], run.omega_measured[:end],
                                            run.period)
    return {'measured_max_speed_mps': speed, 'measured_max_lateral_accel_mps2': lateral,
            'measured_max_angular_accel_radps2': angular}

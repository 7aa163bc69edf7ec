"""The offline runner: the same cores as the node graph, composed in one loop without ROS.

One iteration is one lockstep step of the graph (docs/architecture.md), in the same order and on the
same numbers:

1. the plant's state at t_k becomes the /odom fields, read back as a Measurement;
2. the reference at the current progress, passed through the /reference field round trip;
3. the active mode's controller computes the torques;
4. the supervisor computes the signals, evaluates the guards and decides the next mode; the resets
   hold or release the reference progress from step k+1 on;
5. the plant integrates one period with the torques held.

``python -m wmr_analysis.offline_runner --trajectory dense --scheme 1`` prints the run's figures.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass

import numpy as np

from wmr_common.conventions import Measurement, as_received
from wmr_common.protocol import ReferenceProgress, run_complete
from wmr_common.params import ConfigError
from wmr_dynamics_sim.model import OMEGA_L, OMEGA_R, odom_fields
from wmr_supervisor.automaton import Supervisor
from wmr_supervisor.signals import CornerSignals, SignalComputer
from wmr_trajectory.trajectories import reference_at

from .metrics import RunData, compute_metrics
from .scenario import ScenarioConfig, load_scenario


@dataclass
class OfflineRun:
    data: RunData
    states: np.ndarray  # plant state at each step (N, 7)
    decisions: list


def simulate(cfg: ScenarioConfig, max_steps: int | None = None, stop_at_completion: bool = True,
             extra_steps: int = 0) -> OfflineRun:
    """Run the scenario until completion (plus ``extra_steps``), failure to settle, or ``max_steps``."""
    robot, period = cfg.robot, cfg.period
    period_ns = round(period * 1e9)
    integrator = cfg.plant.integrator()
    traj = cfg.trajectory
    automaton = cfg.automaton
    lyapunov_by_mode = {name: cfg.controllers[mode.controller] for name, mode in automaton.modes.items()}
    alpha = cfg.limits.max_angular_accel
    corners = CornerSignals.for_automaton(automaton, traj, alpha)
    signals = SignalComputer(robot.d, period, lyapunov_by_mode, corners)
    supervisor = Supervisor(automaton, *cfg.mlf_tolerances, period)
    tol = cfg.scenario.goal_tolerance
    goal = traj.goal

    state = np.array(cfg.plant.initial, dtype=float)
    progress = ReferenceProgress(rate_change=cfg.rate_change)
    applied = (0.0, 0.0)
    rows, states, decisions, modes = [], [], [], []
    lyap = {name: [] for name in automaton.modes}
    remaining = None
    k = 0
    while max_steps is None or k < max_steps:
        stamp = k * period_ns * 1e-9
        m = Measurement.as_received(stamp, odom_fields(robot, state))
        ref = as_received(reference_at(traj, stamp, progress.progress, progress.held, progress.rate,
                                       progress.rate_dot, progress.corner_rate, alpha))
        for core in cfg.controllers.values():  # every controller follows /wheel_states
            core.observe(stamp, state[OMEGA_R], state[OMEGA_L], applied)
        controller = cfg.controllers[automaton.modes[supervisor.mode].controller]
        tau = controller.torques(m, ref)
        decision = supervisor.step(stamp, signals.compute(m, ref, progress.held,
                                                          progress.corner_rate))
        progress.apply_resets(decision.resets)
        rows.append((stamp, m.x, m.y, m.yaw, m.v, m.omega, ref.x, ref.y, ref.progress, tau[0], tau[1]))
        states.append(state)
        modes.append(decision.mode)
        decisions.append(decision)
        for name in automaton.modes:
            lyap[name].append(decision.signals[f'V.{name}'])

        if remaining is None:
            px, py = m.centre_of_mass(robot.d)
            if bool(run_complete(ref.progress, traj.duration, np.hypot(px - goal[0], py - goal[1]), tol)):
                remaining = extra_steps
            elif progress.failed(stamp, traj.duration, cfg.scenario.settle_time):
                break
        if remaining is not None:
            if stop_at_completion and remaining <= 0:
                break
            remaining -= 1
        state = integrator.step(state, *tau)
        applied = tau
        progress.advance(period_ns)
        k += 1

    arr = np.array(rows)
    data = RunData(
        trajectory=cfg.trajectory_name, scheme=cfg.scheme, period=period, d=robot.d,
        t=arr[:, 0], x=arr[:, 1], y=arr[:, 2], yaw=arr[:, 3], v=arr[:, 4], omega=arr[:, 5],
        ref=arr[:, 6:8], progress=arr[:, 8], mode=modes,
        lyapunov={name: np.array(values) for name, values in lyap.items()},
        tau=arr[:, 9:11], transitions=[tr.as_dict() for tr in supervisor.history],
        path=traj.path(), corners=[(c.x, c.y) for c in traj.corners()], goal=tuple(goal),
        length=traj.length, duration=traj.duration)
    return OfflineRun(data, np.array(states), decisions)


def run_metrics(cfg: ScenarioConfig, **kwargs) -> tuple[dict, OfflineRun]:
    run = simulate(cfg, **kwargs)
    return compute_metrics(run.data, cfg.scenario.goal_tolerance, cfg.scenario.corner_window), run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='offline', description='Run one scenario offline (no ROS) '
                                     'and print its figures as JSON.')
    parser.add_argument('--trajectory', required=True, help='trajectory name (config/trajectory.yaml)')
    parser.add_argument('--scheme', default='1', metavar='NAME',
                        help='the scheme config/supervisor_NAME.yaml: 1 (hybrid, the default), '
                        '2 (Controller 1 only) or another (python -m wmr_supervisor.schemes names)')
    parser.add_argument('--config', default=None, help='config directory (default: $WMR_ROOT/config)')
    parser.add_argument('--params-file', action='append', default=[],
                        help='extra parameter file applied to every node (repeatable)')
    args = parser.parse_args(argv)
    try:
        cfg = load_scenario(args.trajectory, args.scheme, args.config, args.params_file)
    except ConfigError as exc:
        print(f'offline: error: {exc}', file=sys.stderr)
        return 2
    metrics, _ = run_metrics(cfg)
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())

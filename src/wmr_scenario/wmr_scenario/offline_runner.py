"""The offline runner: the same cores as the node graph, composed in one loop without ROS.

One iteration is one lockstep step of the graph (docs/architecture.md), in the same order and on the
same numbers:

1. the plant's state at t_k becomes the /odom fields, read back as a Measurement;
2. the reference at the current progress, passed through the /reference field round trip;
3. the active mode's controller computes the torques;
4. the supervisor computes the signals, evaluates the guards and decides the next mode; the resets
   hold or release the reference progress from step k+1 on;
5. the plant integrates one period with the torques held.

With a :class:`~wmr_scenario.perturbation.Perturbation` the plant is the perturbed one (its
parameters, start, torque delay and bound) and the controllers and the supervisor see its state
with measurement noise; the record (``RunData``) and the figures are the plant's true state. The
default (no perturbation) is the nominal plant and a noiseless measurement.

``ros2 run wmr_analysis offline --trajectory dense --scheme 1`` prints the run's figures
(``wmr_analysis.offline``).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from wmr_common.conventions import Measurement, as_received
from wmr_common.protocol import ReferenceProgress, run_complete
from wmr_dynamics_sim.model import OMEGA_L, OMEGA_R, Integrator, Model, odom_fields
from wmr_supervisor.automaton import Supervisor
from wmr_supervisor.signals import CornerSignals, SignalComputer
from wmr_trajectory.trajectories import reference_at, reference_path_points

from .perturbation import MeasurementNoise, Perturbation, TorqueChannel
from .run_data import RunData
from .scenario import ScenarioConfig


@dataclass
class OfflineRun:
    data: RunData
    states: np.ndarray  # plant state at each step (N, 7)
    decisions: list


def simulate(cfg: ScenarioConfig, max_steps: int | None = None, stop_at_completion: bool = True,
             extra_steps: int = 0, perturbation: Perturbation | None = None) -> OfflineRun:
    """Run the scenario until completion (plus ``extra_steps``), failure to settle, or ``max_steps``;
    with ``perturbation``, on the perturbed plant (module docstring)."""
    robot, period = cfg.robot, cfg.period
    period_ns = round(period * 1e9)
    if perturbation is None:
        plant_robot, integrator = robot, cfg.plant.integrator()
        state = np.array(cfg.plant.initial, dtype=float)
        noise, channel = None, TorqueChannel()
    else:
        plant_robot = perturbation.plant_robot(cfg.plant.robot)
        model = Model(plant_robot, perturbation.plant_friction(cfg.plant.friction))
        integrator = Integrator(model, period, cfg.plant.substeps)
        state = perturbation.initial_state(cfg.plant.initial)
        noise = MeasurementNoise(perturbation) if perturbation.noisy else None
        channel = TorqueChannel(perturbation.torque_delay, perturbation.torque_bound)
    traj = cfg.trajectory
    automaton = cfg.automaton
    # each run starts from fresh copies of the controllers: their disturbance observers keep state
    controllers = {name: copy.deepcopy(core) for name, core in cfg.controllers.items()}
    lyapunov_by_mode = {name: controllers[mode.controller] for name, mode in automaton.modes.items()}
    path_points = reference_path_points(traj)  # what /reference_path carries
    for core in controllers.values():  # a path follower reads it before the first step
        if core.needs_path:
            core.set_path(path_points)  # type: ignore[arg-type]  # an (N, 2) array is such a sequence
    alpha = cfg.limits.max_angular_accel
    corners = CornerSignals.for_automaton(automaton, traj, alpha)
    signals = SignalComputer(robot.d, period, lyapunov_by_mode, corners)
    supervisor = Supervisor(automaton, *cfg.mlf_tolerances, period)
    scene = cfg.scenario
    goal = traj.goal

    progress = ReferenceProgress(rate_change=cfg.rate_change)
    applied = (0.0, 0.0)
    rows, states, decisions, modes = [], [], [], []
    lyap: dict[str, list] = {name: [] for name in automaton.modes}
    remaining = None
    k = 0
    while max_steps is None or k < max_steps:
        stamp = k * period_ns * 1e-9
        truth = Measurement.as_received(stamp, odom_fields(plant_robot, state))
        ref = as_received(reference_at(traj, stamp, progress.progress, progress.held, progress.rate,
                                       progress.rate_dot, progress.corner_rate, alpha))
        omega_r, omega_l = state[OMEGA_R], state[OMEGA_L]
        if noise is None:
            m = truth
        else:
            n = noise.next()
            m = Measurement(stamp, truth.x + n[0], truth.y + n[1], truth.yaw + n[2],
                            truth.v + n[3], truth.omega + n[4])
            omega_r, omega_l = omega_r + n[5], omega_l + n[6]
        for core in controllers.values():  # every controller follows /wheel_states
            core.observe(stamp, omega_r, omega_l, applied)
        controller = controllers[automaton.modes[supervisor.mode].controller]
        tau = controller.torques(m, ref)
        decision = supervisor.step(stamp, signals.compute(m, ref, progress.held,
                                                          progress.corner_rate))
        progress.apply_resets(decision.resets)
        rows.append((stamp, truth.x, truth.y, truth.yaw, truth.v, truth.omega, ref.x, ref.y,
                     ref.progress, tau[0], tau[1], ref.yaw, m.v, m.omega))
        states.append(state)
        modes.append(decision.mode)
        decisions.append(decision)
        for name in automaton.modes:
            lyap[name].append(decision.signals[f'V.{name}'])

        if remaining is None:
            px, py = truth.centre_of_mass(robot.d)
            if bool(run_complete(ref.progress, traj.duration, np.hypot(px - goal[0], py - goal[1]),
                                 truth.v, truth.omega, goal_tolerance=scene.goal_tolerance,
                                 rest_speed=scene.rest_speed, rest_rate=scene.rest_rate)):
                remaining = extra_steps
            elif progress.failed(stamp, traj.duration, scene.settle_time):
                break
        if remaining is not None:
            if stop_at_completion and remaining <= 0:
                break
            remaining -= 1
        applied = channel.apply(tau)
        state = integrator.step(state, *applied)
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
        length=traj.length, duration=traj.duration, ref_yaw=arr[:, 11], limits=cfg.limits,
        v_measured=arr[:, 12], omega_measured=arr[:, 13])
    return OfflineRun(data, np.array(states), decisions)

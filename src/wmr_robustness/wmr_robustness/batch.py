"""The batch runner: N perturbed runs of one scenario, each stepped by a compiled kernel
(``wmr_robustness.kernel``, numba; no rclpy).

Each step does, for one run, what one iteration of the scalar offline runner
(``wmr_scenario.offline_runner.simulate``) does, in the same order and with the same arithmetic:
the plant's state becomes the measurement (plus that run's measurement noise), the reference at the
run's progress, every controller's disturbance observer, errors, Lyapunov function and the active
controller's torques, the signals, the hybrid automaton's guards, MLF condition, transition and
resets, the run's completion or failure, then the torque channel (delay, bound) and the RK4
integration of the perturbed plant. The controllers keep the nominal model; each run's plant has
its own parameters (``wmr_scenario.perturbation``). A run stops at the step it completes or fails,
and its figures -- those of ``wmr_analysis.metrics.compute_metrics``, accumulated step by step --
are kept.

The kernel advances each run on its own for up to one block of :data:`NOISE_BLOCK` steps at a
time; between blocks this module draws the next block of each noisy run's measurement noise (from
the run's own generator, as the scalar runner does), collects the transitions and the recorded
poses, and drops the runs that have ended. The state of the runs is a set of arrays, one row per
run (``kernel``'s column constants).

What the kernel runs is a table per kind: a controller kind is supported when it has a compiled
step (``wmr_controllers.interface``: ``compiled``; the kinds of ``wmr_controllers`` and of other
packages alike, the latter in a kernel of their own, ``wmr_robustness.kernels``), a trajectory
when :data:`VECTOR_TRAJECTORIES` packs its class; the automaton itself (modes, edges, guards over
the signals of ``wmr_supervisor.signals``, resets of ``wmr_common.protocol``) is data, packed into
arrays. :func:`unsupported` says why a scenario cannot run here (a scheme whose controller kind has
no compiled step, for example).

The arithmetic of each run does not depend on the other runs of its batch, so a run gives the same
numbers in any batch, and a rerun the same numbers bit for bit. The model's and the controllers'
rules are the compiled functions the scalar runner calls (``wmr_common.numeric``,
``wmr_controllers.core``; a controller's row is its core's ``params``), so a run is the scalar run
of its sample bit for bit: ``test_batch.py`` checks every step.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Callable, Sequence, cast

import numpy as np

from wmr_scenario.perturbation import NOISE_BLOCK, NOISE_CHANNELS, MeasurementNoise, Perturbation
from wmr_scenario.scenario import ScenarioConfig
from wmr_common.protocol import parse_rate_reset, resets_corner_rate, resets_hold
from wmr_controllers.core import CP_SIZE, O_SIZE, path_table
from wmr_controllers.interface import Controller
from wmr_dynamics_sim.model import Model
from wmr_supervisor.signals import CornerSignals
from wmr_trajectory.geometry import _drop_straight_vertices, project_to_polyline
from wmr_trajectory.trajectories import Circle, Polyline, reference_path_points

from . import kernel as K
from .kernels import BUILT_IN, kernel_for, step_name, takes_state

__all__ = ['VECTOR_TRAJECTORIES', 'compiled_step', 'unsupported', 'BatchRunner', 'BatchResult']

GROUP = 256            # runs advanced by one kernel call (bounds the noise block's memory)
TX_CAPACITY = 4096     # transitions one kernel call can record before it returns


def _owner(cls: type, attribute: str) -> type:
    return next(c for c in cls.__mro__ if attribute in vars(c))


def compiled_step(core: Controller) -> tuple[str, str] | str:
    """(module, name) of the compiled step of controller ``core``, or why it has none (one line):
    no ``compiled``, a step that is not a module-level compiled function, a path follower or a
    step with a state whose step is not one with a state (``compiled_state``), a row that is not
    one of floats with the core's columns first, or a class below the one that names the step
    that computes its torques, Lyapunov function or observer otherwise."""
    cls = type(core)
    step = getattr(cls, 'compiled', None)
    if step is None:
        return 'has no compiled step'
    name = step_name(step)
    if name is None:
        return 'names a compiled step that is not a module-level wmr_common.numeric.jit function'
    with_state = takes_state(step)
    if with_state != (getattr(cls, 'compiled_state', None) is not None):
        return ('names a compiled step whose arguments do not match its compiled_state '
                '(eight with a state, five without)')
    if core.needs_path and not with_state:
        return 'follows a path, and its compiled step has no state and takes no path'
    params = getattr(core, 'params', None)
    if not (isinstance(params, np.ndarray) and params.ndim == 1 and params.size >= CP_SIZE
            and params.dtype == np.float64):
        return f'has no float64 row params of at least {CP_SIZE} columns'
    owner = _owner(cls, 'compiled')
    for attribute in ('torques', 'lyapunov', 'observe'):
        if _owner(cls, attribute) is not owner and issubclass(_owner(cls, attribute), owner):
            return f'overrides {attribute} below the class that names its compiled step'
    return name


# --- trajectories: one packer per class ----------------------------------------------------------
def _end(traj, x, y, yaw) -> list:
    return [traj.duration, x, y, yaw]


def pack_polyline(traj: Polyline):
    return K.POLYLINE, np.array(_end(traj, traj._xs[-1], traj._ys[-1], traj._headings[-1])
                                + [traj.speed]), np.array(traj.segment_table, dtype=float)


def pack_circle(traj: Circle):
    return (K.CIRCLE, np.array(_end(traj, *traj._end) + [traj.radius, traj.speed, traj._rate]),
            np.zeros((6, 1)))


# trajectory class -> its packer: (kernel code, parameters, segment table) for ``kernel.sample``
VECTOR_TRAJECTORIES: dict[type, Callable[[Any], tuple]] = {Polyline: pack_polyline, Circle: pack_circle}

# The signals the kernel computes (wmr_supervisor.signals.BASE_SIGNALS, V.<mode>, the core's).
COMPUTED_SIGNALS = frozenset(K.SIGNAL_NAMES)


def unsupported(cfg: ScenarioConfig) -> str | None:
    """Why the batch runner cannot run scenario ``cfg`` (one line), or None when it can."""
    for name in cfg.automaton.controllers:
        core = cfg.controllers[name]
        step = compiled_step(core)
        if isinstance(step, str):
            return (f"scheme {cfg.scheme}: controller '{name}' is of kind '{core.kind}', which "
                    f'{step}')
    if type(cfg.trajectory) not in VECTOR_TRAJECTORIES:
        return (f"trajectory {cfg.trajectory_name}: {type(cfg.trajectory).__name__} has no "
                f"compiled sampler (compiled: "
                f"{', '.join(c.__name__ for c in VECTOR_TRAJECTORIES)})")
    modes = set(cfg.automaton.modes)
    for edge in cfg.automaton.edges:
        for signal in edge.signals:
            if signal not in COMPUTED_SIGNALS and not (signal.startswith('V.') and
                                                      signal[2:] in modes):
                return f"scheme {cfg.scheme}: edge '{edge.name}' reads signal '{signal}', which " \
                       'the batch runner does not compute'
    return None


# --- the runner -----------------------------------------------------------------------------------
@dataclass
class BatchResult:
    """The figures of every run (``compute_metrics``'s keys, one dict per run, in input order),
    the transitions taken ((run, step, edge name, mlf held) per transition, by step, then run),
    the steps of the longest run and, when recorded, each run's per-step true pose (steps, 3: x, y,
    yaw of P_o) and active mode names."""

    metrics: list
    transitions: list
    steps: int
    poses: list | None = None
    modes: list | None = None
    wall_time: float = 0.0
    simulated_time: float = 0.0


class BatchRunner:
    """Runs the scenario ``cfg`` under each of ``perturbations`` (see the module docstring).
    ValueError if :func:`unsupported` says why it cannot."""

    def __init__(self, cfg: ScenarioConfig, perturbations: Sequence[Perturbation]):
        reason = unsupported(cfg)
        if reason:
            raise ValueError(reason)
        self.cfg = cfg
        self.perturbations = list(perturbations)
        automaton = cfg.automaton
        self.mode_names = list(automaton.modes)
        ctrl_names = list(automaton.controllers)
        cores = [cfg.controllers[name] for name in ctrl_names]
        # unsupported() checked that each has a compiled step and a row
        steps = [cast(tuple, compiled_step(core)) for core in cores]
        plugins = sorted({step for step in steps if step not in BUILT_IN})
        self.kernel = kernel_for(plugins)
        self.ctrl_kind = np.array([BUILT_IN[step] if step in BUILT_IN
                                   else len(BUILT_IN) + plugins.index(step) for step in steps],
                                  dtype=np.int64)
        rows = [cast(np.ndarray, getattr(core, 'params')) for core in cores]
        self.ctrl_p = np.zeros((len(rows), max([CP_SIZE] + [row.size for row in rows])))
        for c, row in enumerate(rows):
            self.ctrl_p[c, :row.size] = row
        # the state row each controller with a state starts every run from, and the path table
        # the path followers read (/reference_path's poses, as the offline runner gives them)
        states = [np.asarray(type(core).compiled_state(), dtype=float)
                  if getattr(type(core), 'compiled_state', None) is not None else np.zeros(0)
                  for core in cores]
        self.ctrl_state0 = np.zeros((len(states), max([1] + [s.size for s in states])))
        for c, s in enumerate(states):
            self.ctrl_state0[c, :s.size] = s
        self.path = (path_table(reference_path_points(cfg.trajectory))
                     if any(core.needs_path for core in cores) else np.zeros((0, 3)))
        self.mode_ctrl = np.array([ctrl_names.index(automaton.modes[m].controller)
                                   for m in self.mode_names], dtype=np.int64)
        self._pack_automaton(automaton)
        self.traj_kind, self.traj_p, self.traj_table = \
            VECTOR_TRAJECTORIES[type(cfg.trajectory)](cfg.trajectory)
        self.traj_corners = np.array(cfg.trajectory.corner_table, dtype=float).reshape(4, -1)
        alpha = cfg.limits.max_angular_accel
        turns = CornerSignals.for_automaton(automaton, cfg.trajectory, alpha)
        self.turn_starts = turns.starts if turns else np.zeros(0)
        self.turn_ends = turns.ends if turns else np.zeros(0)
        path = _drop_straight_vertices(np.asarray(cfg.trajectory.path(), dtype=float))
        d = path[1:] - path[:-1]
        length2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        inv_length2 = np.divide(1.0, length2, out=np.zeros_like(length2), where=length2 > 0.0)
        length = np.sqrt(length2)
        start = np.concatenate([[0.0], np.cumsum(length)[:-1]])
        self.seg = np.array([path[:-1, 0], path[:-1, 1], d[:, 0], d[:, 1], inv_length2, length,
                             start])
        corners = [(c.x, c.y) for c in cfg.trajectory.corners()]
        self.corner_arc = (project_to_polyline(np.array(corners).reshape(-1, 2), path)[1]
                           if corners else np.zeros(0))
        goal = cfg.trajectory.goal
        sc = np.zeros(K.SC_SIZE)
        sc[[K.SC_PERIOD, K.SC_H, K.SC_D, K.SC_GOAL_X, K.SC_GOAL_Y, K.SC_TOL, K.SC_DURATION,
            K.SC_SETTLE, K.SC_WINDOW, K.SC_ABS_TOL, K.SC_REL_TOL, K.SC_REST_SPEED,
            K.SC_REST_RATE, K.SC_ALPHA, K.SC_RATE_CHANGE]] = (
            cfg.period, cfg.plant.period / cfg.plant.substeps, cfg.robot.d, goal[0], goal[1],
            cfg.scenario.goal_tolerance, cfg.trajectory.duration, cfg.scenario.settle_time,
            cfg.scenario.corner_window, *cfg.mlf_tolerances, cfg.scenario.rest_speed,
            cfg.scenario.rest_rate, alpha, cfg.rate_change)
        self.sc = sc

    def _pack_automaton(self, automaton):
        """The edges in evaluation order (by source mode, then priority and declaration order),
        each edge's target, hold resets and guard (predicates: signal index, operator, value)."""
        signal_index = {name: i for i, name in enumerate(K.SIGNAL_NAMES)}
        signal_index.update({f'V.{m}': K.SIG_V_MODE + q for q, m in enumerate(self.mode_names)})
        self.edges = [e for m in self.mode_names for e in automaton.edges_from(m)]
        self.edge_first = np.cumsum([0] + [len(automaton.edges_from(m)) for m in self.mode_names])
        self.edge_target = np.array([self.mode_names.index(e.target) for e in self.edges],
                                    dtype=np.int64)
        self.edge_hold = np.array([[resets_hold(e.reset, False), resets_hold(e.reset, True)]
                                   for e in self.edges], dtype=np.int64).reshape(-1, 2)
        # the corner rate an edge sets (NaN: the full rate), if it has a rate reset
        self.edge_sets_rate = np.array([any(parse_rate_reset(r)[0] for r in e.reset)
                                        for e in self.edges], dtype=np.int64)
        self.edge_rate = np.array([resets_corner_rate(e.reset, None) or math.nan
                                   for e in self.edges], dtype=float)
        preds = [p for e in self.edges for p in e.guard]
        self.pred_first = np.cumsum([0] + [len(e.guard) for e in self.edges])
        self.pred_signal = np.array([signal_index[p.signal] for p in preds], dtype=np.int64)
        self.pred_op = np.array([p.code for p in preds], dtype=np.int64)
        self.pred_value = np.array([0.0 if p.value is None else p.value for p in preds],
                                   dtype=float)

    # -- per-run arrays ------------------------------------------------------------------------------
    def _initial(self):
        cfg, perts = self.cfg, self.perturbations
        n = len(perts)
        r = SimpleNamespace()
        states = np.array([p.initial_state(cfg.plant.initial) for p in perts]).reshape(n, 7)
        r.fs = np.zeros((n, K.S_SIZE))
        r.fs[:, [K.S_X, K.S_Y, K.S_PHI, K.S_WR, K.S_WL]] = states[:, [0, 1, 2, 5, 6]]
        r.ist = np.zeros((n, K.I_SIZE), dtype=np.int64)
        r.ist[:, K.I_MODE] = self.mode_names.index(cfg.automaton.initial_mode)
        r.ist[:, K.I_DELAY] = [p.torque_delay for p in perts]
        r.ist[:, K.I_NOISY] = [p.noisy for p in perts]
        r.ist[:, K.I_STATUS] = K.RUNNING
        r.fs[:, K.S_RATE] = 1.0
        r.fs[:, K.S_CORNER_RATE] = math.nan
        r.plant = np.zeros((n, K.PP_SIZE))
        for i, p in enumerate(perts):
            robot = p.plant_robot(cfg.plant.robot)
            friction = p.plant_friction(cfg.plant.friction)
            r.plant[i, :K.PP_BOUND] = Model(robot, friction).params
            r.plant[i, K.PP_BOUND] = p.torque_bound
        history = int(r.ist[:, K.I_DELAY].max()) + 1 if n else 1
        r.hist = np.zeros((n, history, 2))
        r.obs = np.zeros((n, len(self.ctrl_kind), O_SIZE))
        r.ctrl_state = np.repeat(self.ctrl_state0[None], n, axis=0)
        r.has_prev = np.zeros((n, len(self.mode_names)), dtype=bool)
        r.prev_end = np.zeros((n, len(self.mode_names)))
        r.overshoot = np.zeros((n, len(self.corner_arc)))
        self.noise = [MeasurementNoise(p) if p.noisy else None for p in perts]
        return r

    def _noise_block(self, runs) -> np.ndarray:
        """The next block of each run's measurement noise, (runs, NOISE_BLOCK, channels)."""
        block = np.zeros((len(runs), NOISE_BLOCK, len(NOISE_CHANNELS)))
        for j, run in enumerate(runs):
            stream = self.noise[run]
            if stream is not None:
                block[j] = stream.block()
        return block

    # -- the loop ------------------------------------------------------------------------------------
    def run(self, max_steps: int | None = None, record: bool = False) -> BatchResult:
        """Step every run until it completes or fails (or ``max_steps``); the figures per run."""
        started = time.perf_counter()
        cfg = self.cfg
        n = len(self.perturbations)
        r = self._initial()
        limit = -1 if max_steps is None else max_steps
        tx = np.zeros((TX_CAPACITY, 4), dtype=np.int64)
        transitions: list = []
        traces: list[list] = [[] for _ in range(n)]
        depth = NOISE_BLOCK if record else 0
        active = np.arange(n)
        k0 = 0
        while active.size and (max_steps is None or k0 < max_steps):
            for lo in range(0, active.size, GROUP):
                runs = active[lo:lo + GROUP]
                noise = self._noise_block(runs)
                trace = np.zeros((len(runs), depth, 3))
                trace_mode = np.zeros((len(runs), depth), dtype=np.int64)
                first = r.ist[runs, K.I_K]
                n_tx = TX_CAPACITY
                while n_tx == TX_CAPACITY:  # until no run stopped for a full transition buffer
                    n_tx = self.kernel.advance(
                        runs, k0, k0 + NOISE_BLOCK, limit, r.fs, r.ist, r.obs, r.has_prev,
                        r.prev_end, r.overshoot, r.hist, r.plant, noise, self.ctrl_kind,
                        self.ctrl_p, r.ctrl_state, self.path, self.mode_ctrl, self.edge_first, self.edge_target,
                        self.edge_hold, self.pred_first, self.pred_signal, self.pred_op,
                        self.pred_value, self.edge_sets_rate, self.edge_rate, self.traj_kind,
                        self.traj_p, self.traj_table, self.traj_corners, self.turn_starts,
                        self.turn_ends, self.seg, self.corner_arc, self.sc, round(cfg.period * 1e9), cfg.plant.substeps,
                        tx, trace, trace_mode)
                    transitions.extend((int(run), int(k), self.edges[e].name, bool(ok))
                                       for run, k, e, ok in tx[:n_tx])
                if record:
                    for j, run in enumerate(runs):
                        a, b = first[j] - k0, r.ist[run, K.I_K] - k0
                        traces[run].append((trace[j, a:b].copy(), trace_mode[j, a:b].copy()))
            active = active[r.ist[active, K.I_STATUS] == K.RUNNING]
            k0 += NOISE_BLOCK
        transitions.sort(key=lambda t: (t[1], t[0]))
        steps = r.ist[:, K.I_K]
        result = BatchResult([self._figures(r, i) for i in range(n)], transitions,
                             int(steps.max()) if n else 0, None, None,
                             time.perf_counter() - started, float(steps.sum()) * cfg.period)
        if record:
            result.poses = [np.concatenate([t[0] for t in run]) for run in traces]
            result.modes = [[self.mode_names[q] for t in run for q in t[1]] for run in traces]
        return result

    def _figures(self, r, j) -> dict:
        cfg = self.cfg
        complete = bool(r.ist[j, K.I_STATUS] == K.COMPLETE)
        stamp = float(r.fs[j, K.S_STAMP])
        completion = stamp if complete else None
        overshoots = [float(v) for v in r.overshoot[j]]
        return {
            'trajectory': cfg.trajectory_name,
            'scheme': cfg.scheme,
            'completed': complete,
            'completion_time_s': completion,
            'average_speed_mps': (cfg.trajectory.length / completion) if completion else None,
            'max_corner_overshoot_m': max(overshoots) if overshoots else 0.0,
            'rms_path_error_m': float(math.sqrt(r.fs[j, K.S_SQ_ERR] / r.ist[j, K.I_K])),
            'switch_count': int(r.ist[j, K.I_SWITCHES]),
            'mlf_condition_held': bool(r.ist[j, K.I_MLF_VIOL] == 0),
            'mlf_violations': int(r.ist[j, K.I_MLF_VIOL]),
            'max_speed_mps': float(r.fs[j, K.S_MAX_SPEED]),
            'max_lateral_accel_mps2': float(r.fs[j, K.S_MAX_LAT]),
            'max_angular_accel_radps2': float(r.fs[j, K.S_MAX_ANG]),
            'measured_max_speed_mps': float(r.fs[j, K.S_MAX_SPEED_M]),
            'measured_max_lateral_accel_mps2': float(r.fs[j, K.S_MAX_LAT_M]),
            'measured_max_angular_accel_radps2': float(r.fs[j, K.S_MAX_ANG_M]),
            'corner_overshoots_m': overshoots,
            'simulated_time_s': stamp,
        }

"""The vectorised batch runner: N perturbed runs of one scenario stepped together, one numpy array
element per run (no rclpy).

Each step does, for every run at once, what one iteration of the scalar offline runner
(``wmr_analysis.offline_runner.simulate``) does for one run, in the same order and with the same
arithmetic: the plant's state becomes the measurement (plus that run's measurement noise), the
reference at the run's progress, every controller's disturbance observer, errors, Lyapunov
function and torques, the signals, the hybrid automaton's guards, MLF condition, transitions and
resets per run (masks over the runs in each mode), the run's completion or failure, then the
torque channel (delay, bound) and the RK4 integration of the perturbed plant. The controllers keep
the nominal model; each run's plant has its own parameters (``wmr_analysis.perturbation``).
A run leaves the working arrays at the step it completes or fails, and its figures -- those of
``wmr_analysis.metrics.compute_metrics``, accumulated step by step -- are kept.

What is vectorised is a table per kind: a controller kind is supported when
:data:`VECTOR_KINDS` has an implementation for it, a trajectory when :data:`VECTOR_TRAJECTORIES`
has one for its class; the automaton itself (modes, edges, guards over the signals of
``wmr_supervisor.signals``, resets of ``wmr_common.protocol``) is data and runs as it is.
:func:`unsupported` says why a scenario cannot run here (a scheme whose controller kind has no
vectorised implementation, for example).

The arithmetic of each run does not depend on the other runs of its batch, so a run gives the same
numbers in any batch. It matches the scalar runner to rounding (numpy's elementwise sin, cos, tanh
and 2x2 algebra against ``math`` and LAPACK): ``test_batch.py`` checks every step to 1e-9 m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from wmr_analysis.perturbation import NOISE_BLOCK, NOISE_CHANNELS, MeasurementNoise, Perturbation
from wmr_analysis.scenario import ScenarioConfig
from wmr_common.protocol import END_TOLERANCE, resets_hold
from wmr_controllers.controllers import HeadingController, PositionController
from wmr_dynamics_sim.model import Model
from wmr_supervisor.automaton import CORE_SIGNALS
from wmr_supervisor.signals import BASE_SIGNALS
from wmr_trajectory.geometry import _drop_straight_vertices, project_to_polyline
from wmr_trajectory.trajectories import Circle, Polyline

__all__ = ['VECTOR_KINDS', 'VECTOR_TRAJECTORIES', 'unsupported', 'BatchRunner', 'BatchResult']

TWO_PI = 2.0 * math.pi


def wrap(a):
    """``wmr_common.conventions.wrap_angle`` elementwise: (a + pi) mod 2 pi - pi."""
    return (a + math.pi) % TWO_PI - math.pi


def quaternion_yaw(yaw):
    """The yaw after the round trip through a quaternion (x = y = 0), as the messages carry it."""
    qz, qw = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
    return np.arctan2(2.0 * (qw * qz + 0.0 * 0.0), 1.0 - 2.0 * (0.0 * 0.0 + qz * qz))


# --- controllers: one vectorised implementation per kind -------------------------------------------
class _Tracking:
    """The shared pipeline of ``TrackingController`` over arrays; built from the scalar (nominal)
    core, whose gains, robot, limits and matrices it reads."""

    def __init__(self, core):
        self.core = core
        rb = core.robot
        self.r, self.b, self.c, self.d, self.md = rb.r, rb.b, rb.c, rb.d, rb.mass * rb.d
        self.kp, self.kd = core.kp, core.kd
        self.period = core.period
        self.limits = core.limits
        self.j = core.jacobian
        self.ji = core.jacobian_inv
        self.m = core.mass
        self.p = core.p
        self.jm = core.observer._jm
        self.gain = core.observer.gain
        self.compensation = core.compensation

    # observer state lives in the runner's per-run arrays: (last_wr, last_wl, ev, ew)
    def observe(self, o, dt, wr, wl, applied_r, applied_l):
        r, c = self.r, self.c
        v0, w0 = 0.5 * r * (o.wr + o.wl), c * (o.wr - o.wl)
        v1, w1 = 0.5 * r * (wr + wl), c * (wr - wl)
        cr, cl = self.coriolis(o.wr, o.wl)
        q0, q1 = applied_r - cr, applied_l - cl
        jm = self.jm
        n0 = jm[0, 0] * q0 + jm[0, 1] * q1
        n1 = jm[1, 0] * q0 + jm[1, 1] * q1
        rv = (v1 - v0) / dt - n0
        rw = (w1 - w0) / dt - n1
        o.ev = o.ev + self.gain * (rv - o.ev)
        o.ew = o.ew + self.gain * (rw - o.ew)

    def coriolis(self, wr, wl):
        r, c, md = self.r, self.c, self.md
        v = 0.5 * r * (wr + wl)
        omega = c * (wr - wl)
        f_v, f_w = -md * omega * omega, md * v * omega
        return 0.5 * r * f_v + c * f_w, 0.5 * r * f_v - c * f_w

    def outer_loop(self, e, ff0, ff1):
        return (ff0 - self.kd[0] * e[1] - self.kp[0] * e[0],
                ff1 - self.kd[1] * e[3] - self.kp[1] * e[2])

    def lyapunov(self, m, ref, e):
        p = self.p
        w = [((e[0] * p[0, j] + e[1] * p[1, j]) + e[2] * p[2, j]) + e[3] * p[3, j] for j in range(4)]
        quad = ((w[0] * e[0] + w[1] * e[1]) + w[2] * e[2]) + w[3] * e[3]
        return quad + self.internal_lyapunov(m, ref)

    def torques(self, m, ref, e, o):
        u0, u1 = self.wheel_accelerations(m, ref, e)
        j = self.j
        vd = j[0, 0] * u0 + j[0, 1] * u1
        wd = j[1, 0] * u0 + j[1, 1] * u1
        vd, wd = limit_accelerations(self.limits, m.v, m.omega, vd, wd, self.period)
        if self.compensation:
            vd, wd = vd - o.ev, wd - o.ew
        ji = self.ji
        u0 = ji[0, 0] * vd + ji[0, 1] * wd
        u1 = ji[1, 0] * vd + ji[1, 1] * wd
        wr = (m.v + self.b * m.omega) / self.r
        wl = (m.v - self.b * m.omega) / self.r
        cr, cl = self.coriolis(wr, wl)
        mm = self.m
        return (mm[0, 0] * u0 + mm[0, 1] * u1) + cr, (mm[1, 0] * u0 + mm[1, 1] * u1) + cl


class PositionBatch(_Tracking):
    """Controller 1 (``PositionController``) over arrays."""

    def errors(self, m, ref):
        d = self.d
        px, py = m.x + d * m.cos, m.y + d * m.sin
        vx = m.v * m.cos - d * m.omega * m.sin
        vy = m.v * m.sin + d * m.omega * m.cos
        return px - ref.x, vx - ref.vx, py - ref.y, vy - ref.vy

    def internal_lyapunov(self, m, ref):
        return 1.0 - np.cos(m.yaw - ref.yaw)

    def wheel_accelerations(self, m, ref, e):
        nu0, nu1 = self.outer_loop(e, ref.ax, ref.ay)
        cos, sin, d, b, c = m.cos, m.sin, self.d, self.b, self.c
        w2 = m.omega ** 2
        r0 = nu0 - (-m.v * m.omega * sin - d * w2 * cos)
        r1 = nu1 - (m.v * m.omega * cos - d * w2 * sin)
        a00, a01 = c * (b * cos - d * sin), c * (b * cos + d * sin)
        a10, a11 = c * (b * sin + d * cos), c * (b * sin - d * cos)
        det = a00 * a11 - a01 * a10
        return (a11 * r0 - a01 * r1) / det, (a00 * r1 - a10 * r0) / det


class HeadingBatch(_Tracking):
    """Controller 2 (``HeadingController``) over arrays."""

    def errors(self, m, ref):
        d, cos, sin = self.d, m.cos, m.sin
        along = (ref.x - (m.x + d * cos)) * cos + (ref.y - (m.y + d * sin)) * sin
        eta_r_dot = ref.vx * cos + ref.vy * sin
        return -along, m.v - eta_r_dot, -wrap(ref.yaw - m.yaw), m.omega - ref.yaw_rate

    def internal_lyapunov(self, m, ref):
        d = self.d
        dx = m.x + d * m.cos - ref.x
        dy = m.y + d * m.sin - ref.y
        return 0.5 * (dx * dx + dy * dy)

    def wheel_accelerations(self, m, ref, e):
        eta_r_ddot = ref.ax * m.cos + ref.ay * m.sin
        nu0, nu1 = self.outer_loop(e, eta_r_ddot, ref.yaw_accel)
        ji = self.ji
        return ji[0, 0] * nu0 + ji[0, 1] * nu1, ji[1, 0] * nu0 + ji[1, 1] * nu1


# controller kind -> (the scalar class it mirrors, its vectorised implementation)
VECTOR_KINDS = {
    'position': (PositionController, PositionBatch),
    'heading': (HeadingController, HeadingBatch),
}


def limit_accelerations(limits, v, omega, v_dot, omega_dot, period):
    """``wmr_controllers.limits.limit_accelerations`` elementwise."""
    a_max = limits.max_angular_accel
    omega_dot = np.clip(omega_dot, -a_max, a_max)
    moving = v != 0.0
    with np.errstate(divide='ignore', invalid='ignore'):
        cap = limits.max_lateral_accel / np.abs(v)
        low = np.maximum(-a_max, (-cap - omega) / period)
        high = np.minimum(a_max, (cap - omega) / period)
        band = low <= high
        braked = np.where(omega > 0.0, -a_max, a_max)
        omega_dot = np.where(moving, np.where(band, np.clip(omega_dot, low, high), braked), omega_dot)
        omega_next = omega + omega_dot * period
        v_cap = np.where(omega_next != 0.0,
                         np.minimum(limits.max_speed, limits.max_lateral_accel / np.abs(omega_next)),
                         limits.max_speed)
    v_dot = np.clip(v_dot, (-v_cap - v) / period, (v_cap - v) / period)
    return v_dot, omega_dot


# --- trajectories: one vectorised sampler per class ----------------------------------------------
class PolylineBatch:
    """``Polyline.sample`` elementwise over progress values."""

    def __init__(self, traj: Polyline):
        self.duration = traj.duration
        self.speed = traj.speed
        self.t_start = np.array(traj._t_start)
        self.xs, self.ys = np.array(traj._xs), np.array(traj._ys)
        self.ux, self.uy = np.array(traj._ux), np.array(traj._uy)
        self.headings = np.array(traj._headings)

    def sample(self, progress):
        finished = progress >= self.duration - END_TOLERANCE
        i = np.searchsorted(self.t_start, np.maximum(progress, 0.0), side='right') - 1
        along = self.speed * (progress - self.t_start[i])
        ux, uy = self.ux[i], self.uy[i]
        x = np.where(finished, self.xs[-1], self.xs[i] + along * ux)
        y = np.where(finished, self.ys[-1], self.ys[i] + along * uy)
        yaw = np.where(finished, self.headings[-1], self.headings[i])
        vx = np.where(finished, 0.0, self.speed * ux)
        vy = np.where(finished, 0.0, self.speed * uy)
        zero = np.zeros_like(progress)
        return finished, x, y, yaw, vx, vy, zero, zero, zero, zero


class CircleBatch:
    """``Circle.sample`` elementwise over progress values."""

    def __init__(self, traj: Circle):
        self.duration, self.radius, self.speed, self.rate = (traj.duration, traj.radius,
                                                             traj.speed, traj._rate)
        self.end = traj._end

    def sample(self, progress):
        finished = progress >= self.duration - END_TOLERANCE
        theta = self.rate * np.maximum(progress, 0.0)
        c, s = np.cos(theta), np.sin(theta)
        v, r, a = self.speed, self.radius, self.speed * self.rate
        f = finished
        return (f, np.where(f, self.end[0], r * s), np.where(f, self.end[1], r * (1.0 - c)),
                np.where(f, self.end[2], np.arctan2(s, c)), np.where(f, 0.0, v * c),
                np.where(f, 0.0, v * s), np.where(f, 0.0, self.rate), np.where(f, 0.0, -a * s),
                np.where(f, 0.0, a * c), np.zeros_like(progress))


VECTOR_TRAJECTORIES = {Polyline: PolylineBatch, Circle: CircleBatch}

# The signals the runner computes (wmr_supervisor.signals.BASE_SIGNALS, V.<mode>, the core's).
COMPUTED_SIGNALS = frozenset(BASE_SIGNALS) | frozenset(CORE_SIGNALS)


def unsupported(cfg: ScenarioConfig) -> str | None:
    """Why the batch runner cannot run scenario ``cfg`` (one line), or None when it can."""
    for name in cfg.automaton.controllers:
        core = cfg.controllers[name]
        kind = getattr(core, 'kind', type(core).__name__)
        entry = VECTOR_KINDS.get(kind)
        if entry is None or type(core) is not entry[0]:
            return (f"scheme {cfg.scheme}: controller '{name}' is of kind '{kind}', which has no "
                    f"vectorised implementation (vectorised kinds: {', '.join(VECTOR_KINDS)})")
    if type(cfg.trajectory) not in VECTOR_TRAJECTORIES:
        return (f"trajectory {cfg.trajectory_name}: {type(cfg.trajectory).__name__} has no "
                f"vectorised sampler (vectorised: "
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
    the transitions taken ((run, step, edge name, mlf held) per transition) and, when recorded,
    each run's per-step true pose (steps, 3: x, y, yaw of P_o) and active mode names."""

    metrics: list
    transitions: list
    steps: int
    poses: list | None = None
    modes: list | None = None
    wall_time: float = 0.0
    simulated_time: float = 0.0


class BatchRunner:
    """Runs the scenario ``cfg`` under each of ``perturbations`` together (see the module
    docstring). ValueError if :func:`unsupported` says why it cannot."""

    def __init__(self, cfg: ScenarioConfig, perturbations: Sequence[Perturbation]):
        reason = unsupported(cfg)
        if reason:
            raise ValueError(reason)
        self.cfg = cfg
        self.perturbations = list(perturbations)
        automaton = cfg.automaton
        self.mode_names = list(automaton.modes)
        self.ctrl_names = list(automaton.controllers)
        self.controllers = {name: VECTOR_KINDS[cfg.controllers[name].kind][1](cfg.controllers[name])
                            for name in self.ctrl_names}
        self.mode_ctrl = np.array([self.ctrl_names.index(automaton.modes[m].controller)
                                   for m in self.mode_names])
        # the edges in evaluation order: by source mode, then (priority, declaration order)
        self.edges = [e for m in self.mode_names for e in automaton.edges_from(m)]
        self.guard_signals = sorted({s for e in self.edges for s in e.signals})
        self.traj = VECTOR_TRAJECTORIES[type(cfg.trajectory)](cfg.trajectory)
        path = _drop_straight_vertices(np.asarray(cfg.trajectory.path(), dtype=float))
        self.seg_a = path[:-1]
        d = path[1:] - path[:-1]
        self.seg_d = d
        length2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        self.seg_inv_length2 = np.divide(1.0, length2, out=np.zeros_like(length2),
                                         where=length2 > 0.0)
        self.seg_length = np.sqrt(length2)
        self.seg_start = np.concatenate([[0.0], np.cumsum(self.seg_length)[:-1]])
        corners = [(c.x, c.y) for c in cfg.trajectory.corners()]
        self.corner_arc = (project_to_polyline(np.array(corners).reshape(-1, 2), path)[1]
                           if corners else np.zeros(0))

    # -- per-run arrays ------------------------------------------------------------------------------
    def _initial(self):
        cfg, perts = self.cfg, self.perturbations
        n = len(perts)
        r = SimpleNamespace()
        r.ids = np.arange(n)
        states = np.array([p.initial_state(cfg.plant.initial) for p in perts]).reshape(n, 7)
        r.x, r.y, r.phi = states[:, 0].copy(), states[:, 1].copy(), states[:, 2].copy()
        r.wr, r.wl = states[:, 5].copy(), states[:, 6].copy()
        params = []
        for p in perts:
            robot = p.plant_robot(cfg.plant.robot)
            friction = p.plant_friction(cfg.plant.friction)
            model = Model(robot, friction)
            on = 1.0 if friction.enabled else 0.0
            params.append((robot.r, robot.c, model._md, *model._minv, on * friction.coulomb,
                           on * friction.viscous, friction.coulomb_smoothing, p.torque_bound,
                           p.torque_delay))
        params = np.array(params, dtype=float).reshape(n, 12)
        (r.pr, r.pc, r.pmd, r.m00, r.m01, r.m10, r.m11, r.coul, r.visc, r.smooth,
         r.bound) = (params[:, i].copy() for i in range(11))
        r.delay = params[:, 11].astype(np.int64)
        self.history_length = int(r.delay.max()) + 1 if n else 1
        r.hist = np.zeros((n, self.history_length, 2))
        r.applied_r, r.applied_l = np.zeros(n), np.zeros(n)
        r.noisy = np.array([p.noisy for p in perts], dtype=bool)
        self.noise = [MeasurementNoise(p) if p.noisy else None for p in perts]
        r.noise_index = np.arange(n)
        for name in self.ctrl_names:  # observer state per controller
            for part in ('wr', 'wl', 'ev', 'ew'):
                setattr(r, f'obs_{name}_{part}', np.zeros(n))
        r.mode = np.full(n, self.mode_names.index(self.cfg.automaton.initial_mode), dtype=np.int64)
        r.entry = np.zeros(n)
        r.has_prev = np.zeros((n, len(self.mode_names)), dtype=bool)
        r.prev_end = np.zeros((n, len(self.mode_names)))
        r.switches = np.zeros(n, dtype=np.int64)
        r.mlf_violations = np.zeros(n, dtype=np.int64)
        r.progress_ns = np.zeros(n, dtype=np.int64)
        r.held = np.zeros(n, dtype=bool)
        r.held_ns = np.zeros(n, dtype=np.int64)
        r.hold_ns = np.zeros(n, dtype=np.int64)
        r.prev_ref_yaw = np.zeros(n)
        # figures, accumulated
        r.sq_err = np.zeros(n)
        r.samples = np.zeros(n, dtype=np.int64)
        r.overshoot = np.zeros((n, len(self.corner_arc)))
        r.max_speed = np.zeros(n)
        r.max_lateral = np.zeros(n)
        r.max_angular = np.zeros(n)
        r.prev_omega = np.zeros(n)
        return r

    @staticmethod
    def _take(r, keep):
        for name, value in vars(r).items():
            setattr(r, name, value[keep])

    def _noise_block(self, r):
        block = np.zeros((NOISE_BLOCK, len(NOISE_CHANNELS), len(r.ids)))
        for j, run in enumerate(r.ids):
            stream = self.noise[run]
            if stream is not None:
                block[:, :, j] = stream.block()
        return block

    # -- the loop ------------------------------------------------------------------------------------
    def run(self, max_steps: int | None = None, record: bool = False) -> BatchResult:
        """Step every run until it completes or fails (or ``max_steps``); the figures per run."""
        import time
        started = time.perf_counter()
        cfg = self.cfg
        period = cfg.period
        period_ns = round(period * 1e9)
        h = cfg.plant.period / cfg.plant.substeps
        substeps = cfg.plant.substeps
        d, tol = cfg.robot.d, cfg.scenario.goal_tolerance
        goal = cfg.trajectory.goal
        duration, settle = self.traj.duration, cfg.scenario.settle_time
        window = cfg.scenario.corner_window
        abs_tol, rel_tol = cfg.mlf_tolerances
        n_total = len(self.perturbations)
        results: list = [None] * n_total
        transitions = []
        trace = []
        r = self._initial()
        block = None
        k = 0
        simulated = 0.0
        while len(r.ids) and (max_steps is None or k < max_steps):
            n = len(r.ids)
            stamp = k * period_ns * 1e-9
            # 1. the measurement: the plant's true state as /odom carries it, plus noise
            yaw_true = quaternion_yaw(r.phi)
            v_true = 0.5 * r.pr * (r.wr + r.wl)
            w_true = r.pc * (r.wr - r.wl)
            if k % NOISE_BLOCK == 0 and r.noisy.any():
                block = self._noise_block(r)
                r.noise_index = np.arange(n)
            if r.noisy.any():
                nz = block[k % NOISE_BLOCK][:, r.noise_index]
                m = SimpleNamespace(x=r.x + nz[0], y=r.y + nz[1], yaw=yaw_true + nz[2],
                                    v=v_true + nz[3], omega=w_true + nz[4])
                wr_m, wl_m = r.wr + nz[5], r.wl + nz[6]
            else:
                m = SimpleNamespace(x=r.x, y=r.y, yaw=yaw_true, v=v_true, omega=w_true)
                wr_m, wl_m = r.wr, r.wl
            m.cos, m.sin = np.cos(m.yaw), np.sin(m.yaw)
            # 2. the reference at the run's progress, as /reference carries it
            progress = r.progress_ns * 1e-9
            finished, rx, ry, ryaw, rvx, rvy, ryr, rax, ray, rya = self.traj.sample(progress)
            held = r.held
            ref = SimpleNamespace(
                x=rx, y=ry, yaw=quaternion_yaw(ryaw), vx=np.where(held, 0.0, rvx),
                vy=np.where(held, 0.0, rvy), yaw_rate=np.where(held, 0.0, ryr),
                ax=np.where(held, 0.0, rax), ay=np.where(held, 0.0, ray),
                yaw_accel=np.where(held, 0.0, rya))
            # 3. observers, errors, Lyapunov functions, torques
            V_ctrl, tau_r, tau_l = [], np.zeros(n), np.zeros(n)
            ctrl_of_run = self.mode_ctrl[r.mode]
            for j, name in enumerate(self.ctrl_names):
                core = self.controllers[name]
                o = SimpleNamespace(wr=getattr(r, f'obs_{name}_wr'), wl=getattr(r, f'obs_{name}_wl'),
                                    ev=getattr(r, f'obs_{name}_ev'), ew=getattr(r, f'obs_{name}_ew'))
                if k > 0:
                    core.observe(o, stamp - (k - 1) * period_ns * 1e-9, wr_m, wl_m, r.applied_r,
                                 r.applied_l)
                setattr(r, f'obs_{name}_wr', wr_m)
                setattr(r, f'obs_{name}_wl', wl_m)
                setattr(r, f'obs_{name}_ev', o.ev)
                setattr(r, f'obs_{name}_ew', o.ew)
                e = core.errors(m, ref)
                V_ctrl.append(core.lyapunov(m, ref, e))
                mine = ctrl_of_run == j
                if mine.any():
                    tr, tl = core.torques(m, ref, e, o)
                    tau_r = np.where(mine, tr, tau_r)
                    tau_l = np.where(mine, tl, tau_l)
            # 4. signals, guards, MLF, transitions, resets
            V_modes = np.array([V_ctrl[c] for c in self.mode_ctrl]).reshape(len(self.mode_names), n)
            rows = np.arange(n)
            v_end = V_modes[r.mode, rows]
            signals = {f'V.{name}': V_modes[i] for i, name in enumerate(self.mode_names)}
            needed = set(self.guard_signals)
            if needed & {'heading_error', 'abs_heading_error'}:
                signals['heading_error'] = wrap(ref.yaw - m.yaw)
                signals['abs_heading_error'] = np.abs(signals['heading_error'])
            if 'reference_heading_rate' in needed:
                rate = np.abs(ref.yaw_rate)
                if k > 0:
                    rate = np.maximum(rate, np.abs(wrap(ref.yaw - r.prev_ref_yaw)) / period)
                signals['reference_heading_rate'] = rate
            r.prev_ref_yaw = ref.yaw
            if 'abs_heading_rate' in needed:
                signals['abs_heading_rate'] = np.abs(m.omega)
            if 'speed' in needed:
                signals['speed'] = np.abs(m.v)
            if 'position_error' in needed:
                signals['position_error'] = np.hypot(m.x + d * m.cos - ref.x,
                                                     m.y + d * m.sin - ref.y)
            if 'reference_held' in needed:
                signals['reference_held'] = held.astype(float)
            prev = r.prev_end[rows, r.mode]
            mlf = ~r.has_prev[rows, r.mode] | (v_end <= prev + abs_tol + rel_tol * np.abs(prev))
            signals['V'] = v_end
            signals['time_in_mode'] = stamp - r.entry
            signals['mlf'] = mlf.astype(float)
            fired = np.full(n, -1)
            for index, edge in enumerate(self.edges):
                cand = (r.mode == self.mode_names.index(edge.source)) & (fired < 0)
                if not cand.any():
                    continue
                for pred in edge.guard:
                    x = signals[pred.signal]
                    with np.errstate(invalid='ignore'):
                        ok = (x != 0.0) if pred.op is None else _OPS[pred.op](x, pred.value)
                    cand &= ok & ~np.isnan(x)
                fired[cand] = index
            new_mode = r.mode.copy()
            new_held = held.copy()
            for index in np.unique(fired[fired >= 0]):
                edge = self.edges[index]
                who = fired == index
                src = self.mode_names.index(edge.source)
                r.prev_end[who, src] = v_end[who]
                r.has_prev[who, src] = True
                new_mode[who] = self.mode_names.index(edge.target)
                r.entry = np.where(who, stamp + period, r.entry)
                r.switches += who
                r.mlf_violations += who & ~mlf
                new_held = np.where(who, np.where(held, resets_hold(edge.reset, True),
                                                  resets_hold(edge.reset, False)), new_held)
                for run, ok in zip(r.ids[who], mlf[who]):
                    transitions.append((int(run), k, edge.name, bool(ok)))
            if record:
                trace.append((r.ids, r.x, r.y, yaw_true, r.mode))
            # 5. the figures of this step (true state)
            cos_t, sin_t = np.cos(yaw_true), np.sin(yaw_true)
            px, py = r.x + d * cos_t, r.y + d * sin_t
            dist, arc = self._closest(px, py)
            r.sq_err += dist * dist
            r.samples += 1
            if len(self.corner_arc):
                inside = np.abs(arc[:, None] - self.corner_arc[None, :]) <= window
                r.overshoot = np.where(inside, np.maximum(r.overshoot, dist[:, None]), r.overshoot)
            r.max_speed = np.maximum(r.max_speed, np.abs(v_true))
            r.max_lateral = np.maximum(r.max_lateral, np.abs(v_true * w_true))
            if k > 0:
                r.max_angular = np.maximum(r.max_angular, np.abs(w_true - r.prev_omega) / period)
            r.prev_omega = w_true
            r.mode, r.held = new_mode, new_held
            # 6. completion, failure
            complete = finished & (np.hypot(px - goal[0], py - goal[1]) <= tol)
            failed = ~complete & ((stamp > duration + r.held_ns * 1e-9 + settle)
                                  | (r.hold_ns * 1e-9 > settle))
            last = max_steps is not None and k + 1 >= max_steps
            done = complete | failed | last
            simulated += n * period
            if done.any():
                for j in np.flatnonzero(done):
                    results[r.ids[j]] = self._figures(r, j, bool(complete[j]), stamp)
                keep = ~done
                self._take(r, keep)
                tau_r, tau_l = tau_r[keep], tau_l[keep]
                if not len(r.ids):
                    break
            # 7. the torque channel and the plant
            slot = k % self.history_length
            r.hist[:, slot, 0], r.hist[:, slot, 1] = tau_r, tau_l
            src = (k - r.delay) % self.history_length
            rows = np.arange(len(r.ids))
            ar, al = r.hist[rows, src, 0], r.hist[rows, src, 1]
            ar = np.minimum(np.maximum(ar, -r.bound), r.bound)
            al = np.minimum(np.maximum(al, -r.bound), r.bound)
            r.applied_r, r.applied_l = ar, al
            for _ in range(substeps):
                self._rk4(r, ar, al, h)
            adv = ~r.held
            r.progress_ns = np.where(adv, r.progress_ns + period_ns, r.progress_ns)
            r.held_ns = np.where(adv, r.held_ns, r.held_ns + period_ns)
            r.hold_ns = np.where(adv, 0, r.hold_ns + period_ns)
            k += 1
        result = BatchResult(results, transitions, k, None, None,
                             time.perf_counter() - started, simulated)
        if record:
            ids = np.concatenate([t[0] for t in trace])
            columns = [np.concatenate([t[i] for t in trace]) for i in range(1, 5)]
            order = np.argsort(ids, kind='stable')  # by run, then by step
            bounds = np.searchsorted(ids[order], np.arange(n_total + 1))
            pose = np.column_stack(columns[:3])[order]
            mode = columns[3][order]
            result.poses = [pose[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
            result.modes = [[self.mode_names[q] for q in mode[a:b]]
                            for a, b in zip(bounds[:-1], bounds[1:])]
        return result

    def _closest(self, px, py):
        """Distance of each P_c to the path and the arc length of its closest point
        (``wmr_trajectory.geometry._closest_points``, elementwise)."""
        a, dd = self.seg_a, self.seg_d
        wx = px[:, None] - a[:, 0]
        wy = py[:, None] - a[:, 1]
        t = wx * dd[:, 0]
        t += wy * dd[:, 1]
        t *= self.seg_inv_length2
        np.clip(t, 0.0, 1.0, out=t)
        wx -= t * dd[:, 0]
        wy -= t * dd[:, 1]
        wx *= wx
        wy *= wy
        wx += wy
        best = np.argmin(wx, axis=1)
        rows = np.arange(len(px))
        return (np.sqrt(wx[rows, best]),
                self.seg_start[best] + t[rows, best] * self.seg_length[best])

    @staticmethod
    def _rk4(r, tau_r, tau_l, h):
        def deriv(phi, wr, wl):
            v = 0.5 * r.pr * (wr + wl)
            omega = r.pc * (wr - wl)
            f_v, f_w = -r.pmd * omega * omega, r.pmd * v * omega
            c_r = 0.5 * r.pr * f_v + r.pc * f_w
            c_l = 0.5 * r.pr * f_v - r.pc * f_w
            rhs_r = tau_r + -(r.coul * np.tanh(wr / r.smooth) + r.visc * wr) - c_r
            rhs_l = tau_l + -(r.coul * np.tanh(wl / r.smooth) + r.visc * wl) - c_l
            return (v * np.cos(phi), v * np.sin(phi), omega, r.m00 * rhs_r + r.m01 * rhs_l,
                    r.m10 * rhs_r + r.m11 * rhs_l)

        s = (r.x, r.y, r.phi, r.wr, r.wl)
        k1 = deriv(s[2], s[3], s[4])
        s2 = [a + 0.5 * h * q for a, q in zip(s, k1)]
        k2 = deriv(s2[2], s2[3], s2[4])
        s3 = [a + 0.5 * h * q for a, q in zip(s, k2)]
        k3 = deriv(s3[2], s3[3], s3[4])
        s4 = [a + h * q for a, q in zip(s, k3)]
        k4 = deriv(s4[2], s4[3], s4[4])
        r.x, r.y, r.phi, r.wr, r.wl = (a + h / 6.0 * (p + 2.0 * q + 2.0 * u + w)
                                       for a, p, q, u, w in zip(s, k1, k2, k3, k4))

    def _figures(self, r, j, complete: bool, stamp: float) -> dict:
        cfg = self.cfg
        completion = stamp if complete else None
        overshoots = [float(v) for v in r.overshoot[j]]
        return {
            'trajectory': cfg.trajectory_name,
            'scheme': cfg.scheme,
            'completed': complete,
            'completion_time_s': completion,
            'average_speed_mps': (cfg.trajectory.length / completion) if completion else None,
            'max_corner_overshoot_m': max(overshoots) if overshoots else 0.0,
            'rms_path_error_m': float(math.sqrt(r.sq_err[j] / r.samples[j])),
            'switch_count': int(r.switches[j]),
            'mlf_condition_held': bool(r.mlf_violations[j] == 0),
            'mlf_violations': int(r.mlf_violations[j]),
            'max_speed_mps': float(r.max_speed[j]),
            'max_lateral_accel_mps2': float(r.max_lateral[j]),
            'max_angular_accel_radps2': float(r.max_angular[j]),
            'corner_overshoots_m': overshoots,
            'simulated_time_s': stamp,
        }


_OPS = {'<': np.less, '<=': np.less_equal, '>': np.greater, '>=': np.greater_equal,
        '==': np.equal, '!=': np.not_equal}

"""The compiled step of the batch runner (numba, no rclpy): :func:`advance` moves runs of a batch on
by up to one block of steps, each run on its own, doing at every step what one iteration of the
scalar offline runner (``wmr_scenario.offline_runner.simulate``) does, in the same order and with
the same arithmetic (``wmr_robustness.batch`` describes the step and packs the arrays). The model
and the controllers are not written here: their compiled rules (``wmr_common.numeric``,
``wmr_controllers.core``) are the ones the scalar runner and the nodes call.

Everything is plain float64 / int64 arrays, one row per run, whose columns are named by the
constants below (a controller's row and its observer's state are ``wmr_controllers.core``'s); a
controller kind, a trajectory class and a guard operator are small integer codes.
"""
from __future__ import annotations

import math

import numpy as np

from wmr_common.numeric import PP_C, PP_R, clip, compiled, integrate, jit
from wmr_common.numeric import PP_SIZE as PLANT_SIZE
from wmr_common.protocol import advance_progress, rate_slope, reference_finished, run_failed
from wmr_controllers.core import (M_OMEGA, M_V, M_X, M_Y, M_YAW, R_X, R_Y, R_YAW,
                                  R_YAW_RATE, heading_control, observe, position_control)
from wmr_supervisor.guards import (BASE_SIGNAL_NAMES, base_signals, corner_times, mlf_holds,
                                   predicate)
from wmr_supervisor.signals import CORNER_SIGNALS
from wmr_trajectory.trajectories import circle_sample, polyline_sample, reference_at_fields

# the rules whose Python callers do not load numba, compiled from their one source
ADVANCE_PROGRESS = compiled(advance_progress)
REFERENCE_FINISHED = compiled(reference_finished)
RUN_FAILED = compiled(run_failed)
POLYLINE_SAMPLE = compiled(polyline_sample)
CIRCLE_SAMPLE = compiled(circle_sample)
REFERENCE_AT_FIELDS = compiled(reference_at_fields)
RATE_SLOPE = compiled(rate_slope)

# controller kinds
POSITION, HEADING = 0, 1
# trajectory classes
POLYLINE, CIRCLE = 0, 1

# a run's plant: the model's row (wmr_common.numeric.PP_*), then the torque bound
PP_BOUND = PLANT_SIZE
PP_SIZE = PLANT_SIZE + 1

# a run's float state: plant, applied torques, mode entry, previous reference yaw and omega, the
# figures accumulated, the stamp of its last step, the progress rate and the corner rate (NaN:
# none, the full rate), the measured twist's maxima and previous omega
(S_X, S_Y, S_PHI, S_WR, S_WL, S_AR, S_AL, S_ENTRY, S_PREV_REF_YAW, S_PREV_OMEGA, S_SQ_ERR,
 S_MAX_SPEED, S_MAX_LAT, S_MAX_ANG, S_STAMP, S_RATE, S_CORNER_RATE, S_MAX_SPEED_M, S_MAX_LAT_M,
 S_MAX_ANG_M, S_PREV_OMEGA_M) = range(21)
S_SIZE = 21
# a run's integer state: steps done, mode, held, progress / held / current-hold / lost time [ns]
# (wmr_common.protocol.ReferenceProgress), switches, MLF violations, torque delay, whether it is
# noisy, status
(I_K, I_MODE, I_HELD, I_PROGRESS, I_HELD_NS, I_HOLD_NS, I_LOST_NS, I_SWITCHES, I_MLF_VIOL,
 I_DELAY, I_NOISY, I_STATUS) = range(12)
I_SIZE = 12
RUNNING, COMPLETE, FAILED, STOPPED = 0, 1, 2, 3

# the scenario's constants
(SC_PERIOD, SC_H, SC_D, SC_GOAL_X, SC_GOAL_Y, SC_TOL, SC_DURATION, SC_SETTLE, SC_WINDOW,
 SC_ABS_TOL, SC_REL_TOL, SC_REST_SPEED, SC_REST_RATE, SC_ALPHA, SC_RATE_CHANGE) = range(15)
SC_SIZE = 15

# the signals the kernel computes, by index; V.<mode> of mode q follows at SIG_V_MODE + q
SIGNAL_NAMES = BASE_SIGNAL_NAMES + CORNER_SIGNALS + ('V', 'time_in_mode', 'mlf')
SIG_TIME_TO_TURN, SIG_TIME_PAST_TURN, SIG_V, SIG_TIME_IN_MODE, SIG_MLF = range(
    len(BASE_SIGNAL_NAMES), len(SIGNAL_NAMES))
SIG_V_MODE = len(SIGNAL_NAMES)


@jit
def quaternion_yaw(yaw):
    """The yaw after the round trip through a quaternion (x = y = 0), as the messages carry it."""
    qz, qw = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return math.atan2(2.0 * (qw * qz + 0.0 * 0.0), 1.0 - 2.0 * (0.0 * 0.0 + qz * qz))


# --- trajectories -------------------------------------------------------------------------------
@jit
def sample(kind, tp, table, progress):
    """``Trajectory.sample(progress)``: its 9 fields. ``tp`` holds the duration and the end pose
    (x, y, yaw), then for a Polyline its speed (``table``: its ``segment_table``), for a Circle its
    radius, speed and rate."""
    if kind == POLYLINE:
        return POLYLINE_SAMPLE(table, tp[1], tp[2], tp[3], tp[4], tp[0], progress)
    return CIRCLE_SAMPLE(tp[4], tp[5], tp[6], tp[1], tp[2], tp[3], tp[0], progress)


@jit
def reference(kind, tp, table, corners, progress, held, rate, rate_dot, corner_rate, alpha):
    """``wmr_trajectory.trajectories.reference_at``: finished, then the 9 fields (before the
    yaw's round trip through a quaternion). ``corner_rate`` NaN: none."""
    finished = REFERENCE_FINISHED(progress, tp[0])
    fields = REFERENCE_AT_FIELDS(sample(kind, tp, table, progress), corners, progress, finished,
                                 held, rate, rate_dot, corner_rate, alpha)
    return finished, fields


@jit
def closest(seg, px, py):
    """Distance of P_c to the path and the arc length of its closest point
    (``wmr_trajectory.geometry._closest_points``); ``seg``: rows ax, ay, dx, dy, 1/length^2,
    length, start arc of each segment."""
    best, best_d2, best_t = 0, math.inf, 0.0
    for j in range(seg.shape[1]):
        dx, dy = seg[2, j], seg[3, j]
        wx, wy = px - seg[0, j], py - seg[1, j]
        t = clip((wx * dx + wy * dy) * seg[4, j], 0.0, 1.0)
        wx -= t * dx
        wy -= t * dy
        d2 = wx * wx + wy * wy
        if d2 < best_d2:
            best, best_d2, best_t = j, d2, t
    return math.sqrt(best_d2), seg[6, best] + best_t * seg[5, best]


@jit
def control(kind, cp, o, cs, path, stamp, m, ref, active):
    """The controller of ``kind``: its V, and its torques when ``active`` (else zeros); ``cs`` is
    the run's state row of that controller and ``path`` the path table, which only a compiled
    step with a state reads (``wmr_controllers.interface``). The kernel of a scheme with kinds of
    other packages is this file's text with this function replaced by one that also calls their
    compiled steps (``wmr_robustness.kernels``)."""
    if kind == POSITION:
        return position_control(cp, o, m, ref, active)
    return heading_control(cp, o, m, ref, active)


# --- the automaton --------------------------------------------------------------------------------
@jit
def first_edge(mode, sig, edge_first, pred_first, pred_signal, pred_op, pred_value):
    """The first edge leaving ``mode`` (edges sorted by mode, then priority) whose guard holds, or
    -1."""
    for edge in range(edge_first[mode], edge_first[mode + 1]):
        holds = True
        for q in range(pred_first[edge], pred_first[edge + 1]):
            if not predicate(pred_op[q], sig[pred_signal[q]], pred_value[q]):
                holds = False
                break
        if holds:
            return edge
    return -1


# --- the step -------------------------------------------------------------------------------------
@jit
def advance(runs, k0, k_end, max_steps, fs, ist, obs, has_prev, prev_end, overshoot, hist, plant,
            noise, ctrl_kind, ctrl_p, ctrl_state, path, mode_ctrl, edge_first, edge_target, edge_hold, pred_first,
            pred_signal, pred_op, pred_value, edge_sets_rate, edge_rate, traj_kind, traj_p,
            traj_table, traj_corners, turn_starts, turn_ends, seg, corner_arc, sc, period_ns,
            substeps, tx, trace, trace_mode):
    """Step each run ``runs[j]`` (a row of the state arrays) from its step ``ist[run, I_K]`` until
    step ``k_end`` (exclusive), or until it completes, fails or reaches ``max_steps`` (-1: none),
    or until the transition buffer ``tx`` (rows: run, step, edge, mlf held) is full.

    ``noise[j]`` is the run's measurement noise for steps k0 .. k0 + len - 1 (zeros if not
    noisy); unless ``trace`` is empty, ``trace[j, k - k0]`` receives the true pose (x, y, yaw) and
    ``trace_mode[j, k - k0]`` the mode of each step. Returns the number of transitions in ``tx``."""
    period, h, d = sc[SC_PERIOD], sc[SC_H], sc[SC_D]
    n_ctrl, n_modes = ctrl_kind.size, mode_ctrl.size
    v_ctrl = np.empty(n_ctrl)
    sig = np.empty(SIG_V_MODE + n_modes)
    history = hist.shape[1]
    record = trace.shape[1] > 0
    n_tx = 0
    for j in range(runs.size):
        run = runs[j]
        f, it, pp = fs[run], ist[run], plant[run]
        k = it[I_K]
        while it[I_STATUS] == RUNNING and k < k_end and n_tx < tx.shape[0]:
            stamp = k * period_ns * 1e-9
            mode, held = it[I_MODE], it[I_HELD] != 0
            # 1. the measurement: the plant's true state as /odom carries it, plus noise
            yaw_true = quaternion_yaw(f[S_PHI])
            cos_t, sin_t = math.cos(yaw_true), math.sin(yaw_true)
            v_true = 0.5 * pp[PP_R] * (f[S_WR] + f[S_WL])
            w_true = pp[PP_C] * (f[S_WR] - f[S_WL])
            if it[I_NOISY]:
                nz = noise[j, k - k0]
                m_yaw = yaw_true + nz[2]
                m = (f[S_X] + nz[0], f[S_Y] + nz[1], m_yaw, v_true + nz[3], w_true + nz[4],
                     math.cos(m_yaw), math.sin(m_yaw))
                wr_m, wl_m = f[S_WR] + nz[5], f[S_WL] + nz[6]
            else:
                m = (f[S_X], f[S_Y], yaw_true, v_true, w_true, cos_t, sin_t)
                wr_m, wl_m = f[S_WR], f[S_WL]
            # 2. the reference at the run's progress and rate, as /reference carries it
            progress = it[I_PROGRESS] * 1e-9
            corner_rate = f[S_CORNER_RATE]
            target = 1.0 if math.isnan(corner_rate) else corner_rate
            rate_dot = RATE_SLOPE(f[S_RATE], target, sc[SC_RATE_CHANGE])
            finished, r = reference(traj_kind, traj_p, traj_table, traj_corners, progress, held,
                                    f[S_RATE], rate_dot, corner_rate, sc[SC_ALPHA])
            ref = (r[0], r[1], quaternion_yaw(r[2]), r[3], r[4], r[5], r[6], r[7], r[8])
            # 3. observers, Lyapunov functions, the active controller's torques
            active = mode_ctrl[mode]
            tau_r = tau_l = 0.0
            for c in range(n_ctrl):
                o = obs[run, c]
                observe(ctrl_p[c], o, stamp, wr_m, wl_m, f[S_AR], f[S_AL])
                v_ctrl[c], tr, tl = control(ctrl_kind[c], ctrl_p[c], o, ctrl_state[run, c], path,
                                            stamp, m, ref, c == active)
                if c == active:
                    tau_r, tau_l = tr, tl
            # 4. signals, guards, MLF, transitions, resets
            for q in range(n_modes):
                sig[SIG_V_MODE + q] = v_ctrl[mode_ctrl[q]]
            base = base_signals(d, period, k > 0, f[S_PREV_REF_YAW], m[M_X], m[M_Y], m[M_YAW],
                                m[M_V], m[M_OMEGA], ref[R_X], ref[R_Y], ref[R_YAW],
                                ref[R_YAW_RATE], held)
            for q in range(len(base)):
                sig[q] = base[q]
            sig[SIG_TIME_TO_TURN], sig[SIG_TIME_PAST_TURN] = corner_times(turn_starts, turn_ends,
                                                                          progress, target)
            f[S_PREV_REF_YAW] = ref[R_YAW]
            v_end = sig[SIG_V_MODE + mode]
            prev = prev_end[run, mode]
            mlf = mlf_holds(has_prev[run, mode], v_end, prev, sc[SC_ABS_TOL], sc[SC_REL_TOL])
            sig[SIG_V] = v_end
            sig[SIG_TIME_IN_MODE] = stamp - f[S_ENTRY]
            sig[SIG_MLF] = 1.0 if mlf else 0.0
            edge = first_edge(mode, sig, edge_first, pred_first, pred_signal, pred_op, pred_value)
            if edge >= 0:
                prev_end[run, mode] = v_end
                has_prev[run, mode] = True
                it[I_MODE] = edge_target[edge]
                f[S_ENTRY] = stamp + period
                it[I_SWITCHES] += 1
                if not mlf:
                    it[I_MLF_VIOL] += 1
                it[I_HELD] = edge_hold[edge, it[I_HELD]]
                if edge_sets_rate[edge]:
                    f[S_CORNER_RATE] = edge_rate[edge]
                tx[n_tx, 0], tx[n_tx, 1], tx[n_tx, 2], tx[n_tx, 3] = run, k, edge, mlf
                n_tx += 1
            if record:
                trace[j, k - k0, 0], trace[j, k - k0, 1] = f[S_X], f[S_Y]
                trace[j, k - k0, 2] = yaw_true
                trace_mode[j, k - k0] = mode
            # 5. the figures of this step: the true state's ...
            px, py = f[S_X] + d * cos_t, f[S_Y] + d * sin_t
            dist, arc = closest(seg, px, py)
            f[S_SQ_ERR] += dist * dist
            for q in range(corner_arc.size):
                if abs(arc - corner_arc[q]) <= sc[SC_WINDOW]:
                    overshoot[run, q] = max(overshoot[run, q], dist)
            f[S_MAX_SPEED] = max(f[S_MAX_SPEED], abs(v_true))
            f[S_MAX_LAT] = max(f[S_MAX_LAT], abs(v_true * w_true))
            if k > 0:
                f[S_MAX_ANG] = max(f[S_MAX_ANG], abs(w_true - f[S_PREV_OMEGA]) / period)
            f[S_PREV_OMEGA] = w_true
            # ... and as the measurement (noise included) shows it
            f[S_MAX_SPEED_M] = max(f[S_MAX_SPEED_M], abs(m[M_V]))
            f[S_MAX_LAT_M] = max(f[S_MAX_LAT_M], abs(m[M_V] * m[M_OMEGA]))
            if k > 0:
                f[S_MAX_ANG_M] = max(f[S_MAX_ANG_M], abs(m[M_OMEGA] - f[S_PREV_OMEGA_M]) / period)
            f[S_PREV_OMEGA_M] = m[M_OMEGA]
            # 6. completion (at rest at the goal: wmr_common.protocol.run_complete, on the true
            # state as the offline runner), failure (np.hypot: the C library's, as numba's math.hypot)
            complete = (finished
                        and math.hypot(px - sc[SC_GOAL_X], py - sc[SC_GOAL_Y]) <= sc[SC_TOL]
                        and abs(v_true) < sc[SC_REST_SPEED] and abs(w_true) < sc[SC_REST_RATE])
            failed = not complete and RUN_FAILED(stamp, sc[SC_DURATION], it[I_LOST_NS] * 1e-9,
                                                 it[I_HOLD_NS] * 1e-9, sc[SC_SETTLE])
            if complete or failed or k + 1 == max_steps:
                it[I_STATUS] = COMPLETE if complete else FAILED if failed else STOPPED
                f[S_STAMP] = stamp
                k += 1
                break
            # 7. the torque channel and the plant
            slot = k % history
            hist[run, slot, 0], hist[run, slot, 1] = tau_r, tau_l
            src = (k - it[I_DELAY]) % history
            bound = pp[PP_BOUND]
            ar = min(max(hist[run, src, 0], -bound), bound)
            al = min(max(hist[run, src, 1], -bound), bound)
            f[S_AR], f[S_AL] = ar, al
            # the wheel angles (not kept here) do not enter the other components
            s = integrate(pp, (f[S_X], f[S_Y], f[S_PHI], 0.0, 0.0, f[S_WR], f[S_WL]), ar, al, h,
                          substeps)
            f[S_X], f[S_Y], f[S_PHI], f[S_WR], f[S_WL] = s[0], s[1], s[2], s[5], s[6]
            corner_rate = f[S_CORNER_RATE]  # the resets of this step act from the next one
            (it[I_PROGRESS], it[I_HELD_NS], it[I_HOLD_NS], it[I_LOST_NS],
             f[S_RATE]) = ADVANCE_PROGRESS(it[I_HELD] != 0, it[I_PROGRESS], it[I_HELD_NS],
                                           it[I_HOLD_NS], it[I_LOST_NS], f[S_RATE],
                                           1.0 if math.isnan(corner_rate) else corner_rate,
                                           sc[SC_RATE_CHANGE], period_ns)
            k += 1
        it[I_K] = k
    return n_tx

"""A recorded bag turned into the per-step record the metrics and figures use (:class:`RunData`).

Read without the graph running: ``/odom`` (pose and twist of P_o), ``/reference`` (reference point
and progress), ``/reference_path`` (the path, its goal and duration), ``/reference_events``
(corners), ``/wheel_states`` (torques applied) and ``/supervisor/state`` (mode, V_i, transitions).
Every float is read as the float64 the nodes published, through the same conversions as the nodes,
so the figures of a lockstep bag equal those of the offline run of the same scenario.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import yaml

from wmr_common.conventions import quaternion_to_yaw

from .bag_reader import BagReadError, iter_messages
from .metrics import RunData

TOPICS = ('/odom', '/reference', '/reference_path', '/reference_events', '/wheel_states',
          '/supervisor/state')


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _value(text: str):
    if text in ('true', 'false'):
        return text == 'true'
    if text == 'none':
        return None
    try:
        return float(text)
    except ValueError:
        return text


def scenario_labels(bag_dir: str) -> dict[str, Any]:
    """``trajectory`` and ``scheme`` of the run, from ``scenario.yaml`` beside the bag
    (written by scripts/run_scenario.sh), or empty."""
    path = os.path.join(os.path.dirname(os.path.abspath(bag_dir.rstrip('/'))), 'scenario.yaml')
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError:
        return {}
    labels = {}
    for line in text.splitlines():  # "# scenario: trajectory=dense scheme=1"
        if line.startswith('# scenario:'):
            for item in line.split(':', 1)[1].split():
                key, _, value = item.partition('=')
                labels[key] = int(value) if value.isdigit() else value
    try:
        doc = yaml.safe_load(text) or {}
        name = doc['trajectory_generator']['ros__parameters']['trajectory']
        labels.setdefault('trajectory', name)
    except (KeyError, TypeError, yaml.YAMLError):
        pass
    return labels


def load_run(bag: str, d: float, trajectory: str | None = None, scheme: Any = None) -> RunData:
    """The :class:`RunData` of a bag. ``d`` is the robot's P_o-P_c offset (robot.d)."""
    odom, ref, states, torque = {}, {}, {}, {}
    path, corners = None, {}
    for msg in iter_messages(bag, TOPICS, log_time_order=False):
        m = msg.message
        if msg.topic == '/odom':
            p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
            odom[_ns(m.header.stamp)] = (p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w),
                                         tw.linear.x, tw.angular.z)
        elif msg.topic == '/reference':
            point = m.points[0]
            tr = point.transforms[0].translation
            progress = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
            ref[_ns(m.header.stamp)] = (tr.x, tr.y, progress)
        elif msg.topic == '/reference_path':
            path = m
        elif msg.topic == '/reference_events':
            for status in m.status:
                if status.name == 'corner':
                    v = {kv.key: _value(kv.value) for kv in status.values}
                    corners[int(v['index'])] = (v['x'], v['y'])
        elif msg.topic == '/wheel_states':
            effort = dict(zip(m.name, m.effort)) if len(m.effort) == len(m.name) else {}
            torque[_ns(m.header.stamp)] = (effort.get('right_wheel_joint', math.nan),
                                           effort.get('left_wheel_joint', math.nan))
        elif msg.topic == '/supervisor/state':
            for status in m.status:
                if status.name == 'supervisor':
                    level = status.level
                    level = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
                    states[_ns(m.header.stamp)] = (level, status.message,
                                                   {kv.key: kv.value for kv in status.values})
    if path is None or not path.poses:
        raise BagReadError(f"'{bag}' has no /reference_path: not a run of this graph")
    stamps = sorted(set(odom) & set(ref))
    if len(stamps) < 2:
        raise BagReadError(f"'{bag}' holds fewer than two steps with both /odom and /reference")
    period = (stamps[1] - stamps[0]) * 1e-9
    o = np.array([odom[s] for s in stamps])
    r = np.array([ref[s] for s in stamps])
    tau = np.array([torque.get(stamps[i + 1], (math.nan, math.nan)) if i + 1 < len(stamps)
                    else (math.nan, math.nan) for i in range(len(stamps))])

    modes, lyapunov, transitions, faults = [], {}, [], []
    mode_names = []
    for s in stamps:
        level, message, values = states.get(s, (None, '', {}))
        modes.append(values.get('mode', ''))
        for key in values:
            if key.startswith('V.') and key[2:] not in mode_names:
                mode_names.append(key[2:])
        if level is not None and level >= 2:
            faults.append({'stamp': s * 1e-9, 'message': message})
    for name in mode_names:
        lyapunov[name] = np.array([float(states.get(s, (0, '', {}))[2].get(f'V.{name}', 'nan'))
                                   for s in stamps])
    for s in sorted(states):
        values = states[s][2]
        if values.get('transition.edge'):
            prev = values.get('mlf.v_prev_end', 'none')
            transitions.append({
                'stamp': s * 1e-9, 'source': values.get('transition.source'),
                'target': values.get('transition.target'), 'edge': values.get('transition.edge'),
                'guard': [g for g in values.get('transition.guard', '').split('; ') if g],
                'v_end': float(values.get('mlf.v_end', 'nan')),
                'v_prev_end': None if prev == 'none' else float(prev),
                'mlf_held': values.get('mlf.held') == 'true'})

    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses])
    last = path.poses[-1].header.stamp
    labels = scenario_labels(bag)
    if len(mode_names) > 1:
        labels.setdefault('scheme', 1)
    return RunData(
        trajectory=trajectory or labels.get('trajectory', 'unknown'),
        scheme=scheme if scheme is not None else labels.get('scheme', 2 if len(mode_names) == 1 else 0),
        period=period, d=d, t=np.array(stamps) * 1e-9, x=o[:, 0], y=o[:, 1], yaw=o[:, 2], v=o[:, 3],
        omega=o[:, 4], ref=r[:, :2], progress=r[:, 2], mode=modes, lyapunov=lyapunov, tau=tau,
        transitions=transitions, path=xy, corners=[corners[i] for i in sorted(corners)],
        goal=(float(xy[-1, 0]), float(xy[-1, 1])),
        length=float(np.sum(np.hypot(*np.diff(xy, axis=0).T))), duration=last.sec + last.nanosec * 1e-9,
        faults=faults)

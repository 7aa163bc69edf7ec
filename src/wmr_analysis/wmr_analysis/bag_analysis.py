"""A recorded bag turned into the per-step record the metrics and figures use (:class:`RunData`).

Read without the graph running: ``/odom`` (pose and twist of P_o), ``/reference`` (reference point
and progress), ``/reference_path`` (the path, its goal and duration), ``/reference_events``
(corners; the path's exact length from ``end``, else the sum of the path's chords),
``/wheel_states`` (torques applied) and ``/supervisor/state`` (mode, V_i, transitions).
Every float is read as the float64 the nodes published, through the same conversions as the nodes,
so the figures of a lockstep bag equal those of the offline run of the same scenario.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from wmr_bag.errors import BagReadError
from wmr_bag.reader import deserialize, iter_raw
from wmr_bag.reader import topics as bag_topics
from wmr_common.params import ConfigError, load_parameter_files
from wmr_common.codec import (CodecError, decode_events, decode_odom, decode_reference,
                              decode_supervisor_state, decode_wheel_states, leading_stamp_ns,
                              stamp_seconds)

from .metrics import RunData

# The graph's topics the analysis reads, relative to the graph's namespace.
TOPICS = ('odom', 'reference', 'reference_path', 'reference_events', 'wheel_states',
          'supervisor/state')


def graph_namespace(bag: str, namespace: str | None = None) -> str:
    """The namespace of the graph recorded in ``bag`` ('' for the root namespace): ``namespace``
    if given, else the one namespace whose ``reference_path`` the bag holds. BagReadError if there
    is none, or several and ``namespace`` does not choose, or ``namespace`` is not one of them
    (naming those it holds)."""
    found = sorted(name[:-len('/reference_path')] for name in bag_topics(bag)
                   if name.endswith('/reference_path'))
    if namespace is not None:
        chosen = '/' + namespace.strip('/') if namespace.strip('/') else ''
        if chosen not in found:
            held = (f"it holds the graph of {', '.join(ns or '/' for ns in found)} "
                    f"({'--namespace ' + (found[0] or '/') if len(found) == 1 else 'choose one'})"
                    if found else 'it holds no graph of this workspace (no reference_path)')
            raise BagReadError(f"'{bag}' has no graph in namespace {chosen or '/'}: {held}")
        return chosen
    if len(found) > 1:
        raise BagReadError(f"'{bag}' holds the graphs of several namespaces "
                           f"({', '.join(ns or '/' for ns in found)}): choose one with --namespace")
    if not found:
        raise BagReadError(f"'{bag}' has no reference_path: not a run of this graph")
    return found[0]


def scenario_labels(bag_dir: str) -> dict[str, Any]:
    """``trajectory`` and ``scheme`` of the run, from ``scenario.yaml`` beside the bag
    (written by scripts/run_scenario.sh), or empty."""
    bag_dir = os.path.abspath(bag_dir.rstrip('/'))
    if os.path.isfile(bag_dir):  # an .mcap file: its bag directory is beside scenario.yaml
        bag_dir = os.path.dirname(bag_dir)
    path = os.path.join(os.path.dirname(bag_dir), 'scenario.yaml')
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
                labels[key] = value  # a scheme's name is a string, '1' included
    try:
        name = load_parameter_files([path], 'trajectory_generator').get('trajectory')
    except ConfigError:
        name = None
    if isinstance(name, str):
        labels.setdefault('trajectory', name)
    return labels


def load_run(bag: str, d: float, trajectory: str | None = None, scheme: Any = None,
             namespace: str | None = None) -> RunData:
    """The :class:`RunData` of a bag. ``d`` is the robot's P_o-P_c offset (robot.d); ``namespace``
    chooses the graph of a bag that holds several (:func:`graph_namespace`)."""
    prefix = graph_namespace(bag, namespace)
    odom, ref, states, torque = {}, {}, {}, {}
    path, corners = None, {}
    length = None  # the path's exact length, from the end event (bags before it: the chords)
    for raw in iter_raw(bag, [f'{prefix}/{t}' for t in TOPICS], log_time_order=False):
        topic, data = raw.topic[len(prefix):], raw.data
        try:
            # The per-step topics are read from their CDR bytes with the nodes' own readers: the
            # same floats, without building the typed messages (most of the reading time).
            if topic == '/odom':
                odom[leading_stamp_ns(data)] = decode_odom(data)
            elif topic == '/reference':
                point = decode_reference(data)
                ref[leading_stamp_ns(data)] = (point.x, point.y, point.progress, point.yaw)
            elif topic == '/wheel_states':
                try:
                    _, applied = decode_wheel_states(data)
                    torque[leading_stamp_ns(data)] = (applied.right, applied.left)
                except CodecError as exc:
                    if exc.reason == 'cdr':
                        raise
                    torque[leading_stamp_ns(data)] = (math.nan, math.nan)
            elif topic == '/supervisor/state':
                state = decode_supervisor_state(data)
                if state is not None:
                    states[state.stamp_ns] = state
            elif topic == '/reference_path':
                path = deserialize(raw)
            elif topic == '/reference_events':
                for kind, values in decode_events(deserialize(raw)):
                    if kind == 'corner':
                        corners[int(values['index'])] = (values['x'], values['y'])
                    elif kind == 'end' and 'length' in values:
                        length = float(values['length'])
        except CodecError as exc:
            raise BagReadError(f"'{bag}': a {raw.topic} message that cannot be read "
                               f'(log time {raw.log_time_ns} ns): {exc}') from None
    if path is None or not path.poses:
        raise BagReadError(f"'{bag}' has no /reference_path: not a run of this graph")
    stamps = sorted(set(odom) & set(ref))
    if len(stamps) < 2:
        raise BagReadError(f"'{bag}' holds fewer than two steps with both /odom and /reference")
    period = (stamps[1] - stamps[0]) * 1e-9
    o = np.array([(odom[s].x, odom[s].y, odom[s].yaw, odom[s].v, odom[s].omega) for s in stamps])
    r = np.array([ref[s] for s in stamps])
    tau = np.array([torque.get(stamps[i + 1], (math.nan, math.nan)) if i + 1 < len(stamps)
                    else (math.nan, math.nan) for i in range(len(stamps))])

    modes, faults, mode_names = [], [], []
    for s in stamps:
        state = states.get(s)
        modes.append(state.mode if state is not None else '')
        if state is not None:
            mode_names += [name for name in state.lyapunov if name not in mode_names]
            if state.fault is not None:
                faults.append({'stamp': s * 1e-9, 'message': f'fault: {state.fault}'})
    lyapunov = {name: np.array([states[s].lyapunov.get(name, math.nan) if s in states else math.nan
                                for s in stamps]) for name in mode_names}
    transitions = [states[s].transition for s in sorted(states) if states[s].transition is not None]

    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses])
    last = path.poses[-1].header.stamp
    labels = scenario_labels(bag)
    if len(mode_names) > 1:
        labels.setdefault('scheme', '1')
    return RunData(
        trajectory=trajectory or labels.get('trajectory', 'unknown'),
        scheme=scheme if scheme is not None else labels.get('scheme', '2' if len(mode_names) == 1 else '0'),
        period=period, d=d, t=np.array(stamps) * 1e-9, x=o[:, 0], y=o[:, 1], yaw=o[:, 2], v=o[:, 3],
        omega=o[:, 4], ref=r[:, :2], progress=r[:, 2], mode=modes, lyapunov=lyapunov, tau=tau,
        transitions=transitions, path=xy, corners=[corners[i] for i in sorted(corners)],
        goal=(float(xy[-1, 0]), float(xy[-1, 1])),
        length=length if length is not None else float(np.sum(np.hypot(*np.diff(xy, axis=0).T))),
        duration=stamp_seconds(last),
        faults=faults, ref_yaw=r[:, 3])

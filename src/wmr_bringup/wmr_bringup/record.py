"""``run.json``: what a run of the bring-up was and how it ended, for the experiment, the benchmark,
the tests and the user's own tools (no rclpy).

    {"state": "running" | "ended", "layout": "composed", "trajectory": "dense", "scheme": "1",
     "namespace": "", "domain_id": 42, "realtime_factor": 0.0, "realtime_priority": 0,
     "cpu": null, "exit_status": 0,
     "processes": {"loop": {"pid": 123, "nodes": ["plant", ...], "exit_status": 0,
                            "killed": false}, ...},
     "nodes": {"plant": {"process": "loop", "exit_status": 0}, ...},
     "verdict": {"complete": true, "status": 0, "reason": "complete at t=... s (...)"},
     "topics": {"/odom": {"published": 27456, "recorded": 27456, "lost": 0, "gap": 0,
                          "skipped": 0, "reason": ""}, ...},
     "recorder": {"failure": null, "history_depth": 1000},
     "wall_s": 30.2, "stop_wall_s": 1.4, "ended_at": 1766379000.2, "steps": 27455,
     "stepping_wall_s": 25.1,
     "deadline_misses": 0, "command_timeouts": 0, "plant": {...the plant's report...}}

``exit_told_at`` of a process: the wall time (s since the epoch) at which the bring-up told the
graph that it exited during the run (``graph_events``), else null. ``ended_at``: the wall time
(s since the epoch) at which the run ended and the stop began.
``exit_status`` of a process: its status, or 128 + N when ended by signal N (as a shell says it).
``topics`` holds every topic the bag has (``recorded``) and the topics whose publisher reported a
count (``published``: the plant's /clock, /odom and /wheel_states); ``lost`` is what DDS reported
lost to the recorder (sample-lost events), ``skipped`` the gaps in the sequence numbers of what it
took (None with several publishers), ``gap`` = published - recorded, and ``reason`` one line on
why messages are missing, where known (:func:`topic_rows`). None where a count is not known (no
finished bag, no recorder report).
"""
from __future__ import annotations

import contextlib
import glob
import json
import os
import sys
from typing import Any

RUN_JSON = 'run.json'


def read(path: str) -> dict:
    """``run.json`` of a run directory (or the file itself)."""
    if os.path.isdir(path):
        path = os.path.join(path, RUN_JSON)
    with open(path, encoding='utf-8') as f:
        return json.load(f)


def write(path: str, run: dict) -> bool:
    """Write ``run.json``; False, with one line on stderr, where it cannot be (its disk full)."""
    try:
        with open(path + '.tmp', 'w', encoding='utf-8') as f:
            json.dump(run, f, indent=2)
            f.write('\n')
        os.replace(path + '.tmp', path)
    except OSError as exc:
        print(f'[run] cannot write {path}: {exc.strerror or exc}', file=sys.stderr, flush=True)
        with contextlib.suppress(OSError):
            os.remove(path + '.tmp')
        return False
    return True


def shell_status(status: int | None) -> int | None:
    """A Popen return code as a shell gives it (128 + N for signal N)."""
    return None if status is None else (128 - status if status < 0 else status)


def node_reports(directory: str) -> dict[str, dict]:
    """Each node's report (``<node>.json``, written at its stop; node_support.run_nodes)."""
    out = {}
    for path in sorted(glob.glob(os.path.join(directory, '*.json'))):
        try:
            with open(path, encoding='utf-8') as f:
                out[os.path.basename(path)[:-5]] = json.load(f)
        except (OSError, ValueError):
            continue
    return out


def _bag_info(bag: str) -> dict | None:
    """The ``rosbag2_bagfile_information`` of a finished bag's metadata.yaml, or None."""
    import yaml
    try:
        with open(os.path.join(bag, 'metadata.yaml'), encoding='utf-8') as f:
            info = yaml.safe_load(f)['rosbag2_bagfile_information']
    except (OSError, KeyError, TypeError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def recorded_counts(bag: str) -> dict[str, int] | None:
    """Topic -> messages in the bag's metadata.yaml, or None without a finished bag."""
    info = _bag_info(bag)
    if info is None:
        return None
    return {t['topic_metadata']['name']: t['message_count']
            for t in info.get('topics_with_message_count', [])}


def recorder_losses(bag: str) -> dict[str, dict] | None:
    """The recorder's loss table from the bag's metadata.yaml (``custom_data``), or None."""
    from wmr_bag.loss import read_custom_data
    info = _bag_info(bag)
    return None if info is None else read_custom_data(info)


def topic_rows(published: dict[str, int], recorded: dict[str, int] | None,
               losses: dict[str, dict] | None, failure: str | None = None) -> dict[str, dict]:
    """Per topic: published, recorded, lost (DDS), skipped, gap (published - recorded) and the
    reason for a gap, from the recorder's counts: lost by DDS, dropped from its history, before its
    first message, received after the bag failed, after its last message (the stop)."""
    rows: dict[str, dict] = {}
    names = list(recorded or {}) + [t for t in published if t not in (recorded or {})]
    for topic in names:
        loss = (losses or {}).get(topic)
        n_rec = (recorded or {}).get(topic, 0 if recorded is not None else None)
        n_pub = published.get(topic)
        row = {'published': n_pub, 'recorded': n_rec,
               'lost': loss['lost_dds'] if loss else (0 if losses is not None else None),
               'skipped': loss['skipped'] if loss else (0 if losses is not None else None),
               'gap': None if n_pub is None or n_rec is None else n_pub - n_rec, 'reason': ''}
        reasons = [loss['reason']] if loss and loss['reason'] else []
        if row['gap'] and loss is not None:
            before = loss.get('before_first') or 0
            if before:
                reasons.append(f'{before} published before the recorder received its first')
            tail = int(row['gap']) - before - (loss['skipped'] or 0) - loss.get('unwritten', 0)
            if tail > 0 and loss['skipped'] is not None:
                reasons.append(f'{tail} published after the last one the recorder received')
        if row['gap'] and failure:
            reasons.append(failure)
        if row['gap'] and not reasons:
            reasons.append('not known (no loss counts from the recorder)')
        row['reason'] = '; '.join(reasons)
        rows[topic] = row
    return rows


def run_record(bringup, status: int | None, interrupted: int | None) -> dict[str, Any]:
    """The record of ``bringup`` (a :class:`wmr_bringup.run.Bringup`): ``status`` None while it
    runs."""
    args, graph = bringup.args, bringup.graph
    processes, nodes = {}, {}
    for name, child in bringup.children.items():
        code = shell_status(child.status)
        processes[name] = {'pid': child.popen.pid, 'nodes': [n.name for n in child.spec.nodes],
                           'exit_status': code, 'killed': child.killed_after is not None,
                           'exit_told_at': getattr(child, 'exit_seen_at', None),
                           'log': os.path.relpath(child.log, bringup.out)}
        for node in child.spec.nodes:
            nodes[node.name] = {'process': name, 'exit_status': code}
    reports = node_reports(bringup.reports) if status is not None else {}
    monitor = reports.get('scenario_monitor', {})
    plant = reports.get('plant', {})
    recorder = reports.get('recorder', {})
    bag = os.path.join(bringup.out, 'bag')
    recorded = recorded_counts(bag) if status is not None else None
    losses = recorder_losses(bag) if status is not None else None
    if losses is None and recorder.get('topics'):
        losses = recorder['topics']
    topics = topic_rows(plant.get('published', {}), recorded, losses, recorder.get('failure'))
    verdict_status = monitor.get('verdict')
    reason = monitor.get('reason')
    if interrupted is not None:
        reason = f'interrupted by signal {interrupted}' + (f' ({reason})' if reason else '')
    elif reason is None and bringup.first_exit not in (None, 'scenario_monitor'):
        reason = f'{bringup.first_exit} stopped before the end of the run'
    if recorder.get('failure') and bringup.first_exit == 'recorder':
        reason = f"recorder: {recorder['failure']}"
    if plant.get('failure'):
        reason = plant['failure']
    return {
        'state': 'running' if status is None else 'ended',
        'layout': args.layout, 'trajectory': args.trajectory, 'scheme': args.scheme,
        'namespace': graph.config.namespace,
        'domain_id': int(os.environ.get('ROS_DOMAIN_ID', '0') or 0),
        'realtime_factor': args.realtime_factor, 'realtime_priority': args.realtime_priority,
        'cpu': args.cpu, 'exit_status': status,
        'processes': processes, 'nodes': nodes,
        'verdict': {'complete': status == 0, 'status': verdict_status, 'reason': reason},
        'topics': topics,
        'recorder': {'failure': recorder.get('failure'),
                     'history_depth': recorder.get('history_depth')},
        'wall_s': bringup.run_wall, 'stop_wall_s': bringup.stop_wall,
        'ended_at': getattr(bringup, 'ended_at', None),
        'steps': plant.get('steps'), 'stepping_wall_s': plant.get('stepping_wall_s'),
        'deadline_misses': plant.get('deadline_misses'),
        'command_timeouts': plant.get('command_timeouts'),
        'plant': plant, 'monitor': monitor,
    }

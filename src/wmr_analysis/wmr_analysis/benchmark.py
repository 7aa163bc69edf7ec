"""Lockstep performance, measured in one run (``scripts/benchmark.sh``).

Prints, for the dense trajectory under Scheme 1:

- the graph's step time and real-time factor (simulated seconds per wall second), multi-process
  (``scripts/run_scenario.sh``: every node its own process, recorder and monitor included) and
  single-process (every node in one process, one executor; no recorder);
- the floor: bare rclpy publish/subscribe in the same topology (``bench_floor``: the same
  processes, topics, message types, QoS and hops per step, no computation);
- the ratio of each graph figure to its floor.

Step times come from the plant's own wall clock between its first and last advance (the plant's
``stepping wall`` in its shutdown summary for the multi-process run), so start-up and discovery do
not count.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

from .bench_floor import ROLES

PLANT_SUMMARY = re.compile(r'summary: (\d+) steps, sim time ([\d.]+) s;.*stepping wall ([\d.]+) s')


def _python(*args):
    return [sys.executable, '-m', *args]


def floor_multi(steps: int) -> float:
    """ms per step of the floor with one process per role."""
    others = [subprocess.Popen(_python('wmr_analysis.bench_floor', '--roles', role),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for role in ROLES if role != 'plant']
    try:
        out = subprocess.run(_python('wmr_analysis.bench_floor', '--roles', 'plant', '--steps',
                                     str(steps), '--settle', '4'),
                             capture_output=True, text=True, timeout=600, check=True).stdout
    finally:
        for proc in others:
            proc.terminate()
        for proc in others:
            proc.wait(timeout=10)
    return json.loads(out.strip().splitlines()[-1])['step_ms']


def floor_single(steps: int) -> float:
    """ms per step of the floor with every role in one process; no recorder, like the graph's
    single-process run."""
    roles = [role for role in ROLES if role != 'sink_recorder']
    out = subprocess.run(_python('wmr_analysis.bench_floor', '--roles', ','.join(roles), '--steps',
                                 str(steps), '--settle', '0.5'),
                         capture_output=True, text=True, timeout=600, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])['step_ms']


def graph_multi(root: str, work: str) -> tuple[float, int]:
    out = os.path.join(work, 'multi')
    subprocess.run(['bash', os.path.join(root, 'scripts', 'run_scenario.sh'), '--trajectory',
                    'dense', '--scheme', '1', '--out', out], check=True, timeout=3600,
                   stdout=subprocess.DEVNULL)
    with open(os.path.join(out, 'logs', 'plant.log'), encoding='utf-8') as f:
        match = PLANT_SUMMARY.search(f.read())
    steps, wall = int(match.group(1)), float(match.group(3))
    return 1e3 * wall / (steps - 1), steps


def graph_single(work: str) -> tuple[float, int]:
    """Every node in one process (the harness the integration tests use)."""
    code = f'''
from pathlib import Path
from wmr_common.graph import Graph
from wmr_analysis.monitor_node import ScenarioMonitorNode
from wmr_controllers.controller_node import ControllerNode
from wmr_dynamics_sim.plant_node import PlantNode
from wmr_supervisor.supervisor_node import SupervisorNode
from wmr_trajectory.generator_node import TrajectoryGeneratorNode
with Graph(Path({work!r}), overrides={{'trajectory_generator': {{'trajectory': 'dense'}}}}) as g:
    monitor = g.add(ScenarioMonitorNode, exit_on_verdict=False)
    plant = g.add(PlantNode)
    g.add(TrajectoryGeneratorNode); g.add(ControllerNode, kind='position')
    g.add(ControllerNode, kind='heading'); g.add(SupervisorNode)
    g.spin_until(lambda: monitor.verdict is not None, 3600.0)
    print(plant.step, plant.stepping_wall())
'''
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=3600,
                         check=True).stdout.split()
    steps, wall = int(out[-2]), float(out[-1])
    return 1e3 * wall / (steps - 1), steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='benchmark', description=__doc__.split('\n\n')[0])
    parser.add_argument('--floor-steps', type=int, default=5000)
    parser.add_argument('--json', metavar='FILE', help='also write the figures as JSON')
    args = parser.parse_args(argv)
    root = os.environ.get('WMR_ROOT') or os.getcwd()
    period_ms = 1.0  # config/robot.yaml control_period
    figures = {'machine': f'{platform.node()} {platform.machine()} {os.cpu_count()} cores, '
                          f'Python {platform.python_version()}',
               'date': time.strftime('%Y-%m-%d %H:%M')}
    with tempfile.TemporaryDirectory() as work:
        figures['floor_multi_ms'] = floor_multi(args.floor_steps)
        figures['floor_single_ms'] = floor_single(args.floor_steps)
        figures['graph_multi_ms'], figures['graph_steps'] = graph_multi(root, work)
        figures['graph_single_ms'], _ = graph_single(work)
    for kind in ('multi', 'single'):
        figures[f'ratio_{kind}'] = figures[f'graph_{kind}_ms'] / figures[f'floor_{kind}_ms']
        figures[f'rtf_graph_{kind}'] = period_ms / figures[f'graph_{kind}_ms']
        figures[f'rtf_floor_{kind}'] = period_ms / figures[f'floor_{kind}_ms']
    print(f"machine: {figures['machine']}  ({figures['date']})")
    print(f"control period {period_ms:g} ms; dense, Scheme 1: {figures['graph_steps']} steps")
    print(f"{'':16s}{'graph ms/step':>14s}{'floor ms/step':>14s}{'ratio':>8s}{'RTF graph':>11s}{'RTF floor':>11s}")
    for kind in ('multi', 'single'):
        print(f"{kind + '-process':16s}{figures[f'graph_{kind}_ms']:14.3f}{figures[f'floor_{kind}_ms']:14.3f}"
              f"{figures[f'ratio_{kind}']:8.2f}{figures[f'rtf_graph_{kind}']:11.3f}{figures[f'rtf_floor_{kind}']:11.3f}")
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(figures, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())

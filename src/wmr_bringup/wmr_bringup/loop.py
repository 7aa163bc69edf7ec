"""The control loop composed in one process: the plant, the trajectory generator, the scheme's
controllers and the supervisor, each the same rclpy node as when it runs alone, on one
EventsExecutor spun by one thread (docs/architecture.md, "Layouts").

    ros2 run wmr_bringup loop --scheme NAME [--params-file FILE ...] [--namespace NS]
                              [--wait-for recorder,scenario_monitor]
                              [--realtime-priority P] [--cpu N]

Each node gets the parameter files it gets alone (wmr_bringup.spec), then every ``--params-file``.
The supervisor, whose first state lets the plant take its first step, joins once the generator's
``hold`` and every controller's ``change_state`` are offered and the listeners named by ``--wait-for``
have subscribed (the recorder to the clock, odom and wheel states, the monitor to the
supervisor's state). The run command (``ros2 run wmr_bringup run``) starts it so.

In real time (the plant's ``realtime_factor`` > 0), once every node exists the loop collects and
freezes the garbage collector's objects and turns the collector off, so that no collection pause
lands in a step; ``--realtime-priority P`` then runs the loop thread under SCHED_FIFO P and
``--cpu N`` pins it to core N -- this thread alone, after the middleware's threads exist, so that
those keep the default scheduling (they inherit the policy of the thread that creates them), as
ros2_control's controller manager does for its update thread. The executor, created after, runs
its timers on this thread's policy and core.

SIGINT or SIGTERM: the spin ends, the plant waits for its readers' acknowledgements and prints its
summary, each node is destroyed. Exit status: 0; 1 a node stopped the run (the plant saw another
graph, the supervisor's start-up failed); 2 a parameter or an option refused (one line).
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
from typing import Sequence

from rclpy.utilities import remove_ros_args

from wmr_common.node_support import EXIT_CONFIG, run_nodes
from wmr_common.params import ConfigError, default_config_dir

from .composition import compose, resolve
from .spec import LISTENERS, RunConfig, graph_of


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='ros2 run wmr_bringup loop', allow_abbrev=False,
                                description=__doc__.split('\n\n')[0])
    p.add_argument('--scheme', default='1', help="the automaton config/supervisor_NAME.yaml, or "
                   "the absolute path of an automaton file (run's --scheme-file)")
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   help='a further parameter file for every node (repeatable; later files win)')
    p.add_argument('--namespace', default='', help='the graph\'s namespace (robot1)')
    p.add_argument('--config', default=None, help='the config directory (default: '
                   '$WMR_ROOT/config)')
    p.add_argument('--wait-for', default='', metavar='NODES',
                   help=f'listeners the supervisor waits for: any of {",".join(LISTENERS)}')
    p.add_argument('--realtime-priority', type=int, default=0, metavar='P',
                   help='real time: the loop thread under SCHED_FIFO P (1-98)')
    p.add_argument('--cpu', type=int, default=None, metavar='N',
                   help='pin the loop thread to core N')
    return p


def realtime_settings(plant, priority: int, cpu: int | None) -> str:
    """Freeze the collector (real time), pin and raise the calling thread; what was done."""
    done = []
    if plant.config.realtime_factor > 0.0:
        gc.collect()
        gc.freeze()
        gc.disable()
        done.append('garbage collector frozen and off')
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError as exc:
            raise ConfigError('cpu', f'cannot pin the loop thread to core {cpu}: {exc.strerror}',
                              'loop') from None
        done.append(f'loop thread on core {cpu}')
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            raise ConfigError('realtime_priority', f'SCHED_FIFO {priority} is not permitted here '
                              f'({exc.strerror}): run as root, give CAP_SYS_NICE or raise the '
                              'rtprio limit (ulimit -r)', 'loop') from None
        done.append(f'loop thread under SCHED_FIFO {priority}')
    return ', '.join(done)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    args = parser().parse_args(remove_ros_args(args=argv)[1:])
    wait_for = [n for n in args.wait_for.split(',') if n]
    unknown = [n for n in wait_for if n not in LISTENERS]
    if unknown or not 0 <= args.realtime_priority <= 98 or (args.cpu is not None and args.cpu < 0):
        what = (f'--wait-for: unknown listener {unknown[0]!r}' if unknown else
                '--realtime-priority must be 1-98 (0: default scheduling)'
                if not 0 <= args.realtime_priority <= 98 else '--cpu must be a core number')
        print(f'[loop] error: {what}', file=sys.stderr)
        return EXIT_CONFIG
    config = RunConfig('', args.scheme, args.config or default_config_dir(),
                       tuple(os.path.abspath(f) for f in args.params_file),
                       namespace=args.namespace.strip('/'),
                       record='recorder' in wait_for, monitor='scenario_monitor' in wait_for)
    try:
        graph = graph_of(config)
    except ConfigError as exc:
        print(f'[loop] error: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    for spec in graph.loop_nodes:  # the nodes' modules imported before the start gate
        if spec.factory:
            resolve(spec.factory)

    def setup(context, members, stop):
        compose(graph, context, members, stop=lambda: bool(stop) or not context.ok(),
                log=lambda text: print(f'[loop] {text}', file=sys.stderr, flush=True))

    def before_spin(members):
        done = realtime_settings(members[0].node, args.realtime_priority, args.cpu)
        names = ', '.join(m.node.get_name() for m in members)
        print(f'[loop] {len(members)} nodes on one executor: {names}'
              + (f'; {done}' if done else ''), file=sys.stderr, flush=True)

    return run_nodes(setup, argv, usage=parser().format_help(), before_spin=before_spin)


if __name__ == '__main__':
    sys.exit(main())

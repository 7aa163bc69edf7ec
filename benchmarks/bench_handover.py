"""The hand-over's service calls, in one process as in the composed loop
(``scripts/benchmark.sh --handover N``).

A switch is what the supervisor calls on one: ``deactivate`` on the outgoing controller, then
``activate`` on the incoming one (lifecycle_msgs/ChangeState on ``~/change_state``), each awaited.
Two real controller nodes (``ControllerNode``, position and heading, from the configuration files)
are switched back and forth ``N`` times. Two baselines are measured in the same run, interleaved
with it in blocks of ``BLOCK`` switches:

* ``same_work_by_setbool``: the same switch, a std_srvs/SetBool call per controller whose callback
  does what the transitions' callbacks do (``ControllerNode._set_enabled``: the inputs taken, the
  inputs node added to or removed from the executor, the pending step answered), without the
  lifecycle's state machine: what the lifecycle itself costs a switch;
* ``two_bare_calls``: two SetBool calls whose callback does nothing, the floor of any hand-over
  by service.

One EventsExecutor spins every node, as in the composed loop. Printed as JSON: the median and the
90th percentile of each [ms] and the ratios of the medians.

    python benchmarks/bench_handover.py [--switches N] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.node import Node
from std_srvs.srv import SetBool

from wmr_common.graph import Graph
from wmr_controllers.controller_node import ControllerNode

CONTROLLERS = ('position', 'heading')
BLOCK = 10  # switches a block: even, so that each block ends with the position controller active


class Caller(Node):
    """The supervisor's side: a ChangeState client per controller, and the baseline's two SetBool
    services with their clients."""

    def __init__(self, controllers, **kwargs):
        super().__init__('handover_caller', **kwargs)
        self.change_state = {kind: self.create_client(ChangeState, f'/{kind}_controller/change_state')
                             for kind in CONTROLLERS}
        self.enable, self.bare = {}, {}
        for kind in CONTROLLERS:
            self.create_service(SetBool, f'~/bare_{kind}', self._bare)
            self.bare[kind] = self.create_client(SetBool, f'~/bare_{kind}')
            self.create_service(SetBool, f'~/enable_{kind}', self._enable(controllers[kind]))
            self.enable[kind] = self.create_client(SetBool, f'~/enable_{kind}')

    @staticmethod
    def _enable(controller):
        def callback(request, response):
            controller._set_enabled(request.data)
            response.success = True
            return response
        return callback

    @staticmethod
    def _bare(request, response):
        response.success = True
        return response


def _transition(graph: Graph, caller: Caller, kind: str, transition: int) -> None:
    response = graph.call(caller.change_state[kind],
                          ChangeState.Request(transition=Transition(id=transition)))
    if not response.success:
        raise RuntimeError(f'transition {transition} on {kind}_controller failed')


def _lifecycle_switch(graph: Graph, caller: Caller, outgoing: str, incoming: str) -> None:
    _transition(graph, caller, outgoing, Transition.TRANSITION_DEACTIVATE)
    _transition(graph, caller, incoming, Transition.TRANSITION_ACTIVATE)


def _setbool_switch(clients):
    def switch(graph: Graph, caller: Caller, outgoing: str, incoming: str) -> None:
        graph.call(clients[outgoing], SetBool.Request(data=False))
        graph.call(clients[incoming], SetBool.Request(data=True))
    return switch


def measure(switches: int) -> dict:
    with Graph() as graph:
        controllers = {kind: graph.add(ControllerNode, kind=kind) for kind in CONTROLLERS}
        caller = graph.add(Caller, controllers=controllers)
        _transition(graph, caller, 'position', Transition.TRANSITION_ACTIVATE)
        for client in caller.bare.values():  # discovery done before the clock starts
            graph.call(client, SetBool.Request(data=True))
        ways = {'handover': _lifecycle_switch, 'same_work_by_setbool': _setbool_switch(caller.enable),
                'two_bare_calls': _setbool_switch(caller.bare)}
        samples: dict[str, list[float]] = {name: [] for name in ways}
        while len(samples['handover']) < switches:
            for name, switch in ways.items():
                active = 'position'
                for _ in range(BLOCK):
                    incoming = 'heading' if active == 'position' else 'position'
                    start = time.perf_counter()
                    switch(graph, caller, active, incoming)
                    samples[name].append(time.perf_counter() - start)
                    active = incoming

    def figures(samples):
        ms = sorted(1e3 * s for s in samples)
        return {'median_ms': round(statistics.median(ms), 4),
                'p90_ms': round(ms[int(0.9 * (len(ms) - 1))], 4)}
    result: dict = {'switches': len(samples['handover'])}
    result.update({name: figures(values) for name, values in samples.items()})
    for name in ('same_work_by_setbool', 'two_bare_calls'):
        result[f'ratio_to_{name}'] = round(result['handover']['median_ms']
                                           / result[name]['median_ms'], 2)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='scripts/benchmark.sh --handover',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('--switches', type=int, default=500, metavar='N',
                        help=f'switches to time (default 500, in blocks of {BLOCK})')
    parser.add_argument('--json', metavar='FILE', help='also write the figures to FILE')
    args = parser.parse_args(argv)
    if args.switches < 1:
        parser.error('--switches must be at least 1')
    result = measure(args.switches)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            f.write(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

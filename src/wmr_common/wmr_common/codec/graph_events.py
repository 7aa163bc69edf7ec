"""/graph_events (diagnostic_msgs/DiagnosticArray): the nodes that have gone."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .cdr import HARDWARE_ID
from .stamps import set_stamp
from .supervisor_state import _statuses


@dataclass(frozen=True)
class NodeGone:
    """One node of a process that exited, as ``/graph_events`` reports it."""

    node: str
    process: str
    exit_status: int      # as a shell gives it: 128 + N when ended by signal N
    what: str             # e.g. ``exited with status 137 (killed by SIGKILL)``
    loop: bool            # a node of the control loop (plant, generator, controller, supervisor)


def encode_graph_events(wall_ns: int, gone: Sequence[NodeGone]) -> DiagnosticArray:
    """/graph_events: every node whose process has exited during the run so far (the newest message
    holds them all). header.stamp = the wall time (system clock) of the newest exit seen; one
    DiagnosticStatus per node: name = the node, hardware_id ``wmr``, level ERROR, message = what
    happened to its process; key/values ``event`` (``exited``), ``process``, ``exit_status``,
    ``role`` (``loop`` or ``listener``). Published by the bring-up when a process exits, latched."""
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, wall_ns)
    for g in gone:
        status = DiagnosticStatus()
        status.level = DiagnosticStatus.ERROR
        status.name = g.node
        status.hardware_id = HARDWARE_ID
        status.message = g.what
        status.values = [KeyValue(key='event', value='exited'),
                         KeyValue(key='process', value=g.process),
                         KeyValue(key='exit_status', value=str(g.exit_status)),
                         KeyValue(key='role', value='loop' if g.loop else 'listener')]
        msg.status.append(status)
    return msg


def decode_graph_events(msg) -> list[NodeGone]:
    """The nodes a /graph_events message (typed or CDR bytes) reports gone; statuses without
    ``event: exited`` are ignored."""
    out = []
    for _, name, message, pairs in _statuses(msg)[1]:
        values = dict(pairs)
        if values.get('event') != 'exited':
            continue
        try:
            status = int(values.get('exit_status', ''))
        except ValueError:
            status = -1
        out.append(NodeGone(name, values.get('process', name), status, message,
                            values.get('role') == 'loop'))
    return out

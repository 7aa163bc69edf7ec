"""The graph's messages, out and in.

The nodes write the per-step messages as CDR bytes (``*_bytes``: a copy of a byte template with the
numbers written in, the template serialised by rclpy from a prototype message at its first use;
``encode_supervisor_state``, whose strings vary, written field by field) and the others as typed
messages (``encode_*``, which fill ``msg`` when one is given), and read them through the
``decode_*`` functions; the bag analysis reads the recorded messages through the same decoders. The
offline runner passes its numbers through the conversions these functions use
(``Measurement.as_received``, ``conventions.as_received``), so a lockstep graph and an offline run
see bit-identical numbers (docs/architecture.md).

Stamps are matched as integer nanoseconds (:func:`stamp_ns`) and seen by the cores as float
seconds ``ns * 1e-9`` (:func:`stamp_seconds`), the number the offline runner computes for step k
(``k * period_ns * 1e-9``; ``sec + nanosec * 1e-9`` differs from it in the last bit for about
40 % of the stamps).

One module per message (``odom``, ``reference``, ``wheels``, ``supervisor_state``, ``graph_events``,
``path_events``, ``clock``), next to the CDR primitives (``cdr``) and the stamps (``stamps``); the
names below are the codec's interface. (The same messages as typed rclpy messages, for the tests:
``test/typed_encoders.py``.)
"""
from .cdr import HARDWARE_ID, NS, CodecError
from .clock import clock_bytes
from .graph_events import NodeGone, decode_graph_events, encode_graph_events
from .odom import decode_odom, odom_bytes
from .path_events import PathInfo, decode_events, decode_path, encode_events, event_status
from .reference import REFERENCE_JOINT, decode_reference, reference_bytes, reference_progress_ns
from .stamps import leading_stamp_ns, set_stamp, stamp_ns, stamp_seconds
from .supervisor_state import (HANDOVER_STATUS, SUPERVISOR_STATUS, SupervisorState, decode_handover,
                               decode_supervisor_state, encode_handover, encode_supervisor_state,
                               supervisor_status)
from .wheels import (WheelPair, decode_torque_command, decode_wheel_angles, decode_wheel_states,
                     torque_command_bytes, wheel_states_bytes)

__all__ = [
    'CodecError', 'HARDWARE_ID', 'NS', 'clock_bytes', 'NodeGone', 'decode_graph_events',
    'encode_graph_events', 'decode_odom', 'odom_bytes', 'PathInfo', 'decode_events', 'decode_path',
    'encode_events', 'event_status', 'REFERENCE_JOINT', 'decode_reference', 'reference_bytes',
    'reference_progress_ns', 'leading_stamp_ns', 'set_stamp', 'stamp_ns', 'stamp_seconds',
    'HANDOVER_STATUS', 'SUPERVISOR_STATUS', 'SupervisorState', 'decode_handover',
    'decode_supervisor_state', 'encode_handover', 'encode_supervisor_state', 'supervisor_status',
    'WheelPair', 'decode_torque_command', 'decode_wheel_angles', 'decode_wheel_states',
    'torque_command_bytes', 'wheel_states_bytes']

"""The live view: serves the graph's topics to Foxglove over the Foxglove WebSocket protocol, with
the Foxglove SDK's server (``foxglove-sdk``) on a loopback port behind a pass-through on ``host``
and ``port`` that accepts both names of the protocol, ``foxglove.sdk.v1`` and
``foxglove.websocket.v1``, and logs a refused handshake with its reason
(:mod:`wmr_tools.ws_subprotocol`; docs/nodes.md, "Both subprotocol names").

``ros2 run wmr_tools live_view`` (``scripts/run_live_view.sh``), then connect Foxglove to
``ws://127.0.0.1:8765`` (``host`` and ``port`` in ``config/live_view.yaml``) and import the layout
``docs/foxglove/wmr_layout.json``.

What it serves:

- every topic of the graph (with ``topics`` empty: every published, non-hidden topic of the node's
  namespace, found as the recorder finds them; else the topics listed), each as one channel with
  the ``ros2msg`` schema the bag holds (:func:`wmr_bag.definitions.message_definition`) and the
  ``cdr`` bytes as received: subscriptions are raw, nothing is converted;
- ``tf`` (in the node's namespace): the robot's pose from each forwarded ``odom`` as a
  ``foxglove.FrameTransform`` ``odom -> base_link`` (decoded with :func:`wmr_common.codec.decode_odom`),
  and from each forwarded ``wheel_states`` the wheel links turned by the wheel angles,
  ``base_link -> right_wheel_link`` and ``left_wheel_link`` (:func:`wmr_common.urdf.wheel_transforms`,
  with the robot of ``config/robot.yaml``), so the 3D panel shows the robot's URDF (the plant's
  latched ``robot_description``, served as any other topic) on ``reference_path``;
- the server's time is the simulation time (the newest header stamp seen), and every message's
  log time is its header stamp: Foxglove's plots run on simulation time, as with a bag.

Off the critical path: the lockstep loop never waits for the viewer, and the viewer does no work
per step. With ``max_rate`` > 0 (the default) the subscriptions belong to a node that no executor
waits on: the middleware keeps the newest message of each topic (``KEEP_LAST`` depth 1, best
effort: no acknowledgements to the publishers; for the ``latched_topics``, reliable and transient
local, depth :data:`EVERY_DEPTH`, every message) and ``max_rate`` times a second
(wall clock) a timer takes it, raw, and hands the bytes to the SDK, whose server queues them per
client in its own threads (a slow client loses the oldest). No Python runs when a step's message
arrives. With ``max_rate`` 0 every message of every topic is forwarded by a callback (raw; one
callback per message: measurably slower for the graph, docs/results.md). A client that subscribes
to a channel is sent that channel's newest message at once: a latched topic (``reference_path``,
published once at start-up) reaches a client that connects late.

SIGINT or SIGTERM: the server stops, exit 0. A port in use: one message, exit 2.
"""
from __future__ import annotations

import collections
import functools
import sys
import time
from typing import Optional

import rclpy.logging
from rclpy.clock import Clock, ClockType
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from wmr_bag.definitions import installed_lookup, message_definition
from wmr_bag.errors import BagReadError
from wmr_bag.reader import message_class
from wmr_common.codec import CodecError, decode_odom, decode_wheel_angles, leading_stamp_ns
from wmr_common.conventions import BASE_FRAME, ODOM_FRAME, yaw_to_quaternion
from wmr_common.node_support import declare_schema, node_usage, resolve_topic_names, run_node, waiting
from wmr_common.params import DOUBLE, INTEGER, STRING, STRING_ARRAY, ConfigError, Param
from wmr_common.shared import SHARED, RobotParams
from wmr_common.urdf import wheel_transforms

from .ws_subprotocol import ACCEPTED, SubprotocolGate

LIVE_VIEW_SCHEMA = (
    Param('host', STRING, '127.0.0.1', 'interface the WebSocket server listens on'),
    Param('port', INTEGER, 8765, 'TCP port of the WebSocket server; 0: any free port',
          low=0, high=65535),
    Param('topics', STRING_ARRAY, [], 'topics to serve (config/live_view.yaml: what the layout '
          "reads); empty: every published, non-hidden topic of the node's namespace"),
    Param('max_rate', DOUBLE, 20.0, 'how often per second of wall time the newest message of '
          'each topic is taken and sent to the clients (of the latched_topics: every message since '
          'the last time); 0: every message of every topic, each by a callback',
          'Hz', low=0.0, high=1000.0),
    Param('latched_topics', STRING_ARRAY, ['reference_path', 'reference_events', 'robot_description'],
          'topics published once or rarely, each message of which matters: subscribed reliable and '
          'transient local (where the publishers offer it), every message sent; the others '
          '(with max_rate > 0) best effort, the newest message only'),
)

DISCOVERY_PERIOD = 0.5      # s, wall clock: how often the graph is searched for new topics
FLUSH_PERIOD = 0.05         # s, wall clock: late subscribers are served
TIME_PERIOD = 0.1           # s, wall clock: the server's time is broadcast
SAMPLED_DEPTH = 1           # history of a sampled topic's subscription: the newest message
EVERY_DEPTH = 100           # history of a latched topic (and of every topic with max_rate 0)
TF_TOPIC = 'tf'
WHEEL_STATES_TOPIC = 'wheel_states'   # its positions turn the wheel links on tf
# Types whose CDR begins with a std_msgs/Header (or, for the clock, a time): their log time is
# that stamp. Any other type (/rosout, /parameter_events) is logged at the newest stamp seen.
STAMPED_TYPES = frozenset({
    'nav_msgs/msg/Odometry', 'nav_msgs/msg/Path', 'sensor_msgs/msg/JointState',
    'trajectory_msgs/msg/MultiDOFJointTrajectory', 'diagnostic_msgs/msg/DiagnosticArray',
    'rosgraph_msgs/msg/Clock'})
ODOM_TYPE = 'nav_msgs/msg/Odometry'
JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'


class _Served:
    """One served topic: its channel, the newest message received and whether it was sent."""

    __slots__ = ('name', 'channel', 'stamped', 'odom', 'wheels', 'every', 'subscription', 'last',
                 'received', 'sent')

    def __init__(self, name: str, channel, stamped: bool, odom: bool, every: bool,
                 wheels: bool = False):
        self.name, self.channel, self.stamped, self.odom = name, channel, stamped, odom
        self.every, self.wheels = every, wheels
        self.subscription: Subscription | None = None
        self.last: Optional[bytes] = None
        self.received = self.sent = 0


def _never_called(_data) -> None:
    """The callback of a sampled subscription, which no executor waits on."""


class _Listener:
    """The server's listener: notes which client subscribed to which channel (served from the
    node's executor, never from the server's thread)."""

    def __init__(self):
        self.subscribed = collections.deque()

    def on_subscribe(self, client, channel) -> None:
        self.subscribed.append((client.id, channel.id))

    def on_unsubscribe(self, client, channel) -> None:
        return None


class LiveViewNode(Node):
    """Serves the graph's topics to Foxglove clients; :meth:`stop` stops the server."""

    def __init__(self, **kwargs):
        super().__init__('live_view', **kwargs)
        import foxglove
        from foxglove.channels import FrameTransformChannel
        from foxglove.websocket import Capability
        self._foxglove = foxglove
        values = declare_schema(self, LIVE_VIEW_SCHEMA + SHARED)
        self._robot = RobotParams.from_values(values)
        self._wanted = resolve_topic_names(self, values['topics'], 'topics')
        self._latched = resolve_topic_names(self, values['latched_topics'],
                                               'latched_topics') or frozenset()
        self._interval = 1.0 / values['max_rate'] if values['max_rate'] > 0 else 0.0
        namespace = self.get_namespace()
        self._scope = '/' if namespace == '/' else namespace + '/'
        self._fox = foxglove.Context()
        self._listener = _Listener()
        # The SDK's server on a free loopback port, behind the gate on host:port, which accepts
        # both names of the protocol (ws_subprotocol; docs/nodes.md, "Both subprotocol names").
        self._server = foxglove.start_server(
            name='wmr live view', host='127.0.0.1', port=0,
            capabilities=[Capability.Time], server_listener=self._listener, context=self._fox)
        try:
            self._gate = SubprotocolGate(values['host'], values['port'], self._server.port,
                                         on_refusal=self._on_refusal, on_connect=self._on_connect)
        except OSError as exc:
            self._server.stop()
            raise ConfigError('port', f"cannot serve on {values['host']}:{values['port']}: {exc}",
                              self.get_name()) from None
        self.port = self._gate.port
        self._tf_topic = expand_topic_name(TF_TOPIC, self.get_name(), namespace)
        self._wheel_topic = expand_topic_name(WHEEL_STATES_TOPIC, self.get_name(), namespace)
        self._tf = FrameTransformChannel(self._tf_topic, context=self._fox)
        self._messages = foxglove.messages
        self._lookup = installed_lookup()
        self._served: dict[str, _Served] = {}
        self._by_channel: dict[int, _Served] = {}
        self._skipped: set[str] = set()
        self._sim_ns = 0
        self._first_stamp: Optional[tuple[int, float]] = None   # (sim ns, CPU s) at the first
        self._last_stamp: Optional[tuple[int, float]] = None    # and the newest stamp sent
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Sampled: the subscriptions live on a node no executor waits on (taken by _sample).
        self._sampler = None
        if self._interval:
            self._sampler = Node('_live_view_sampler', context=self.context, namespace=namespace,
                                 use_global_arguments=False, start_parameter_services=False,
                                 enable_rosout=False)
            self.create_timer(self._interval, self._sample, clock=steady)
        self.create_timer(DISCOVERY_PERIOD, self._discover, clock=steady)
        self.create_timer(FLUSH_PERIOD, self._flush, clock=steady)
        self.create_timer(TIME_PERIOD, self._broadcast_time, clock=steady)
        what = 'every topic' if self._wanted is None else ', '.join(sorted(self._wanted))
        rate = (f"the newest message of each topic {values['max_rate']:g} times a second"
                if self._interval else 'every message')
        self.get_logger().info(f"serving {what} on ws://{values['host']}:{self.port} "
                               f'(Foxglove WebSocket protocol, subprotocols '
                               f'{", ".join(ACCEPTED)}, the SDK\'s server behind it on '
                               f'127.0.0.1:{self._server.port}; {rate}; robot pose and wheels on '
                               f'{self._tf_topic})')

    # the gate's reports (from its thread)
    def _on_refusal(self, peer: str, reason: str) -> None:
        self._summary_logger().warn(f'refused a WebSocket handshake from {peer}: {reason}')

    def _on_connect(self, peer: str, subprotocol: str, forwarded_as: str) -> None:
        renamed = '' if forwarded_as == subprotocol else f' (to the SDK as {forwarded_as})'
        self._summary_logger().info(f'client {peer} connected: subprotocol {subprotocol}{renamed}')

    def _summary_logger(self):
        return self.get_logger() if self.context.ok() else rclpy.logging.get_logger(
            f'{self.get_name()}.summary')

    # configuration
    @property
    def served_topics(self) -> list[str]:
        return list(self._served)

    # discovery
    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._served or name in self._skipped or name == self._tf_topic:
                continue
            if self._wanted is None:
                if topic_or_service_is_hidden(name) or not name.startswith(self._scope):
                    continue
            elif name not in self._wanted:
                continue
            if len(types) != 1:
                continue  # several types: not served while they differ
            publishers = self.get_publishers_info_by_topic(name)
            if publishers:
                self._serve(name, types[0], publishers)

    def _serve(self, name: str, type_name: str, publishers) -> None:
        try:
            msg_type = message_class(type_name)
        except BagReadError as exc:
            self._skipped.add(name)
            self.get_logger().warn(f"'{name}' not served: {exc}")
            return
        definition = message_definition(type_name, self._lookup)
        schema = self._foxglove.Schema(name=type_name, encoding=definition.encoding,
                                       data=definition.text.encode('utf-8'))
        channel = self._foxglove.Channel(name, schema=schema, message_encoding='cdr',
                                         context=self._fox)
        every = name in self._latched or not self._interval
        entry = _Served(name, channel, type_name in STAMPED_TYPES, type_name == ODOM_TYPE, every,
                        wheels=type_name == JOINT_STATE_TYPE and name == self._wheel_topic)
        # A sampled topic: best effort, volatile (no acknowledgements to the publisher, nothing
        # replayed); a latched one (or every message, max_rate 0): what every publisher offers.
        reliable = every and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                                 for p in publishers)
        latched = every and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                for p in publishers)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=EVERY_DEPTH if every else SAMPLED_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        if self._sampler is not None:  # taken by _sample, never by a callback
            entry.subscription = self._sampler.create_subscription(
                msg_type, name, _never_called, qos, raw=True)
        else:
            entry.subscription = self.create_subscription(
                msg_type, name, functools.partial(self._on_message, entry), qos, raw=True)
        self._served[name] = entry
        self._by_channel[channel.id()] = entry
        self.get_logger().info(f"serving '{name}' ({type_name})")

    # messages
    def _on_message(self, entry: _Served, data: bytes) -> None:
        """max_rate 0: every message, as it arrives."""
        entry.last = data
        entry.received += 1
        self._send(entry, data)

    def _sample(self) -> None:
        """max_rate > 0: take what each subscription holds (its newest message, or every message
        for a latched topic) and send it."""
        for entry in self._served.values():
            subscription = entry.subscription
            assert subscription is not None  # subscribed when served
            fresh = False
            for data, _ in waiting(subscription):
                entry.last = data
                entry.received += 1
                fresh = True
                if entry.every:
                    self._send(entry, data)
            if fresh and not entry.every:
                assert entry.last is not None  # fresh: a message was taken
                self._send(entry, entry.last)

    def _send(self, entry: _Served, data: bytes, sink_id: Optional[int] = None) -> None:
        stamp = self._sim_ns
        if entry.stamped:
            try:
                stamp = leading_stamp_ns(data)
            except CodecError:
                pass
            else:
                if stamp > self._sim_ns:
                    self._sim_ns = stamp
                    self._last_stamp = (stamp, time.process_time())
                    if self._first_stamp is None:
                        self._first_stamp = self._last_stamp
        entry.channel.log(data, log_time=stamp, sink_id=sink_id)
        entry.sent += 1
        if entry.odom:
            self._send_transform(data, stamp, sink_id)
        elif entry.wheels:
            self._send_wheel_transforms(data, stamp, sink_id)

    def _send_transform(self, data: bytes, stamp: int, sink_id: Optional[int]) -> None:
        try:
            m = decode_odom(data)
        except CodecError:
            return
        qx, qy, qz, qw = yaw_to_quaternion(m.yaw)
        msgs = self._messages
        sec, nsec = divmod(stamp, 1_000_000_000)
        transform = msgs.FrameTransform(
            timestamp=msgs.Timestamp(sec, nsec), parent_frame_id=ODOM_FRAME,
            child_frame_id=BASE_FRAME, translation=msgs.Vector3(x=m.x, y=m.y, z=0.0),
            rotation=msgs.Quaternion(x=qx, y=qy, z=qz, w=qw))
        self._tf.log(transform, log_time=stamp, sink_id=sink_id)

    def _send_wheel_transforms(self, data: bytes, stamp: int, sink_id: Optional[int]) -> None:
        try:
            _, angles = decode_wheel_angles(data)
        except CodecError:
            return
        msgs = self._messages
        sec, nsec = divmod(stamp, 1_000_000_000)
        for parent, child, (x, y, z), (qx, qy, qz, qw) in wheel_transforms(
                self._robot, angles.right, angles.left):
            self._tf.log(msgs.FrameTransform(
                timestamp=msgs.Timestamp(sec, nsec), parent_frame_id=parent, child_frame_id=child,
                translation=msgs.Vector3(x=x, y=y, z=z),
                rotation=msgs.Quaternion(x=qx, y=qy, z=qz, w=qw)), log_time=stamp, sink_id=sink_id)

    def _flush(self) -> None:
        """Send the newest message of a channel to a client that has just subscribed to it."""
        while self._listener.subscribed:
            client_id, channel_id = self._listener.subscribed.popleft()
            entry = self._by_channel.get(channel_id)
            if entry is not None and entry.last is not None:
                self._send(entry, entry.last, sink_id=client_id)
            elif channel_id == self._tf.id():
                # each at the stamp of the message it comes from (the newest stamp seen may be
                # another topic's, or an earlier run's)
                odom = next((e for e in self._served.values() if e.odom and e.last), None)
                if odom is not None and odom.last is not None:
                    self._send_transform(odom.last, self._stamp_of(odom.last), client_id)
                wheels = next((e for e in self._served.values() if e.wheels and e.last), None)
                if wheels is not None and wheels.last is not None:
                    self._send_wheel_transforms(wheels.last, self._stamp_of(wheels.last), client_id)

    def _stamp_of(self, data: bytes) -> int:
        try:
            return leading_stamp_ns(data)
        except CodecError:
            return self._sim_ns

    def _broadcast_time(self) -> None:
        if self._sim_ns:
            self._server.broadcast_time(self._sim_ns)

    def stop(self) -> int:
        """Stop the server; log what was received and sent, and the CPU time of the process."""
        self._server.stop()   # first: it closes its clients' connections, through the gate
        self._gate.stop()
        if self._sampler is not None:
            self._sampler.destroy_node()
        log = self._summary_logger()
        received = sum(e.received for e in self._served.values())
        sent = sum(e.sent for e in self._served.values())
        running = ''
        if self._first_stamp and self._last_stamp and self._last_stamp[0] > self._first_stamp[0]:
            cpu = self._last_stamp[1] - self._first_stamp[1]
            sim = (self._last_stamp[0] - self._first_stamp[0]) * 1e-9
            running = f' ({cpu:.2f} s while {sim:.3f} s of simulated time were served)'
        log.info(f'stopped: {received} messages taken on {len(self._served)} topics, {sent} '
                 f'sent to the clients ({self._gate.bytes_to_clients} bytes passed on, '
                 f'{self._gate.refused} handshakes refused); CPU time '
                 f'{time.process_time():.2f} s{running}')
        return 0


def main(args=None) -> int:
    """``ros2 run wmr_tools live_view [--ros-args -p port:=8765]``."""
    return run_node(LiveViewNode, args=args, after_spin=lambda node: node.stop(),
                    usage=lambda: node_usage('wmr_tools', 'live_view', __doc__, LIVE_VIEW_SCHEMA,
                                             'Its parameters have their home in config/live_view.yaml '
                                             '(scripts/run_live_view.sh).'))


if __name__ == '__main__':
    sys.exit(main())

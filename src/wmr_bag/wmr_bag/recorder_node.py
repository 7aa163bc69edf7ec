"""The recorder: subscribes to the graph's topics and writes every message it receives, as the
serialized bytes received, to a rosbag2-compatible MCAP bag (:mod:`wmr_bag.writer`).

Topics: with ``topics`` empty, every topic of the graph that has a publisher, except hidden ones
(a name part starting with ``_``) -- what ``ros2 bag record --all-topics`` records, ``/rosout``
and ``/parameter_events`` included; a recorder in a namespace (``-r __ns:=/robot1``) records every
topic of its namespace only (one robot of several on a domain); otherwise the topics listed
(relative names are resolved in the recorder's namespace). The graph is polled every 0.1 s
(wall clock) and a topic is subscribed as soon as its type is known. The subscription QoS adapts
to what the publishers offer (:func:`wmr_bag.qos.adapt_request_to_offers`).

Time: ``use_sim_time`` is true unless given otherwise (the graph's time is the plant's ``clock``
topic, ``/clock`` or ``/<namespace>/clock``); recording then starts once it has started, as
rosbag2 does. The clock topic is subscribed first, and, when it is recorded, its one subscription
is also the recorder's time. A message's log time is the newest simulation time when it is received, its publish
time the wall clock when it is taken (rosbag2 Jazzy takes the publisher's source timestamp).

Reception: the recorded topics are not the executor's. A thread of their own waits on their
subscriptions and, at each wake-up (``RECEIVE_BATCH`` later, so that a step's messages come
together), takes every message waiting on every topic, each with its publication sequence number;
a second thread writes them to the bag, so that neither a chunk's compression nor a write the
operating system holds back (the page cache full of another process's dirty pages) keeps the
recorder from taking what arrives. What it could not record it counts per topic
(:mod:`wmr_bag.loss`): the samples DDS reports lost, the gaps in the sequence numbers (samples
dropped from its own history of ``history_depth`` messages), those received after the bag failed;
the counts go into ``metadata.yaml`` (``custom_data``, key ``wmr_bag.loss``) and the node's report
(``recorder.json`` in the bring-up's report directory: run.json's ``topics``).

SIGINT or SIGTERM: the spin ends, messages already delivered to the subscriptions are taken and
written, the MCAP summary and ``metadata.yaml`` are written, the per-topic counts logged, exit 0.

A write that fails (the disk full): one error line naming the bag and the reason, nothing more is
written, the recorder stops (its context is shut down: the bring-up ends the run as failed) and
exits 1; the chunks written before the failure are in the file, and ``python -m wmr_bag.recovery``
makes a bag of them.
"""
from __future__ import annotations

import contextlib
import functools
import os
import queue
import sys
import threading
import time
from typing import Optional

import rclpy.logging
from rclpy.clock import Clock, ClockType
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rosgraph_msgs.msg import Clock as ClockMsg

from wmr_common.codec import clock_bytes, leading_stamp_ns
from wmr_common.node_support import (EXIT_CONFIG, declare_schema, given_parameters, node_usage,
                                     resolve_topic_names, run_node, waiting)
from wmr_common.params import INTEGER, STRING, STRING_ARRAY, ConfigError, Param

from .definitions import MessageDefinition, installed_lookup, message_definition
from .errors import BagFormatError, BagReadError
from .loss import LossCount, custom_data
from .metadata import DEFAULT_ROS_DISTRO
from .qos import QosProfile, adapt_request_to_offers
from .reader import message_class
from .writer import COMPRESSIONS, BagWriter, check_new_bag_directory

RECORDER_SCHEMA = (
    Param('output', STRING, '', 'bag directory to create; it must not exist yet (or be an empty '
          'directory). The MCAP file inside is <basename>_0.mcap'),
    Param('topics', STRING_ARRAY, [], 'topics to record; empty: every published, non-hidden topic '
          'of the graph'),
    Param('compression', STRING, 'zstd', 'MCAP chunk compression', choices=COMPRESSIONS),
    Param('chunk_size', INTEGER, 1024 * 1024, 'uncompressed size at which a chunk is closed, '
          'compressed and written to disk (what a SIGKILL can lose at most)', 'bytes',
          low=0, low_open=True),
    Param('history_depth', INTEGER, 1000, 'KEEP_LAST depth of each subscription (at least the '
          "deepest publisher's): how many messages of a topic the recorder may fall behind "
          'before it loses one', 'messages', low=1),
)

DISCOVERY_PERIOD = 0.1      # s, wall clock
DRAIN_QUIET = 0.2           # s without a new message that ends the drain at shutdown
DRAIN_LIMIT = 6.0           # s, longest drain (the bring-up gives the recorder 10 s to stop)
RECEIVE_WAIT = 0.05         # s, longest wait of the reception thread (it sees new topics then)
RECEIVE_BATCH = 0.005       # s the reception thread lets messages gather after a wake-up
# The recorder's own view of the clock topic: the newest stamp is all it needs.
PROGRESS_TOPIC = 'recorder/progress'
_PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
_CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def qos_profile_of(qos: QoSProfile) -> QosProfile:
    """The bag's record of an rclpy QoS profile (as ``TopicEndpointInfo`` reports an offer)."""
    return QosProfile.from_policy_values(
        int(qos.history), int(qos.depth), int(qos.reliability), int(qos.durability),
        qos.deadline.nanoseconds, qos.lifespan.nanoseconds, int(qos.liveliness),
        qos.liveliness_lease_duration.nanoseconds, qos.avoid_ros_namespace_conventions)


def _type_hash(endpoints) -> tuple[str, bool]:
    """The type hash all publishers agree on ('' if none gives one), and whether they conflict."""
    hashes = {str(e.topic_type_hash) for e in endpoints if e.topic_type_hash.version > 0}
    if len(hashes) == 1:
        return hashes.pop(), False
    return '', len(hashes) > 1


class RecorderNode(Node):
    """Records the graph's topics into one bag; :meth:`finish` closes it."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        # The graph's time is the plant's clock topic: log times are simulation times unless the
        # recorder is given use_sim_time:=false. The recorder reads that clock itself (below), so
        # unless use_sim_time is given rclpy's time source, a second subscriber to the clock that
        # builds a message every step, is not started.
        self._use_sim_time = bool(given_parameters(self).get('use_sim_time', True))
        values = declare_schema(self, RECORDER_SCHEMA)
        self._wanted = resolve_topic_names(self, values['topics'], 'topics')
        output = values['output']
        try:
            check_new_bag_directory(output)
        except BagFormatError as exc:
            raise ConfigError('output', str(exc), self.get_name()) from None
        try:
            self._bag = BagWriter(output, compression=values['compression'],
                                  chunk_size=values['chunk_size'],
                                  ros_distro=os.environ.get('ROS_DISTRO') or DEFAULT_ROS_DISTRO)
        except BagFormatError as exc:
            raise ConfigError('output', str(exc), self.get_name()) from None
        except OSError as exc:
            raise ConfigError('output', f"cannot create '{output}': {exc.strerror}",
                              self.get_name()) from None
        self._depth = values['history_depth']
        self._losses = LossCount()
        self._failure: Optional[str] = None     # the line that stopped the recording
        self._subscriptions_lock = threading.Lock()
        self._to_write: queue.SimpleQueue = queue.SimpleQueue()
        self._lookup = installed_lookup()
        self._definitions: dict[str, MessageDefinition] = {}
        self._recorded: dict[str, Subscription] = {}
        self._not_recorded: set[str] = set()   # topics that cannot be recorded (logged once)
        self._warned: set[str | tuple[str, str]] = set()
        self._publisher_counts: dict[str, int] = {}  # per recorded topic, at its last QoS check
        self._waiting_logged = False
        self._finished = False
        # Simulation time is the newest message on this namespace's clock topic (the plant's),
        # read raw here: rclpy's own time source listens to /clock alone, whatever the namespace.
        self._clock_topic = expand_topic_name('clock', self.get_name(), self.get_namespace())
        # In a namespace, "every topic" is every topic of that namespace (one robot's graph).
        namespace = self.get_namespace()
        self._scope = '/' if namespace == '/' else namespace + '/'
        self._sim_ns = 0
        self._clock_seen = False
        # A recorded clock topic is also the recorder's time (one subscription, one delivery per
        # step); only a clock that is not recorded gets a subscription of its own.
        self._clock_recorded = self._use_sim_time and (
            self._wanted is None or self._clock_topic in self._wanted)
        if self._use_sim_time and not self._clock_recorded:
            self.create_subscription(ClockMsg, 'clock', self._on_clock, _CLOCK_QOS, raw=True)
        # Its progress, for a lockstep plant to wait on (recorder_max_lag): the newest recorded
        # clock stamp taken, after each take. Not recorded itself.
        self._progress_topic = expand_topic_name(PROGRESS_TOPIC, self.get_name(),
                                                 self.get_namespace())
        self._progress_pub = (self.create_publisher(ClockMsg, PROGRESS_TOPIC, _PROGRESS_QOS)
                              if self._clock_recorded else None)
        self._progress_ns = 0
        self._writer = threading.Thread(target=self._write_loop, name='recorder_writer',
                                        daemon=True)
        self._writer.start()
        self._receiving = threading.Event()
        self._receiving.set()
        self._receiver = threading.Thread(target=self._receive_loop, name='recorder_receiver',
                                          daemon=True)
        self._receiver.start()
        self._timer = self.create_timer(DISCOVERY_PERIOD, self._discover,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        what = 'all topics' if self._wanted is None else ', '.join(sorted(self._wanted))
        clock = f'simulation time ({self._clock_topic})' if self._use_sim_time else 'wall-clock time'
        self.get_logger().info(f"recording {what} to '{self._bag.path}' "
                               f"({values['compression']} chunks of {values['chunk_size']} bytes, "
                               f'log times in {clock})')

    # configuration
    # state
    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, by topic."""
        return self._bag.counts

    @property
    def subscribed_topics(self) -> list[str]:
        return list(self._recorded)

    # discovery
    def _clock_started(self) -> bool:
        """Without sim time always; with it once a clock message has been taken (t = 0 too: the
        plant's first step, before which a lockstep graph waits for the recorder)."""
        return not self._use_sim_time or self._clock_seen

    def _on_clock(self, data: bytes) -> None:
        self._sim_ns = max(self._sim_ns, leading_stamp_ns(data))
        self._clock_seen = True

    def _now(self) -> int:
        """Log time [ns]: simulation time with use_sim_time, else the wall clock."""
        return self._sim_ns if self._use_sim_time else self.get_clock().now().nanoseconds

    def _discover(self) -> None:
        if self._finished:
            return
        if self._failure is not None:  # the bag failed: stop (run_node then finishes the node)
            self.context.try_shutdown()
            return
        started = self._clock_started()
        if not started:
            if not self._waiting_logged:
                self.get_logger().info(f'use_sim_time is set: waiting for {self._clock_topic} '
                                       'before recording')
                self._waiting_logged = True
            if not self._clock_recorded:
                return
        for name, types in self.get_topic_names_and_types():
            if name in self._recorded or name in self._not_recorded or name == self._progress_topic:
                continue
            if not started and name != self._clock_topic:
                continue  # before the clock starts, only the clock topic (which starts it)
            if self._wanted is None:
                if topic_or_service_is_hidden(name) or not name.startswith(self._scope):
                    continue
            elif name not in self._wanted:
                continue
            if len(types) != 1:
                self._warn_once(name, f"topic '{name}' has several types ({', '.join(types)}); "
                                'not recorded while they differ')
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # no publisher yet: nothing to record, and no offer to adapt to
            self._subscribe(name, types[0], publishers)
        if started:
            self._check_new_publishers()

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warn(text)

    def _definition(self, type_name: str) -> MessageDefinition:
        if type_name not in self._definitions:
            definition = message_definition(type_name, self._lookup)
            if definition.encoding == 'unknown':
                self.get_logger().warn(f"no .msg or .idl definition found for '{type_name}': its "
                                       'schema is left empty (readers cannot decode it)')
            self._definitions[type_name] = definition
        return self._definitions[type_name]

    def _subscribe(self, name: str, type_name: str, publishers) -> None:
        try:
            msg_type = message_class(type_name)
        except BagReadError as exc:
            self._not_recorded.add(name)
            self.get_logger().error(f"topic '{name}' not recorded: {exc}")
            return
        offers = [qos_profile_of(p.qos_profile) for p in publishers]
        request = adapt_request_to_offers(name, offers, self._depth)
        for warning in request.warnings:
            self.get_logger().warn(warning)
        type_hash, conflict = _type_hash(publishers)
        if conflict:
            self.get_logger().warn(f"publishers of '{name}' give different type hashes; "
                                   'topic_type_hash left empty')
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=request.depth,
            reliability=ReliabilityPolicy.RELIABLE if request.reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if request.transient_local
                        else DurabilityPolicy.VOLATILE))
        # The channel exists before the subscription can deliver anything (the writer thread
        # takes its work in order).
        self._to_write.put((self._bag.add_topic, (name, type_name, self._definition(type_name),
                                                  offers, type_hash)))
        self._losses.add(name, request.depth)
        from rclpy.event_handler import SubscriptionEventCallbacks
        events = SubscriptionEventCallbacks(message_lost=functools.partial(self._on_lost, name))
        subscription = self.create_subscription(msg_type, name, self._not_taken_here, qos,
                                                raw=True, event_callbacks=events)
        # The reception thread takes its messages, not the executor (which still serves the
        # subscription's message-lost events, a waitable of the node).
        self._subscriptions.remove(subscription)
        with self._subscriptions_lock:
            self._recorded[name] = subscription
        self.get_logger().info(
            f"subscribed to '{name}' ({type_name}; "
            f"{'reliable' if request.reliable else 'best effort'}, "
            f"{'transient local' if request.transient_local else 'volatile'}, depth {request.depth})")
        if self._wanted is not None and self._wanted <= set(self._recorded):
            self.get_logger().info('all requested topics are subscribed')

    def _check_new_publishers(self) -> None:
        """Warn once per topic about a publisher that joined with a QoS the subscription cannot
        receive from (its messages are not recorded)."""
        for name, subscription in self._recorded.items():
            if ('incompatible', name) in self._warned:
                continue
            count = self.count_publishers(name)  # cheap; the endpoint infos only when it changed
            if self._publisher_counts.get(name) == count:
                continue
            self._publisher_counts[name] = count
            actual = subscription.qos_profile
            for info in self.get_publishers_info_by_topic(name):
                offer = info.qos_profile
                if (offer.reliability == ReliabilityPolicy.BEST_EFFORT
                        and actual.reliability == ReliabilityPolicy.RELIABLE) or (
                        offer.durability == DurabilityPolicy.VOLATILE
                        and actual.durability == DurabilityPolicy.TRANSIENT_LOCAL):
                    self._warned.add(('incompatible', name))
                    self.get_logger().warn(
                        f"a new publisher on '{name}' offers a QoS the recorder's subscription "
                        'does not accept; its messages are not recorded')
                    break

    # messages
    @staticmethod
    def _not_taken_here(_data) -> None:
        """The callback of a recorded topic's subscription: never called (no executor has it)."""

    def _take_pending(self, topic: str, subscription, batch: list) -> int:
        """Take every message waiting on ``topic`` into ``batch`` (for the writer thread)."""
        clock = self._clock_recorded and topic == self._clock_topic
        count = self._losses.taken
        taken = 0
        for data, info in waiting(subscription, lock=False):
            if clock:  # the recorded clock topic is also the recorder's time
                self._on_clock(data)
            count(topic, info.get('publication_sequence_number'))
            batch.append((topic, data, self._now(), time.time_ns()))
            taken += 1
        return taken

    def _take_all(self, subscriptions) -> int:
        """Take what every subscription holds; hand it to the writer thread in one batch."""
        batch: list = []
        taken = sum(self._take_pending(topic, subscription, batch)
                    for topic, subscription in subscriptions)
        if batch:
            self._to_write.put(batch)
        if self._progress_pub is not None and self._sim_ns > self._progress_ns:
            self._progress_ns = self._sim_ns
            try:
                self._progress_pub.publish(clock_bytes(self._sim_ns))
            except Exception:  # noqa: BLE001 - the context is shutting down: nobody waits now
                pass
        return taken

    def _receive_loop(self) -> None:
        """The reception thread: wait on the recorded topics' subscriptions; at each wake-up take
        what every one of them holds (a step's messages arrive together). The subscriptions are
        destroyed only after this thread has ended (:meth:`finish`)."""
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        wait_set = None
        subscriptions: list[tuple[str, Subscription]] = []
        while self._receiving.is_set():
            with self._subscriptions_lock:
                if len(self._recorded) != len(subscriptions):
                    subscriptions = list(self._recorded.items())
                    wait_set = None
            if not subscriptions:
                time.sleep(RECEIVE_WAIT)
                continue
            try:
                if wait_set is None:
                    wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0,
                                              self.context.handle)
                wait_set.clear_entities()
                for _, subscription in subscriptions:
                    wait_set.add_subscription(subscription.handle)
                wait_set.wait(int(RECEIVE_WAIT * 1e9))
                if not wait_set.get_ready_entities('subscription'):
                    continue
            except Exception:  # noqa: BLE001 - the context is shut down: the drain takes the rest
                return
            time.sleep(RECEIVE_BATCH)
            self._take_all(subscriptions)

    def _write_loop(self) -> None:
        """The writer thread: the bag's channels and messages, in the order they were taken."""
        while True:
            item = self._to_write.get()
            if item is None:
                return
            if callable(item[0]):
                if self._failure is None:
                    item[0](*item[1])
                continue
            for topic, data, log_ns, publish_ns in item:
                if self._failure is not None:
                    self._losses.unwritten(topic)
                    continue
                try:
                    self._bag.write(topic, data, log_ns, publish_ns)
                except Exception as exc:  # noqa: BLE001 - OSError (the disk full) above all
                    self._losses.unwritten(topic)
                    why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
                    self._fail(f"cannot write the bag '{self._bag.path}': {why}: recording "
                               'stopped')

    def _fail(self, line: str) -> None:
        """Stop recording for good: one error line; the node's context is shut down from the
        executor's thread (the discovery timer), which ends the run."""
        if self._failure is None:
            self._failure = line
            self.get_logger().error(line)

    def _on_lost(self, topic: str, event) -> None:
        self._losses.lost(topic, event.total_count_change)
        total = self._losses.topics[topic].lost_dds
        self.get_logger().error(f"'{topic}': {event.total_count_change} messages lost in transport "
                                f'(reported by DDS; total {total})')

    def _drain(self) -> int:
        """Take what the subscriptions have received but not yet delivered (the reception thread
        has stopped)."""
        taken = 0
        start = last = time.monotonic()
        while time.monotonic() - start < DRAIN_LIMIT:
            got = self._take_all(list(self._recorded.items()))
            taken += got
            now = time.monotonic()
            if got:
                last = now
            elif now - last >= DRAIN_QUIET:
                break
            else:
                time.sleep(0.01)
        return taken

    def losses(self) -> dict[str, dict]:
        """Per topic: depth, recorded, lost_dds, skipped, before_first, unwritten, reason
        (:meth:`wmr_bag.loss.LossCount.table`)."""
        return self._losses.table(self._bag.counts)

    def report(self) -> dict:
        """What the recorder says of its run (the bring-up's run.json)."""
        return {'bag': self._bag.path, 'history_depth': self._depth, 'failure': self._failure,
                'topics': self.losses()}

    def finish(self) -> int:
        """Stop recording, write what was received, finalize the bag; return the exit status."""
        if self._finished:
            return 0
        self._finished = True
        self._timer.cancel()
        self._receiving.clear()
        self._receiver.join()
        drained = self._drain() if self._failure is None else 0
        self._to_write.put(None)
        self._writer.join()
        for subscription in self._recorded.values():  # nothing more arrives for a closed bag
            for handler in subscription.event_handlers:  # type: ignore[attr-defined]  # a list (rclpy annotates one)
                with contextlib.suppress(Exception):
                    self.remove_waitable(handler)
                    handler.destroy()
            subscription.destroy()
        # After a signal the context is shut down and /rosout cannot be published to: the summary
        # goes to the console through a logger that is not the node's.
        log = self.get_logger() if self.context.ok() else rclpy.logging.get_logger(
            f'{self.get_name()}.summary')
        if self._failure is None:
            try:
                summary = self._bag.close(custom_data(self.losses()))
            except OSError as exc:
                self._fail(f"cannot finalize the bag '{self._bag.path}': {exc.strerror or exc}")
        if self._failure is not None:
            self._bag.abandon()
            log.error(f"bag '{self._bag.path}' not finalized ({self._failure}); its complete "
                      f'chunks: python -m wmr_bag.recovery {self._bag.path} NEW_BAG')
            return 1
        losses = self.losses()
        for topic in summary.topics:
            reason = losses.get(topic.name, {}).get('reason')
            log.info(f'{topic.name}: {topic.message_count} messages ({topic.type})'
                     + (f'; missing: {reason}' if reason else ''))
        log.info(f"bag '{self._bag.path}' closed: {summary.message_count} messages on "
                 f'{len(summary.topics)} topics ({drained} taken after the spin ended; CPU time '
                 f'{time.process_time():.2f} s)')
        return 0


def main(args=None) -> int:
    """``ros2 run wmr_bag recorder --ros-args -p output:=DIR [-p topics:=[...]]``."""
    from rclpy._rclpy_pybind11 import RCLError
    outcome: dict[str, int] = {}

    def after_spin(node: RecorderNode) -> int:
        outcome['status'] = node.finish()
        return outcome['status']

    try:
        return run_node(RecorderNode, args=args, after_spin=after_spin,
                        usage=lambda: node_usage('wmr_bag', 'recorder', __doc__, RECORDER_SCHEMA))
    except RCLError as exc:
        # A signal that shuts the context down while the executor is between two waits makes
        # rclpy raise RCLError ("context is not valid") instead of ExternalShutdownException.
        # The bag has been finalized by then (after_spin ran): that is a normal end.
        if 'status' in outcome:
            return outcome['status']
        # Before the node ran: unparsable --ros-args, or a signal during start-up.
        print(f'[recorder] error: {str(exc).splitlines()[0]}', file=sys.stderr)
        return EXIT_CONFIG


if __name__ == '__main__':
    sys.exit(main())

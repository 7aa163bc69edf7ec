"""Intra-process delivery of the step topics between nodes composed in one process: what rclcpp's
intra-process communication does for C++ nodes (rclpy has none).

With a :class:`Bus` on a context (:func:`enable`, done by the composed loop), a node's step
publisher (:func:`wmr_common.node_support.step_publisher`) publishes each message on DDS, for the
processes outside (the recorder, the monitor, the live view), and hands the same bytes to the step
subscriptions of the nodes on that context, which have no DDS reader: a message between two nodes
of the loop costs a call instead of a DDS delivery, an executor event and a take.

Delivery is never nested in the publisher's call: :meth:`Bus.publish` queues the message, and the
queue is drained by a task on the executor that spins the nodes, so each callback runs to its end
before the next one starts, as with DDS. A drain delivers what was queued when it began and leaves
what those callbacks publish to the next drain, so that timers, services and the stop request are
served between two rounds. Messages published before the executor exists wait for
:func:`attach`. A subscription that joins late gets the newest messages of its topic first, as
the step topics' transient-local history gives them on DDS.

Without a bus (a node in its own process) the step topics are plain DDS publishers and
subscriptions. Within a process with a bus, a publisher on a step topic outside that process is
not heard by the loop's nodes; the plant counts the publishers of its inputs and stops the run
when one is outside (``wmr_dynamics_sim.plant_node``).
"""
from __future__ import annotations

import collections
import weakref
from typing import Any, Callable

_BUSES: 'weakref.WeakKeyDictionary[Any, Bus]' = weakref.WeakKeyDictionary()


class LocalSubscription:
    """A step subscription served by the bus: the fields of rclpy's ``Subscription`` that the
    nodes read."""

    __slots__ = ('node', 'msg_type', 'topic_name', 'callback', 'bus')

    def __init__(self, bus: 'Bus', node, msg_type, topic_name: str, callback: Callable):
        self.bus, self.node, self.msg_type = bus, node, msg_type
        self.topic_name, self.callback = topic_name, callback

    def get_publisher_count(self) -> int:
        """The publishers of the topic on the ROS graph (each bus publisher is one, on DDS)."""
        return self.node.count_publishers(self.topic_name)

    def publishers_outside(self) -> int:
        """The publishers of the topic on the ROS graph that are not on the bus: not heard."""
        return self.get_publisher_count() - self.bus.publishers[self.topic_name]

    def destroy(self) -> None:
        self.bus.unsubscribe(self)


class LocalPublisher:
    """A step publisher: DDS for the processes outside, the bus for the nodes inside."""

    __slots__ = ('publisher', 'topic_name', 'bus')

    def __init__(self, bus: 'Bus', publisher):
        self.bus, self.publisher = bus, publisher
        self.topic_name = publisher.topic_name
        bus.publishers[self.topic_name] += 1

    def publish(self, data: bytes) -> None:
        self.publisher.publish(data)
        self.bus.publish(self.topic_name, data)

    def __getattr__(self, name: str):
        return getattr(self.publisher, name)   # the rest of rclpy's Publisher


class Bus:
    """The step topics of the nodes on one context: topic -> its local subscriptions."""

    def __init__(self, depth: int) -> None:
        self.subscriptions: dict[str, list[LocalSubscription]] = collections.defaultdict(list)
        # the newest ``depth`` messages of each topic, for a subscription that joins later (the
        # transient-local history of the step topics' QoS)
        self.history: dict[str, collections.deque] = collections.defaultdict(
            lambda: collections.deque(maxlen=depth))
        self.publishers: collections.Counter = collections.Counter()
        self._queue: collections.deque = collections.deque()
        self._executor = None
        self._scheduled = False
        self.delivered = 0

    def subscribe(self, node, msg_type, topic_name: str, callback: Callable) -> LocalSubscription:
        subscription = LocalSubscription(self, node, msg_type, topic_name, callback)
        self.subscriptions[topic_name].append(subscription)
        history = self.history.get(topic_name)
        if history:
            self._queue.extend((callback, data) for data in history)
            self._schedule()
        return subscription

    def unsubscribe(self, subscription: LocalSubscription) -> None:
        subscriptions = self.subscriptions.get(subscription.topic_name, [])
        if subscription in subscriptions:
            subscriptions.remove(subscription)

    def publish(self, topic_name: str, data: bytes) -> None:
        self.history[topic_name].append(data)
        subscriptions = self.subscriptions.get(topic_name)
        if not subscriptions:
            return
        queue = self._queue
        for subscription in subscriptions:
            queue.append((subscription.callback, data))
        self._schedule()

    def attach(self, executor) -> None:
        """Deliver on ``executor`` from now on (what was published before it, first)."""
        self._executor = executor
        self._scheduled = False
        if self._queue:
            self._schedule()

    def _schedule(self) -> None:
        if not self._scheduled and self._executor is not None:
            self._scheduled = True
            self._executor.create_task(self._drain)

    def _drain(self) -> None:
        """One round: the messages queued when it began, in order."""
        self._scheduled = False
        queue = self._queue
        for _ in range(len(queue)):
            callback, data = queue.popleft()
            self.delivered += 1
            callback(data)
        if queue:
            self._schedule()


def enable(context, depth: int) -> Bus:
    """The bus of ``context`` (created on the first call) keeping the newest ``depth`` messages of
    each topic: the step topics of the nodes built on it from now on are delivered in the
    process."""
    bus = _BUSES.get(context)
    if bus is None:
        bus = _BUSES[context] = Bus(depth)
    return bus


def bus_of(context) -> Bus | None:
    return _BUSES.get(context)


def attach(context, executor) -> None:
    """Deliver the bus of ``context``, if it has one, on ``executor``."""
    bus = _BUSES.get(context)
    if bus is not None:
        bus.attach(executor)

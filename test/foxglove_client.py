"""A minimal client of the Foxglove WebSocket protocol, written from the protocol's specification
(github.com/foxglove/ws-protocol, docs/spec.md) for the tests, with the ``websockets`` package:
JSON ``serverInfo``, ``advertise`` and ``subscribe``, binary ``Message Data`` (opcode 1: uint32
subscription id, uint64 log time [ns], payload, little endian) and ``Time`` (opcode 2).

By default it offers the subprotocols ``foxglove.sdk.v1`` (what the server of foxglove-sdk 0.30.3
accepts, and the Foxglove app offers) and ``foxglove.websocket.v1`` (the protocol's first name,
which the live view accepts too: wmr_tools.ws_subprotocol); ``subprotocols=`` offers others.
The messages above are the same under both names.

    with FoxgloveClient('ws://127.0.0.1:8765') as client:
        channels = client.wait_for_channels({'/odom'}, timeout=10)
        client.subscribe(['/odom'])
        for topic, log_time, payload in client.messages(timeout=5): ...

Also :func:`protobuf_fields`, a decoder of the protobuf wire format enough for foxglove.FrameTransform.
"""
from __future__ import annotations

import json
import struct
import time

SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
MESSAGE_DATA = 0x01
RESUBSCRIBE_AFTER = 2.0  # s without a message on a new subscription
TIME = 0x02


class FoxgloveClient:
    def __init__(self, url: str, open_timeout: float = 10.0, subprotocols=SUBPROTOCOLS):
        from websockets.sync.client import connect
        self._connection = connect(url, subprotocols=list(subprotocols),
                                   open_timeout=open_timeout, max_size=None)
        self.channels: dict[str, dict] = {}     # topic -> advertised channel
        self.server_info: dict | None = None
        self._subscriptions: dict[int, str] = {}  # subscription id -> topic
        self.times: list[int] = []               # server time broadcasts [ns]
        self._pending: list[tuple[str, int, bytes]] = []
        self.closed = False                      # the server closed the connection
        self._asked: dict[int, tuple[int, float]] = {}  # subscription id -> channel, when asked

    def __enter__(self) -> 'FoxgloveClient':
        self.ws = self._connection.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._connection.__exit__(*exc)

    def _receive(self, timeout: float) -> bool:
        """Handle one frame; False on timeout or once the server has closed the connection."""
        from websockets.exceptions import ConnectionClosed
        if self.closed:
            return False
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return False
        except ConnectionClosed:
            self.closed = True
            return False
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg['op'] == 'serverInfo':
                self.server_info = msg
            elif msg['op'] == 'advertise':
                for channel in msg['channels']:
                    self.channels[channel['topic']] = channel
            elif msg['op'] == 'unadvertise':
                ids = set(msg['channelIds'])
                self.channels = {t: c for t, c in self.channels.items() if c['id'] not in ids}
            return True
        if frame[0] == MESSAGE_DATA:
            sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
            self._asked.pop(sub_id, None)
            self._pending.append((self._subscriptions[sub_id], log_time, bytes(frame[13:])))
        elif frame[0] == TIME:
            self.times.append(struct.unpack_from('<Q', frame, 1)[0])
        return True

    def wait_for_channels(self, topics: set[str], timeout: float) -> dict[str, dict]:
        deadline = time.monotonic() + timeout
        while not topics <= set(self.channels):
            left = deadline - time.monotonic()
            if left <= 0 or self.closed:
                raise AssertionError(f'channels {sorted(topics - set(self.channels))} not advertised '
                                     f'within {timeout} s (advertised: {sorted(self.channels)})')
            self._receive(min(left, 0.5))
        return {t: self.channels[t] for t in topics}

    def subscribe(self, topics) -> None:
        subscriptions = []
        for topic in topics:
            sub_id = len(self._subscriptions) + 1
            self._subscriptions[sub_id] = topic
            subscriptions.append((sub_id, self.channels[topic]['id']))
        self._send_subscriptions(subscriptions)

    def _send_subscriptions(self, subscriptions) -> None:
        """Subscribe: ``subscriptions`` are (subscription id, channel id) pairs."""
        now = time.monotonic()
        for sub_id, channel in subscriptions:
            self._asked[sub_id] = (channel, now)
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': channel} for sub_id, channel in subscriptions]}))

    def _ask_again(self) -> None:
        """foxglove-sdk 0.30.3 can advertise a new channel a moment before it accepts subscriptions
        to it ("attempted to subscribe to unknown channel", seen on a loaded machine): a
        subscription without a message for RESUBSCRIBE_AFTER seconds is asked for again (a server
        that has it already ignores the repeat)."""
        late = [(sub_id, channel) for sub_id, (channel, asked) in self._asked.items()
                if time.monotonic() - asked > RESUBSCRIBE_AFTER]
        if late and not self.closed:
            self._send_subscriptions(late)

    def collect(self, until, timeout: float) -> list[tuple[str, int, bytes]]:
        """Receive until ``until(messages)`` holds, the server closes the connection, or
        ``timeout``; the (topic, log time, payload) of every message received so far."""
        deadline = time.monotonic() + timeout
        while not until(self._pending) and not self.closed and time.monotonic() < deadline:
            self._receive(min(max(deadline - time.monotonic(), 0.01), 0.2))
            self._ask_again()
        return list(self._pending)


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, pos


def protobuf_fields(data: bytes) -> dict[int, list]:
    """field number -> values of a protobuf message: varints as int, 64-bit as float (double),
    length-delimited as bytes (a nested message or a string)."""
    out: dict[int, list] = {}
    pos = 0
    value: int | float | bytes
    while pos < len(data):
        key, pos = _varint(data, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(data, pos)
        elif wire == 1:
            value = struct.unpack_from('<d', data, pos)[0]
            pos += 8
        elif wire == 2:
            length, pos = _varint(data, pos)
            value, pos = data[pos:pos + length], pos + length
        elif wire == 5:
            value = struct.unpack_from('<f', data, pos)[0]
            pos += 4
        else:
            raise ValueError(f'protobuf wire type {wire} not handled')
        out.setdefault(number, []).append(value)
    return out

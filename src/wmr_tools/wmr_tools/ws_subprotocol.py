"""A pass-through in front of the Foxglove SDK's WebSocket server that accepts both names of the
Foxglove WebSocket protocol (no rclpy; docs/nodes.md, "live_view", "Both subprotocol names").

The server of foxglove-sdk 0.30.3 accepts a client only if its handshake offers the subprotocol
``foxglove.sdk.v1`` (or ``foxglove.sdk.v1.1``) and answers anything else with HTTP 400 ("Missing
expected sec-websocket-protocol header"); the SDK has no option to change that (its Rust
``websocket::handshake`` hard-codes the names). Foxglove's own protocol library
(``@foxglove/ws-protocol`` 0.8.0), Lichtblick and older Foxglove apps offer only the protocol's
first name, ``foxglove.websocket.v1``, for the same messages.

:class:`SubprotocolGate` listens on the live view's address and forwards each connection to the
SDK's server on loopback. It reads only the HTTP upgrade request and its answer:

- a request offering a name the SDK accepts is forwarded unchanged;
- a request offering ``foxglove.websocket.v1`` and none of those gets that name replaced by
  ``foxglove.sdk.v1`` on the way in, and the server's ``101 Switching Protocols`` gets it back on
  the way out (a client fails a connection whose server selects a name it did not offer; the
  ``Sec-WebSocket-Accept`` key does not depend on the subprotocol, so the answer stays valid);
- a request offering neither is answered ``400 Bad Request`` with the reason, and
  ``on_refusal`` is called with it; so is an answer of the server other than 101.

After the upgrade it copies bytes both ways without reading them. The functions
:func:`decide` and :func:`rename_answer` are the handshake rules, tested alone.
"""
from __future__ import annotations

import asyncio
import socket
import threading
from dataclasses import dataclass
from typing import Callable, Optional

SDK_SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.sdk.v1.1')   # what foxglove-sdk 0.30.3 accepts
RENAMED = {'foxglove.websocket.v1': 'foxglove.sdk.v1'}         # the same messages, another name
ACCEPTED = SDK_SUBPROTOCOLS + tuple(RENAMED)
PROTOCOL_HEADER = b'sec-websocket-protocol'
HEAD_END = b'\r\n\r\n'
MAX_HEAD = 16384            # bytes of an HTTP head
HANDSHAKE_TIMEOUT = 10.0    # s to receive a head
CHUNK = 65536
CLOSE_GRACE = 2.0         # s the other direction may go on after one side has closed


class HandshakeError(ValueError):
    """An upgrade request that is not forwarded; ``str()`` is the reason sent to the client."""


@dataclass(frozen=True)
class Decision:
    """What to do with an upgrade request: forward ``head`` (maybe rewritten) to the server and,
    when ``answer_as`` is set, rename the server's selected subprotocol to it in the answer."""

    head: bytes
    offered: tuple[str, ...]
    answer_as: Optional[str] = None


def _lines(head: bytes) -> list[bytes]:
    if not head.endswith(HEAD_END):
        raise HandshakeError('incomplete HTTP head')
    return head[:-len(HEAD_END)].split(b'\r\n')


def _header_name(line: bytes) -> bytes:
    return line.split(b':', 1)[0].strip().lower()


def offered_subprotocols(head: bytes) -> tuple[str, ...]:
    """The subprotocols an upgrade request offers, in its order (every Sec-WebSocket-Protocol
    header, comma-separated values)."""
    names: list[str] = []
    for line in _lines(head)[1:]:
        if b':' in line and _header_name(line) == PROTOCOL_HEADER:
            value = line.split(b':', 1)[1].decode('latin-1')
            names += [v.strip() for v in value.split(',') if v.strip()]
    return tuple(names)


def _with_protocol(head: bytes, name: str) -> bytes:
    """``head`` with its Sec-WebSocket-Protocol headers replaced by one naming ``name``."""
    lines = _lines(head)
    kept = [lines[0]] + [line for line in lines[1:]
                         if not (b':' in line and _header_name(line) == PROTOCOL_HEADER)]
    kept.append(b'Sec-WebSocket-Protocol: ' + name.encode('latin-1'))
    return b'\r\n'.join(kept) + HEAD_END


def decide(head: bytes) -> Decision:
    """The rule for one upgrade request (its head, up to and including the blank line).

    Raises :class:`HandshakeError` (the reason) when it offers none of :data:`ACCEPTED`."""
    offered = offered_subprotocols(head)
    if any(name in SDK_SUBPROTOCOLS for name in offered):
        return Decision(head, offered)
    for name in offered:
        if name in RENAMED:
            return Decision(_with_protocol(head, RENAMED[name]), offered, answer_as=name)
    what = ', '.join(offered) if offered else 'no subprotocol'
    raise HandshakeError(f'the client offers {what}; accepted: {", ".join(ACCEPTED)}')


def answer_status(head: bytes) -> tuple[int, str]:
    """(status code, status line) of an HTTP answer's head."""
    line = _lines(head)[0].decode('latin-1')
    parts = line.split(' ', 2)
    try:
        return int(parts[1]), line
    except (IndexError, ValueError):
        raise HandshakeError(f'not an HTTP status line: {line!r}') from None


def rename_answer(head: bytes, answer_as: str) -> bytes:
    """The server's ``101`` answer with its selected subprotocol replaced by ``answer_as``."""
    return _with_protocol(head, answer_as)


def refusal(reason: str) -> bytes:
    body = (reason + '\n').encode('utf-8')
    return (b'HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain; charset=utf-8\r\n'
            b'Connection: close\r\nContent-Length: ' + str(len(body)).encode() + HEAD_END + body)


class SubprotocolGate:
    """Listens on ``host:port`` (0: any free port; :attr:`port` is the one taken) and forwards
    every connection to ``127.0.0.1:upstream_port`` by the rules above, in a thread of its own.
    ``on_refusal(peer, reason)`` and ``on_connect(peer, subprotocol, forwarded_as)`` are called
    from that thread. :meth:`stop` closes the listener and every connection."""

    def __init__(self, host: str, port: int, upstream_port: int,
                 on_refusal: Callable[[str, str], None],
                 on_connect: Optional[Callable[[str, str, str], None]] = None):
        self._upstream_port = upstream_port
        self._on_refusal = on_refusal
        self._on_connect = on_connect or (lambda *_: None)
        self._loop = asyncio.new_event_loop()
        self._tasks: set[asyncio.Task] = set()
        self.bytes_to_clients = 0
        self.refused = 0
        try:   # bound here, so that a busy port is an error of the constructor
            self._server = self._loop.run_until_complete(
                asyncio.start_server(self._handle, host, port, reuse_address=True))
        except BaseException:
            self._loop.close()
            raise
        self.port = self._server.sockets[0].getsockname()[1]
        self._thread = threading.Thread(target=self._loop.run_forever, name='subprotocol-gate',
                                        daemon=True)
        self._thread.start()

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None  # a coroutine of the loop's server
        self._tasks.add(task)
        peer = '%s:%s' % writer.get_extra_info('peername')[:2]
        upstream_writer = None
        try:
            _nodelay(writer)
            try:
                head = await asyncio.wait_for(reader.readuntil(HEAD_END), HANDSHAKE_TIMEOUT)
                decision = decide(head)
            except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, asyncio.TimeoutError,
                    ConnectionError):
                return   # gone, or no HTTP head within the time: nothing to answer
            except HandshakeError as exc:
                self.refused += 1
                self._on_refusal(peer, str(exc))
                writer.write(refusal(str(exc)))
                await writer.drain()
                return
            upstream_reader, upstream_writer = await asyncio.open_connection(
                '127.0.0.1', self._upstream_port)
            _nodelay(upstream_writer)
            upstream_writer.write(decision.head)
            await upstream_writer.drain()
            answer = await asyncio.wait_for(upstream_reader.readuntil(HEAD_END), HANDSHAKE_TIMEOUT)
            status, line = answer_status(answer)
            if status != 101:
                body = await _some(upstream_reader)
                self.refused += 1
                self._on_refusal(peer, f'the server answered {line!r}: {body.strip()!r} '
                                       f'(offered: {", ".join(decision.offered) or "nothing"})')
                writer.write(answer + body)
                await writer.drain()
                return
            if decision.answer_as is not None:
                answer = rename_answer(answer, decision.answer_as)
            writer.write(answer)
            await writer.drain()
            sdk_offered = next((n for n in decision.offered if n in SDK_SUBPROTOCOLS), '?')
            chosen = decision.answer_as or sdk_offered
            self._on_connect(peer, chosen, RENAMED.get(chosen, chosen))
            await _pipe(reader, upstream_writer, upstream_reader, writer, self)
        except (ConnectionError, asyncio.IncompleteReadError, asyncio.TimeoutError,
                HandshakeError, OSError):
            pass
        except asyncio.CancelledError:
            pass   # stop(): the connection ends here, not as an error of the loop
        finally:
            for w in (writer, upstream_writer):
                if w is not None:
                    w.close()
            self._tasks.discard(task)

    def stop(self) -> None:
        if not self._loop.is_running():
            return

        async def close():
            self._server.close()
            for task in list(self._tasks):
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
        asyncio.run_coroutine_threadsafe(close(), self._loop).result(timeout=5)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)
        self._loop.close()


def _nodelay(writer: asyncio.StreamWriter) -> None:
    sock = writer.get_extra_info('socket')
    if sock is not None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


async def _some(reader: asyncio.StreamReader) -> bytes:
    """What the server sends after a refusal's head, within a moment."""
    try:
        return await asyncio.wait_for(reader.read(4096), 1.0)
    except (asyncio.TimeoutError, ConnectionError):
        return b''


async def _pipe(client_reader, upstream_writer, upstream_reader, client_writer, gate) -> None:
    """Copy bytes both ways until either side closes."""
    async def copy(source, sink, count: bool):
        while True:
            data = await source.read(CHUNK)
            if not data:
                break
            sink.write(data)
            if count:
                gate.bytes_to_clients += len(data)
            await sink.drain()
        if sink.can_write_eof():
            sink.write_eof()

    tasks = [asyncio.ensure_future(copy(client_reader, upstream_writer, False)),
             asyncio.ensure_future(copy(upstream_reader, client_writer, True))]
    try:
        _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        if pending:   # one side closed: the other's last bytes (a close frame) still go through
            await asyncio.wait(pending, timeout=CLOSE_GRACE)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

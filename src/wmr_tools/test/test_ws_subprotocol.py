"""The handshake rules of the live view's gate (wmr_tools.ws_subprotocol), against upgrade
requests written here by hand (RFC 6455 section 4.1 and 4.2.2), and the gate in front of a
stand-in server that answers as foxglove-sdk 0.30.3 does (101 with ``foxglove.sdk.v1`` when it is
offered, else 400 "Missing expected sec-websocket-protocol header")."""
import socket
import threading

import pytest

from wmr_tools.ws_subprotocol import (HandshakeError, SubprotocolGate, decide, offered_subprotocols,
                                         rename_answer)

KEY = 'dGhlIHNhbXBsZSBub25jZQ=='      # RFC 6455's example key
ACCEPT = 's3pPLMBiTxaQ9kYGzzhZRbK+xOo='  # ... and its Sec-WebSocket-Accept


def request(*protocol_headers: str) -> bytes:
    lines = ['GET / HTTP/1.1', 'Host: 127.0.0.1:8765', 'Upgrade: websocket', 'Connection: Upgrade',
             f'Sec-WebSocket-Key: {KEY}', 'Sec-WebSocket-Version: 13']
    lines += [f'Sec-WebSocket-Protocol: {v}' for v in protocol_headers]
    return ('\r\n'.join(lines) + '\r\n\r\n').encode()


def headers(head: bytes) -> list[tuple[str, str]]:
    return [(k.strip().lower(), v.strip()) for k, v in
            (line.split(':', 1) for line in head.decode().split('\r\n')[1:] if ':' in line)]


def test_a_name_the_sdk_accepts_is_forwarded_unchanged():
    for offered in (['foxglove.sdk.v1'], ['foxglove.sdk.v1.1'],
                    ['foxglove.websocket.v1, foxglove.sdk.v1'], ['foxglove.websocket.v1', 'foxglove.sdk.v1']):
        head = request(*offered)
        decision = decide(head)
        assert decision.head == head and decision.answer_as is None, offered


def test_the_first_name_alone_is_renamed_on_the_way_in_and_back_on_the_way_out():
    head = request('foxglove.websocket.v1')
    decision = decide(head)
    assert decision.answer_as == 'foxglove.websocket.v1'
    assert offered_subprotocols(decision.head) == ('foxglove.sdk.v1',)
    # every other header and the request line as they were
    assert decision.head.split(b'\r\n')[0] == b'GET / HTTP/1.1'
    assert ([h for h in headers(decision.head) if h[0] != 'sec-websocket-protocol']
            == [h for h in headers(head) if h[0] != 'sec-websocket-protocol'])
    answer = (b'HTTP/1.1 101 Switching Protocols\r\nconnection: Upgrade\r\nupgrade: websocket\r\n'
              b'sec-websocket-accept: ' + ACCEPT.encode() + b'\r\n'
              b'sec-websocket-protocol: foxglove.sdk.v1\r\n\r\n')
    renamed = rename_answer(answer, 'foxglove.websocket.v1')
    assert dict(headers(renamed)) == {'connection': 'Upgrade', 'upgrade': 'websocket',
                                      'sec-websocket-accept': ACCEPT,
                                      'sec-websocket-protocol': 'foxglove.websocket.v1'}
    assert renamed.startswith(b'HTTP/1.1 101 Switching Protocols\r\n')


@pytest.mark.parametrize('offered', [(), ('foxglove.websocket.v2',), ('chat, superchat',)])
def test_any_other_offer_is_refused_with_the_reason(offered):
    with pytest.raises(HandshakeError) as info:
        decide(request(*offered))
    reason = str(info.value)
    assert ('no subprotocol' in reason) if not offered else all(
        name.strip() in reason for o in offered for name in o.split(','))
    assert 'foxglove.sdk.v1' in reason and 'foxglove.websocket.v1' in reason


class StandIn:
    """A server answering as foxglove-sdk 0.30.3 (handshake.rs) and then echoing bytes."""

    def __init__(self):
        self.sock = socket.create_server(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.heads: list[bytes] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._one, args=(conn,), daemon=True).start()

    def _one(self, conn):
        head = b''
        while not head.endswith(b'\r\n\r\n'):
            head += conn.recv(1)
        self.heads.append(head)
        offered = offered_subprotocols(head)
        if 'foxglove.sdk.v1' in offered:
            conn.sendall(b'HTTP/1.1 101 Switching Protocols\r\nsec-websocket-accept: '
                         + ACCEPT.encode() + b'\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n')
            while data := conn.recv(4096):
                conn.sendall(data)
        else:
            body = b'Missing expected sec-websocket-protocol header'
            conn.sendall(b'HTTP/1.1 400 Bad Request\r\ncontent-length: %d\r\n\r\n' % len(body) + body)
        conn.close()


def exchange(port: int, head: bytes, then: bytes = b'') -> bytes:
    with socket.create_connection(('127.0.0.1', port), timeout=5) as s:
        s.sendall(head)
        answer = b''
        while b'\r\n\r\n' not in answer:
            answer += s.recv(4096)
        if then:
            s.sendall(then)
            while not answer.endswith(then):
                answer += s.recv(4096)
        else:
            try:
                while chunk := s.recv(4096):
                    answer += chunk
            except socket.timeout:
                pass
        return answer


def test_the_gate_in_front_of_the_sdk_s_rule():
    server = StandIn()
    refusals, connections = [], []
    gate = SubprotocolGate('127.0.0.1', 0, server.port, lambda *a: refusals.append(a),
                           lambda *a: connections.append(a))
    try:
        # the first name alone: the server sees foxglove.sdk.v1, the client gets its own name back,
        # and the bytes after the upgrade go both ways untouched
        answer = exchange(gate.port, request('foxglove.websocket.v1'), then=b'\x81\x02hi')
        assert offered_subprotocols(server.heads[-1]) == ('foxglove.sdk.v1',)
        assert answer.startswith(b'HTTP/1.1 101 ')
        head = answer.split(b'\r\n\r\n')[0] + b'\r\n\r\n'
        assert ('sec-websocket-protocol', 'foxglove.websocket.v1') in headers(head)
        assert answer.endswith(b'\r\n\r\n\x81\x02hi')
        assert connections[-1][1:] == ('foxglove.websocket.v1', 'foxglove.sdk.v1')
        # the current name: forwarded as it came
        exchange(gate.port, request('foxglove.sdk.v1'), then=b'x')
        assert server.heads[-1] == request('foxglove.sdk.v1')
        # neither: refused by the gate, the server never asked
        seen = len(server.heads)
        answer = exchange(gate.port, request('foxglove.websocket.v2'))
        assert answer.startswith(b'HTTP/1.1 400 Bad Request\r\n')
        assert b'the client offers foxglove.websocket.v2' in answer
        assert len(server.heads) == seen
        assert len(refusals) == 1 and 'foxglove.websocket.v2' in refusals[0][1]
        assert refusals[0][0].startswith('127.0.0.1:')
    finally:
        gate.stop()
        server.sock.close()


def test_a_busy_port_is_an_oserror_of_the_constructor():
    with socket.create_server(('127.0.0.1', 0)) as busy:
        with pytest.raises(OSError):
            SubprotocolGate('127.0.0.1', busy.getsockname()[1], 1, lambda *a: None)

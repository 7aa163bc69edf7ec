"""A Foxglove client for the live view's benchmark (``scripts/benchmark.sh --live-view``): connects
to the live view, subscribes to every channel it advertises (as Foxglove does for the panels of a
layout) and reads every message until the server goes away or SIGTERM; prints
``{"messages": N, "bytes": B, "channels": C}``.

    python benchmarks/bench_live_client.py --url ws://127.0.0.1:8765 [--wait 60]
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']


def main(argv=None) -> int:
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='bench_live_client', description=__doc__.split('\n\n')[0])
    parser.add_argument('--url', default='ws://127.0.0.1:8765')
    parser.add_argument('--wait', type=float, default=60.0, help='seconds to wait for the server')
    args = parser.parse_args(argv)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    deadline = time.monotonic() + args.wait
    ws = None
    while ws is None and not stop:
        try:
            ws = connect(args.url, subprotocols=SUBPROTOCOLS,  # type: ignore[arg-type]  # Subprotocol: a NewType of str
                         max_size=None).__enter__()
        except OSError:
            if time.monotonic() > deadline:
                print(f'bench_live_client: no server at {args.url}', file=sys.stderr)
                return 1
            time.sleep(0.2)
    messages = size = 0
    subscribed: set[int] = set()
    try:
        while not stop:
            assert ws is not None  # the loop above ends without a connection only on stop
            try:
                frame = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'advertise':
                    new = [c['id'] for c in msg['channels'] if c['id'] not in subscribed]
                    subscribed.update(new)
                    ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                        {'id': cid, 'channelId': cid} for cid in new]}))
            elif frame[:1] == b'\x01':
                messages += 1
                size += len(frame)
    except ConnectionClosed:
        pass
    finally:
        if ws is not None:
            ws.close()
    print(json.dumps({'messages': messages, 'bytes': size, 'channels': len(subscribed)}))
    return 0


if __name__ == '__main__':
    sys.exit(main())

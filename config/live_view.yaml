# The live view: serves the graph's topics to Foxglove over the Foxglove WebSocket protocol
# (docs/nodes.md, "live_view"). Connect Foxglove to ws://<host>:<port>.
/**/live_view:
  ros__parameters:
    host: 127.0.0.1            # interface the WebSocket server listens on (0.0.0.0: every interface)
    port: 8765                 # Foxglove's default; 0: any free port (the node logs the one it took)
    topics: []                 # empty: every topic of the graph's namespace, as the recorder
    max_rate: 50.0             # Hz of wall time: at most this many messages per topic are sent to
                               # the clients (the newest one skipped is sent when the interval ends);
                               # 0: every message

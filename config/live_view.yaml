# The live view: serves the graph's topics to Foxglove over the Foxglove WebSocket protocol
# (docs/nodes.md, "live_view"). Connect Foxglove to ws://<host>:<port>.
/**/live_view:
  ros__parameters:
    host: 127.0.0.1            # interface the WebSocket server listens on (0.0.0.0: every interface)
    port: 8765                 # Foxglove's default; 0: any free port (the node logs the one it took)
    # What the layout docs/foxglove/wmr_layout.json reads. Each per-step topic served costs the
    # graph one more delivery per step (docs/results.md, "Live view"); []: every topic of the
    # graph's namespace, as the recorder.
    topics: [odom, wheel_states, supervisor/state, reference_path, reference_events, robot_description]
    max_rate: 20.0             # Hz of wall time: this often the newest message of each topic is
                               # taken and sent (no work per step); 0: every message of every
                               # topic, by a callback each (slower for the graph: docs/results.md)
    latched_topics: [reference_path, reference_events, robot_description]   # reliable, transient
                                                                            # local, every message

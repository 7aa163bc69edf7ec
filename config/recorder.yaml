/**/recorder:
  ros__parameters:
    output: ''                 # bag directory (must not exist); set by scripts/run_scenario.sh
    topics: []                 # empty: every topic of the graph
    compression: zstd          # zstd | lz4 | none
    chunk_size: 1048576        # bytes
    history_depth: 1000        # messages of a topic the recorder may fall behind (10000 made the
                               # publishers 2-3x slower in lockstep: docs/faults.md)

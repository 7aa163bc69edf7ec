/**/recorder:
  ros__parameters:
    output: ''                 # bag directory (must not exist); set by scripts/run_scenario.sh
    topics: []                 # empty: every topic of the graph
    compression: zstd          # zstd | lz4 | none
    chunk_size: 1048576        # bytes

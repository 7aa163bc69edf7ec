# Scheme 2 of the paper: Controller 1 alone, the same supervisor with a one-mode automaton.
/**/supervisor:
  ros__parameters:
    automaton:
      initial_mode: track
      modes: [track]
      mode:
        track: {controller: position_controller}
      edges: []
    service_timeout: 10.0      # s (wall): waiting for each service at start-up, and each call

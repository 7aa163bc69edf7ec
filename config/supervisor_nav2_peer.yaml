# The Nav2 peer: Nav2's Rotation Shim around Regulated Pure Pursuit (controller nav2_peer_controller,
# config/controllers.yaml) alone, the same supervisor with a one-mode automaton (as Scheme 2). It
# follows /reference_path and ignores the time-stamped reference; the reference is never held.
/**/supervisor:
  ros__parameters:
    automaton:
      initial_mode: follow
      modes: [follow]
      mode:
        follow: {controller: nav2_peer_controller}
      edges: []
    service_timeout: 10.0      # s (wall): waiting for each service and the path at start-up, and each call

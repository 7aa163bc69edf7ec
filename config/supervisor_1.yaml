# Scheme 1 of the paper: the hybrid automaton of Fig. 4.
#   track --(the reference heading jumps: a corner, and MLF)--> turn      reset: hold the reference
#   turn  --(heading on the new one, at rest, and MLF)-------------> track     reset: release it
# Guards are conjunctions of "<signal> <op> <number>" and "mlf" (docs/architecture.md lists the signals).
/**/supervisor:
  ros__parameters:
    automaton:
      initial_mode: track
      modes: [track, turn]
      mode:
        track: {controller: position_controller}
        turn: {controller: heading_controller}
      edges: [corner, aligned]
      edge:
        corner:
          from: track
          to: turn
          priority: 0
          guard: ["reference_heading_rate > 10.0", "mlf"]
          reset: [hold_reference]
        aligned:
          from: turn
          to: track
          priority: 0
          guard: ["abs_heading_error < 0.01", "abs_heading_rate < 0.05", "speed < 0.02", "mlf"]
          reset: [release_reference]
    mlf:
      abs_tolerance: 1.0e-4    # V_end may exceed the previous V_end by abs + rel * V_prev
      rel_tolerance: 1.0e-2
    service_timeout: 10.0      # s (wall): waiting for each service at start-up, and each enable / hold call

# A three-mode automaton, defined here and run by the same supervisor core without a code change:
#   track  --(sharp change of the reference heading, MLF)--> turn     reset: hold the reference
#   turn   --(heading close to the new one, MLF)-----------> settle   reset: release it
#   settle --(0.5 s in the mode and P_c close to the reference, MLF)--> track
# track and settle both use Controller 1 (position), turn uses Controller 2 (heading).
# Guards are conjunctions of "<signal> <op> <number>" and "mlf" (wmr_supervisor.automaton).
/**/supervisor:
  ros__parameters:
    automaton:
      initial_mode: track
      modes: [track, turn, settle]
      mode:
        track: {controller: position_controller}
        turn: {controller: heading_controller}
        settle: {controller: position_controller}
      edges: [corner, aligned, settled]
      edge:
        corner:
          from: track
          to: turn
          priority: 0
          guard: ["abs_heading_error > 0.5", "mlf"]
          reset: [hold_reference]
        aligned:
          from: turn
          to: settle
          priority: 0
          guard: ["abs_heading_error < 0.05", "mlf"]
          reset: [release_reference]
        settled:
          from: settle
          to: track
          priority: 0
          guard: ["time_in_mode >= 0.5", "position_error < 0.05", "mlf"]
          reset: []
    mlf:
      abs_tolerance: 1.0e-6    # V_end may exceed the previous V_end by abs + rel * V_prev (rounding)
      rel_tolerance: 1.0e-3
    service_timeout: 10.0      # s (wall): waiting for each service at start-up, and each enable / hold call

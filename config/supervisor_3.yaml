# Scheme 3: the corner taken at a chosen speed, its turn planned ahead from the reference's corners.
#   track    --(the turn window of the next corner is 0.2 s ahead, MLF)--> approach
#                                                   reset: corner_rate R (the reference slows to R)
#   approach --(the turn window begins, MLF)-----------------------------> turn      (Controller 2)
#   turn     --(the turn window has ended, MLF)---------------------------> leave
#                                                   reset: full_rate (the reference speeds up again)
#   leave    --(0.5 s in the mode, MLF)-----------------------------------> track
# At corner rate R the reference's heading turns ahead of each corner, accelerating and braking at
# the angular-acceleration limit over a window centred on the corner (docs/architecture.md, "The
# reference rate at a corner"); Controller 2 follows that heading and the robot cuts the corner.
# R is the one parameter that trades corner overshoot for time (docs/results.md, "Scheme 3").
# Guards are conjunctions of "<signal> <op> <number>" and "mlf" (wmr_supervisor.signals).
/**/supervisor:
  ros__parameters:
    automaton:
      initial_mode: track
      modes: [track, approach, turn, leave]
      mode:
        track: {controller: position_controller}
        approach: {controller: position_controller}
        turn: {controller: heading_controller}
        leave: {controller: position_controller}
      edges: [slow, begin_turn, end_turn, resume]
      edge:
        slow:
          from: track
          to: approach
          guard: ["time_to_turn <= 0.2", "mlf"]
          reset: ["corner_rate 0.75"]
        begin_turn:
          from: approach
          to: turn
          guard: ["time_to_turn <= 0.0", "mlf"]
        end_turn:
          from: turn
          to: leave
          guard: ["time_past_turn >= 0.0", "mlf"]
          reset: [full_rate]
        resume:
          from: leave
          to: track
          guard: ["time_in_mode >= 0.5", "mlf"]
    mlf:
      abs_tolerance: 1.0e-4    # V_end may exceed the previous V_end by abs + rel * V_prev
      rel_tolerance: 1.0e-2
    service_timeout: 10.0      # s (wall): waiting for each service at start-up, and each call

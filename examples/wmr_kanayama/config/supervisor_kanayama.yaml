# Kanayama's kinematic tracking controller (package wmr_kanayama, kind kanayama) in Scheme 1's
# automaton: it tracks, and Controller 2 (heading_controller, config/controllers.yaml) turns on the
# spot at each corner with the reference held, as in Scheme 1.
#   track --(the reference heading jumps: a corner, and MLF)--> turn      reset: hold the reference
#   turn  --(heading on the new one, at rest, and MLF)-------------> track     reset: release it
# Kanayama's law alone does not bring the robot to rest at the goal: with the reference at rest
# (v_r = 0) it corrects e_x only, and a lateral error left by a corner stays.
#
# The file is the whole scheme: the supervisor's automaton and the parameter block of the
# controller it adds (a scheme's file is given to its controllers too, after
# config/controllers.yaml: wmr_scenario.node_files).
#   ros2 run wmr_bringup run --trajectory dense --scheme-file examples/wmr_kanayama/config/supervisor_kanayama.yaml --out DIR
#   python -m wmr_analysis.offline --trajectory dense --scheme-file examples/wmr_kanayama/config/supervisor_kanayama.yaml
/**/supervisor:
  ros__parameters:
    automaton:
      initial_mode: track
      modes: [track, turn]
      mode:
        track: {controller: kanayama_controller}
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
    service_timeout: 10.0      # s (wall): waiting for each service at start-up, and each call
/**/kanayama_controller:
  ros__parameters:
    kind: kanayama
    k_x: 10.0              # 1/s
    k_y: 64.0              # 1/m^2
    k_theta: 16.0          # 1/m    (2 sqrt(k_y): critically damped for small errors)
    inner_loop:
      time_constant: [0.05, 0.05]   # s, T_v and T_omega (as the Nav2 peer's)
    disturbance_compensation: true
    disturbance_gain: 1.0

# A search space for scripts/tune.sh: Scheme 3's corner rate (the progress rate of the reference
# while it turns at a corner: supervisor_3.yaml's corner_rate reset), the heading controller's
# gains on phi (kp[1], kd[1]) and the observer's weight of the newest residual of both controllers.
#   scripts/tune.sh --study config/studies/robustness.yaml --scheme 3 \
#     --space config/studies/tune_scheme3.yaml --trajectory dense --trials 16 --samples 16 --out DIR
# Each key is NODE.PARAMETER (NODE.PARAMETER[i]: one element of an array) with [low, high], or
# {range: [low, high], log: true} for a search on a log scale.
parameters:
  supervisor.corner_rate: [0.5, 1.0]
  heading_controller.kp[1]: [10.0, 60.0]     # 1/s^2, on phi (default 25)
  heading_controller.kd[1]: [5.0, 20.0]      # 1/s, on phi (default 10)
  position_controller.disturbance_gain: {range: [0.05, 1.0], log: true}
  heading_controller.disturbance_gain: {range: [0.05, 1.0], log: true}

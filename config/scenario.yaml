# What "done" means for a run, and how corners are measured; read by the scenario monitor,
# the offline runner and the analysis.
/**:
  ros__parameters:
    scenario:
      goal_tolerance: 0.02   # m: the goal is reached when the reference has ended and P_c is this
                             # close to the goal (the paper's "time to reach the goal")
      # A run is complete when, the goal reached, the robot is at rest there: |v| < rest_speed and
      # |omega| < rest_rate at the same step (wmr_common.protocol.run_complete).
      rest_speed: 0.01       # m/s. Under Controller 1's position loop (omega_n = 2 rad/s,
                             # critically damped) a robot released at speed v goes at most
                             # v / (e omega_n) further: 1.8 mm from 0.01 m/s, a tenth of
                             # goal_tolerance, so it stays within the tolerance once at rest there.
      rest_rate: 0.05        # rad/s: the rate at which Scheme 1's automaton counts a turn as ended
                             # (config/supervisor_1.yaml); it moves P_c (d = 1 cm off the axle) at
                             # 0.5 mm/s; with |v| < rest_speed the wheels turn below
                             # (0.01 + b 0.05) / r = 0.5 rad/s.
      settle_time: 20.0      # s (simulated) allowed after the reference ends to come to rest at the
                             # goal; later the run has failed (not settled)
      corner_window: 1.5     # m: overshoot counts the samples whose closest point of the path lies
                             # within this distance of a corner, along the path (half a dense leg)

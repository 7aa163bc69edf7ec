# What "done" means for a run, and how corners are measured; read by the scenario monitor,
# the offline runner and the analysis.
/**:
  ros__parameters:
    scenario:
      goal_tolerance: 0.02   # m: complete when the reference has ended and P_c is this close to the goal
      settle_time: 20.0      # s (simulated) allowed after the reference ends
      corner_window: 1.5     # m: overshoot counts the samples whose closest point of the path lies
                             # within this distance of a corner, along the path (half a dense leg)

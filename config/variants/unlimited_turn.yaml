# Variant: the turn on the spot not held to the paper's 3 rad/s^2 (Controller 2 only); every other
# limit as in config/robot.yaml. Used by the experiment to show where the paper's Scheme 1 times
# come from (docs/results.md).
/**/heading_controller:
  ros__parameters:
    limits:
      max_angular_accel: 1000.0   # rad/s^2: in effect unlimited

# Variant: the second-order disturbance observer (disturbance_bandwidth; docs/derivation.md,
# "The disturbance observer") in every controller instead of the one-period residual, its
# bandwidth chosen from the robustness study's wheel-rate noise (docs/results.md, "Where the
# excess comes from"): 200 rad/s, a time constant of 5 ms, the measurement noise in the estimate
# some 25 times smaller than the one-period observer's.
/**/position_controller:
  ros__parameters:
    disturbance_bandwidth: 200.0
/**/heading_controller:
  ros__parameters:
    disturbance_bandwidth: 200.0
/**/nav2_peer_controller:
  ros__parameters:
    disturbance_bandwidth: 200.0

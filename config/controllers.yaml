# Outer loops nu = y_r'' - K_d e' - K_p e of the input-output linearised controllers (eqs. 8, 9, 11).
# The supervisor reads these gains from the controller nodes for its Lyapunov functions.
# Every controller node also has supervisor_timeout: the simulated time without a new supervisor state
# after which it stops commanding (the plant then applies zero torque after its command_timeout;
# docs/faults.md, "Fail-safe").
/**/position_controller:       # Controller 1, output Y = (x_c, y_c)
  ros__parameters:
    kind: position
    supervisor_timeout: 0.5    # s (simulated), 500 steps without a new supervisor state
    kp: [4.0, 4.0]             # 1/s^2, x and y
    kd: [4.0, 4.0]             # 1/s    (critically damped, omega_n = 2 rad/s; with omega_n >= 3 the
                               #         loop saturated at a corner of Scheme 2 winds up and the
                               #         sparse run does not complete: docs/results.md)
/**/heading_controller:        # Controller 2, output Y = (eta, phi)
  ros__parameters:
    kind: heading
    supervisor_timeout: 0.5    # s (simulated), 500 steps without a new supervisor state
    kp: [100.0, 25.0]          # 1/s^2, eta and phi
    kd: [20.0, 10.0]           # 1/s    (critically damped, omega_n = 10 and 5 rad/s: the robot
                               #         stops at the corner before it has turned much)
# Both controllers estimate the unmodelled disturbance (friction) from the last period and
# compensate it (disturbance_compensation, disturbance_gain; docs/results.md shows the
# controllers as printed in the paper, without it).
# The Nav2 peer (docs/results.md, "The Nav2 peer"): Nav2's Rotation Shim controller around
# Regulated Pure Pursuit (branch jazzy), kinematic, through a first-order inner loop on (v, omega)
# on the same model, limits and torque map as Controllers 1 and 2. Nav2's documented defaults except
# where marked; the maximum speed (RPP desired_linear_vel) and the shim's max_angular_accel are the
# paper's limits.max_speed and limits.max_angular_accel (config/robot.yaml).
/**/nav2_peer_controller:
  ros__parameters:
    kind: nav2_peer
    supervisor_timeout: 0.5    # s (simulated), 500 steps without a new supervisor state
    controller_frequency: 20.0          # Hz, controller server default
    plan_update_frequency: 1.0          # Hz, the default behaviour tree replans at 1 Hz
    xy_goal_tolerance: 0.01             # m (SimpleGoalChecker default 0.25): P_o within 1 cm puts P_c
                                        #   (d = 1 cm ahead) within the scenario's 2 cm goal_tolerance
    yaw_goal_tolerance: 0.25            # rad, SimpleGoalChecker default
    shim:
      angular_dist_threshold: 0.785     # rad, default
      angular_disengage_threshold: 0.3925  # rad, default
      forward_sampling_distance: 0.5    # m, default
      rotate_to_heading_angular_vel: 1.8   # rad/s, default
    rpp:
      lookahead_dist: 0.6               # m, default (unused with velocity scaling)
      min_lookahead_dist: 0.3           # m, default
      max_lookahead_dist: 0.9           # m, default
      lookahead_time: 1.5               # s, default
      use_velocity_scaled_lookahead_dist: true   # default false
      use_regulated_linear_velocity_scaling: true
      regulated_linear_scaling_min_radius: 0.9   # m, default
      regulated_linear_scaling_min_speed: 0.25   # m/s, default
      min_approach_linear_velocity: 0.05         # m/s, default
      approach_velocity_scaling_dist: 0.6        # m, default
      use_rotate_to_heading: true                # default
      rotate_to_heading_min_angle: 0.785         # rad, default
      rotate_to_heading_angular_vel: 1.8         # rad/s, default (max_angular_accel: the limit)
      max_robot_pose_search_dist: 1.5   # m, default: half the local costmap (3 m, nav2_params.yaml)
      local_plan_extent: 1.5            # m, half the local costmap
    inner_loop:
      time_constant: [0.05, 0.05]       # s, T_v and T_omega (one Nav2 control period)
    disturbance_compensation: true      # as Controllers 1 and 2 here
    disturbance_gain: 1.0

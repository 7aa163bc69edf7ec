# Outer loops nu = y_r'' - K_d e' - K_p e of the input-output linearised controllers (eqs. 8, 9, 11).
# The supervisor reads these gains from the controller nodes for its Lyapunov functions.
/**/position_controller:       # Controller 1, output Y = (x_c, y_c)
  ros__parameters:
    kind: position
    kp: [4.0, 4.0]             # 1/s^2, x and y
    kd: [4.0, 4.0]             # 1/s    (critically damped, omega_n = 2 rad/s; with omega_n >= 3 the
                               #         loop saturated at a corner of Scheme 2 winds up and the
                               #         sparse run does not complete: docs/results.md)
/**/heading_controller:        # Controller 2, output Y = (eta, phi)
  ros__parameters:
    kind: heading
    kp: [100.0, 25.0]          # 1/s^2, eta and phi
    kd: [20.0, 10.0]           # 1/s    (critically damped, omega_n = 10 and 5 rad/s: the robot
                               #         stops at the corner before it has turned much)
# Both controllers estimate the unmodelled disturbance (friction) from the last period and
# compensate it (disturbance_compensation, disturbance_gain; docs/results.md shows the
# controllers as printed in the paper, without it).

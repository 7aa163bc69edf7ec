# Outer loops nu = y_r'' + K_d e' + K_p e of the input-output linearised controllers (eqs. 8, 9, 11).
# The supervisor reads these gains from the controller nodes for its Lyapunov functions.
position_controller:           # Controller 1, output Y = (x_c, y_c)
  ros__parameters:
    kind: position
    kp: [16.0, 16.0]           # 1/s^2, x and y
    kd: [8.0, 8.0]             # 1/s    (critically damped, omega_n = 4 rad/s)
heading_controller:            # Controller 2, output Y = (eta, phi)
  ros__parameters:
    kind: heading
    kp: [16.0, 25.0]           # 1/s^2, eta and phi
    kd: [8.0, 10.0]            # 1/s    (critically damped, omega_n = 4 and 5 rad/s)

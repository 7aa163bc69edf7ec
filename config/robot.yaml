# The robot, its motion limits and the control period: one home, read by every node
# (--params-file config/robot.yaml) and by the offline runner.
/**:
  ros__parameters:
    robot:
      d: 0.01          # m, P_o to the centre of mass P_c          (Table 2: 1 cm)
      b: 0.10          # m, half the wheel track                     (Table 2: 10 cm)
      r: 0.03          # m, wheel radius                             (Table 2: 3 cm)
      mass: 5.0        # kg, platform mass M_c                       (Table 2)
      inertia: 0.01    # kg m^2, J_c about the vertical through P_c  (Table 2)
      wheel_mass: 0.0              # kg, m_w: ignored, as in the paper's simulations (Sec. 4.2)
      wheel_inertia: 0.0           # kg m^2, I_w about the wheel axle
      wheel_inertia_diameter: 0.0  # kg m^2, I_m about a wheel diameter
    limits:                        # Section 4.2, for both schemes alike
      max_speed: 1.0               # m/s
      max_lateral_accel: 3.0       # m/s^2
      max_angular_accel: 3.0       # rad/s^2
    control_period: 0.001          # s, 1 kHz: the longest period at which halving it changes no
                                   # reported figure by more than 1 % (docs/results.md)

/**/plant:
  ros__parameters:
    physics_substep: 0.0005    # s, RK4 step (2 kHz); control_period must be a whole number of substeps
    friction:                  # per wheel, a disturbance the controllers do not model (Sec. 3.2)
      enabled: true
      coulomb: 0.01            # N m, Coulomb torque
      viscous: 0.0005          # N m s/rad
      coulomb_smoothing: 0.5   # rad/s, tanh regularisation of sign(omega): zero torque at rest
                               # (1.5 cm/s at the rim; docs/derivation.md, "Friction")
    initial:                   # pose of P_o in odom at t = 0, at rest
      x: 0.0
      y: 0.0
      yaw: 0.0
    realtime_factor: 0.0       # 0: lockstep; > 0: paced against the wall clock at this factor
    command_timeout: 0.1       # s of simulated time without a valid command before zero torque (real time)
    lockstep_timeout: 5.0      # s of wall time a lockstep step waits for its inputs before zero torque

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
    recorder_max_lag: 500      # steps the recorder may fall behind in lockstep before a step waits
                               # for it (at most lockstep_timeout); below its history_depth (1000)
                               # nothing is lost; 0: never wait
    failsafe:                  # real time: what stops the robot (zero torque; once at rest the plant
                               # ends the run as failed, one line saying why; docs/faults.md)
      max_consecutive_misses: 200  # steps: more deadlines missed in a row (no newer command, or
                                   # a tick of the loop late by that many periods); 0: no limit
                                   # (0.2 s simulated; stalls of 0.33 s wall seen on the shared
                                   # 2-core machine, 167 periods at 0.5x)
      max_speed: 3.0           # m/s, |v| of P_o: three times limits.max_speed
      max_rate: 20.0           # rad/s, |omega|
      max_distance: 1000.0     # m, P_o from its initial position

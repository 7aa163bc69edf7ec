# Variant: half the control period (and half the physics substep), for the convergence check.
/**:
  ros__parameters:
    control_period: 0.0005
/**/plant:
  ros__parameters:
    physics_substep: 0.00025

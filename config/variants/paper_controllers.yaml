# Variant: the controllers as printed in the paper, without disturbance compensation.
/**/position_controller:
  ros__parameters:
    disturbance_compensation: false
/**/heading_controller:
  ros__parameters:
    disturbance_compensation: false

/**/trajectory_generator:
  ros__parameters:
    trajectory: dense          # sparse | dense | polyline | circle | figure_eight
    speed: 1.0                 # m/s along the path (Sec. 4.2: 1 m/s alternately in x and y)
    staircase:                 # Fig. 5: legs alternate +x and +y, starting along +x from the origin
      sparse_leg_length: 20.0  # m (8 legs: 160 m)
      dense_leg_length: 3.0    # m (8 legs: 24 m)
      legs: 8
    polyline:
      waypoints: [0.0, 0.0, 4.0, 0.0, 4.0, 3.0, 0.0, 3.0]   # x0, y0, x1, y1, ... [m]
    circle:
      radius: 2.0              # m, starts at the origin heading +x, counter-clockwise
      laps: 1.0
    figure_eight:
      radius: 2.0              # m, each lobe
      laps: 1.0
    rate_change: 3.0           # 1/s: a rate reset (corner_rate, full_rate) ramps the progress rate
                               # at this slope; at 1 m/s, the reference brakes / speeds up at 3 m/s^2
                               # along the path (docs/architecture.md, "The reference rate at a corner")

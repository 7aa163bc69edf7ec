# Robustness study: how often each scheme still completes, and how bad its worst corner is, when the
# plant is not the model the controllers were designed on.
#   scripts/monte_carlo.sh --study config/studies/robustness.yaml --out DIR [--samples N]
#
# Each sample is one perturbed plant (wmr_scenario.perturbation): it is run under every scheme on
# every trajectory, so the schemes are compared on the same plants. The controllers, the
# supervisor and the reference keep the nominal values of config/ (robot.yaml, controllers.yaml):
# only the plant, its start, what the controllers measure and the torque the wheels get change.
#
# schemes        the automata to compare: NAME of config/supervisor_NAME.yaml, or the path of a
#                scheme file. The compiled batch runner runs a scheme when every controller kind
#                it uses has a compiled step (wmr_controllers.interface: Controllers 1 and 2,
#                Kanayama's) and its guards read signals it computes; another (nav2_peer, a path
#                follower) goes through the scalar offline runner, about a hundred times slower
#                (one line says so).
# trajectories   names of config/trajectory.yaml (sparse, dense, polyline, circle).
# samples        perturbed plants per scheme and trajectory (--samples overrides it).
# seed           sample i is drawn from SeedSequence([seed, i, 0]) and its measurement noise from
#                SeedSequence([seed, i, 1]): it depends on the seed and i only, not on the batches.
# batch_size     runs stepped together by one task of the batch runner (one Dask task each).
# limit_tolerance a run violates a motion limit when its maximum exceeds the limit of
#                config/robot.yaml by more than this fraction (the nominal runs stay within 1.2 %).
#
# perturbations: one distribution per field; a field left out keeps its nominal value.
#   {uniform: [low, high]}   {normal: [mean, std]} (initial pose only)
#   {integers: [low, high]}  (torque_delay; both ends included)   {choice: [a, b, ...]}   a number
schemes: ["1", "2", "3", "nav2_peer"]
trajectories: [dense, sparse]
samples: 1000
seed: 20031117
batch_size: 250
limit_tolerance: 0.05
perturbations:
  # the plant's parameters, as factors of config/robot.yaml and config/plant.yaml
  mass_scale: {uniform: [0.8, 1.2]}          # platform mass M_c (5 kg): +-20 %
  inertia_scale: {uniform: [0.8, 1.2]}       # yaw inertia J_c (0.01 kg m^2): +-20 %
  coulomb_scale: {uniform: [0.0, 3.0]}       # Coulomb wheel friction (0.01 N m): 0 to 3x
  viscous_scale: {uniform: [0.0, 3.0]}       # viscous wheel friction (0.0005 N m s/rad): 0 to 3x
  wheel_radius_scale: {uniform: [0.98, 1.02]}  # wheel radius r (3 cm): +-2 %
  track_width_scale: {uniform: [0.98, 1.02]}   # track width 2b (20 cm): +-2 %
  # the start: offset of the initial pose of P_o (the reference starts at the origin heading +x)
  initial_x: {normal: [0.0, 0.02]}           # m
  initial_y: {normal: [0.0, 0.02]}           # m
  initial_yaw: {uniform: [-0.05, 0.05]}      # rad (about 3 degrees)
  # measurement noise: standard deviation of zero-mean Gaussian noise, new at every step, on
  # what the controllers and the supervisor receive (/odom, /wheel_states)
  noise_position: {uniform: [0.0, 0.001]}    # m, x and y of /odom
  noise_heading: {uniform: [0.0, 0.001]}     # rad, yaw of /odom
  noise_speed: {uniform: [0.0, 0.002]}       # m/s, v of /odom
  noise_yaw_rate: {uniform: [0.0, 0.005]}    # rad/s, omega of /odom
  noise_wheel_rate: {uniform: [0.0, 0.005]}  # rad/s, each wheel rate of /wheel_states
  # the torque channel
  torque_delay: {integers: [0, 2]}           # steps (of 1 ms) between a command and its torque
  torque_bound: {uniform: [0.3, 1.5]}        # N m per wheel (the nominal runs peak near 0.45 N m)

# The experiments: which schemes they run, and the sweep of Scheme 3's one parameter for the
# Pareto front. Read by scripts/offline_experiment.sh (wmr_analysis.pareto); a listed scheme whose
# config/supervisor_<NAME>.yaml does not exist is skipped with one line.
experiment:
  schemes: ["1", "2", "3", "nav2_peer"]    # each on both staircases of Fig. 5
  pareto:
    scheme: "3"                            # the scheme whose parameter is swept
    edge: slow                             # the edge of config/supervisor_3.yaml whose corner_rate
                                           # reset sets the corner rate (its own: 0.75)
    corner_rates: [0.25, 0.5, 0.75, 1.0]   # the reference's rate through a corner turn (x 1 m/s)

"""Reference trajectories (the paper's Fig. 5 staircases, polylines, smooth curves) and the reference generator node."""

"""Robustness studies: a study file, the vectorised batch runner and its Monte Carlo driver."""

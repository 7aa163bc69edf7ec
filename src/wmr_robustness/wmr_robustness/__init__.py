"""Robustness studies: a study file, the compiled batch runner (numba) and its Monte Carlo driver."""

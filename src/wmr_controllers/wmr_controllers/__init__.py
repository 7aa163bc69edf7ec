"""Input-output linearizing trajectory-tracking controllers (eqs. 6-11), limits and Lyapunov functions,
one node per controller."""

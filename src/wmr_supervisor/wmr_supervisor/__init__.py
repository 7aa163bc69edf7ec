"""Hybrid automaton with a multiple-Lyapunov-function switching condition, and the supervisor node that
keeps one controller active."""

"""Kanayama's kinematic tracking controller (Kanayama et al., ICRA 1990) as a controller kind."""

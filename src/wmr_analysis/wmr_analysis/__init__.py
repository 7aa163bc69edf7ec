"""Offline runner, MCAP recorder, scenario monitor, bag analysis, metrics, figures and reports."""

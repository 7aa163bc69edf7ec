"""Shared parameter schema machinery, numeric message conventions and node support for the WMR workspace."""

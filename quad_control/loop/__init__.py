"""Scenarios, variants and the in-process closed loop."""

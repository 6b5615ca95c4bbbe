"""Offline analysis of runs and campaigns: the evolution's figures and tests, the later stages'."""

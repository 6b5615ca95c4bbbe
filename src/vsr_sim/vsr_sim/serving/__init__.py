"""Serving episodes: the simulation-worker node, the client of the workers that learners
and verifying managers use, and the assigner node that gives each worker to one of them,
with its rules."""

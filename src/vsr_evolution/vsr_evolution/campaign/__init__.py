"""Campaigns: the plan of runs of the paper's experiments, from a file or a preset."""

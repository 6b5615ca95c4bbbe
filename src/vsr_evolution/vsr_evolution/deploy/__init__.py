"""The deployment library: the node pool, run folders, runs in flight and the runner under
vsr-launch, vsr-campaign and the launch file."""

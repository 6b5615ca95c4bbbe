"""The commands (vsr-evolve, vsr-launch, ...): each parses its arguments and calls one library function."""

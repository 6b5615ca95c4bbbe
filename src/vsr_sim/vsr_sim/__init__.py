"""Evolution Gym side of the VSR system: bodies as the simulator sees them, the modular brain, the four tasks, episodes."""

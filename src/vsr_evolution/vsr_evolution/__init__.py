"""Evolution side of the VSR system: body variation, the genetic algorithm and the run loop."""

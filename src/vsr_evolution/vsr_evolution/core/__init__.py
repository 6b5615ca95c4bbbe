"""The GA run loop and what defines a run: genotype, settings, outputs, runs rebuilt from bags."""

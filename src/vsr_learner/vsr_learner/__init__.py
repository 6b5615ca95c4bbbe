"""Learning side of the VSR system: GP-UCB Bayesian optimisation and the social-learning strategies."""

# The paper's experiments at a budget this 2-core machine runs in about two hours: the 9
# approaches on Simple, 5 seeds each (with 5 runs each, a Mann-Whitney U test of two
# approaches can reach p = 0.008), 8 robots x 5 generations x 5 episodes a run
# (200 episodes, 45 runs, 9,000 episodes); then each run's best body re-learned with 10
# samples on Simple, Steps and Carry (15 runs of 9 bodies, 1,350 episodes); then each approach's
# best body learned with 15 samples by No-BO, IL and SL (10 runs, 2,025 episodes).
# docs/campaigns.md, "The presets", says why.
tasks: [simple]
strategies: [no-bo, individual, parent, best-one, best-many, similar-one, similar-many, random-one, random-many]
seeds: 5
budget: {pop: 8, gens: 5, evals: 5, n0: 2}
stages: [evolution, potential, bo-effectiveness]
potential: {evals: 10}
bo-effectiveness: {evals: 15, bodies: best}
in_flight: 3

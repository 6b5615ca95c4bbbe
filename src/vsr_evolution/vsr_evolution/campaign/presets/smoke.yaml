# About a minute: every stage at a tiny budget, two runs at once; the tests' campaign
# (2 evolution runs; 3 potential runs, the 2 best bodies on Steps, Simple and Carry; 2
# bo-effectiveness runs on the 2 best bodies).
tasks: [steps]
strategies: [no-bo, best-one]
seeds: [1]
budget: {pop: 2, gens: 2, evals: 3, n0: 1}
stages: [evolution, potential, bo-effectiveness]
potential: {evals: 3}
bo-effectiveness: {evals: 4, bodies: best}
in_flight: 2

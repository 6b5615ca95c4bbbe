# The paper's effectiveness experiment (SPEC.md, Experiments of the paper, 1 and 2):
# the 9 approaches x 4 tasks x 20 runs at the full budget (200 x 50 x 50 = 500,000
# episodes a run, 720 runs).
tasks: [simple, steps, carry, catch]
strategies: [no-bo, individual, parent, best-one, best-many, similar-one, similar-many, random-one, random-many]
seeds: 20
budget: {pop: 200, gens: 50, evals: 50, n0: 8}
stages: [evolution]
in_flight: 4

# The paper's experiments (SPEC.md, Experiments of the paper): the 9 approaches x 4
# tasks x 20 runs at the full budget (200 x 50 x 50 = 500,000 episodes a run, 720
# runs); each run's best body re-learned with 500 BO samples on its task and the other
# static ones (80 runs of 2,340 bodies); each approach's best body of each task learned with 500
# samples by No-BO, IL and SL (160 runs).
tasks: [simple, steps, carry, catch]
strategies: [no-bo, individual, parent, best-one, best-many, similar-one, similar-many, random-one, random-many]
seeds: 20
budget: {pop: 200, gens: 50, evals: 50, n0: 8}
stages: [evolution, potential, bo-effectiveness]
potential: {evals: 500}
bo-effectiveness: {evals: 500, bodies: best}
in_flight: 4

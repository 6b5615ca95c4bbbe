# About a minute: three runs of a tiny budget, two at once; the tests' campaign.
tasks: [steps]
strategies: [no-bo, individual, best-one]
seeds: [1]
budget: {pop: 2, gens: 2, evals: 3, n0: 1}
stages: [evolution]
in_flight: 2

# The preregistered experiment of docs/RESULTS.md ("Preregistered experiment"), written
# before it ran: vsr-campaign docs/experiment.yaml --out runs/experiment --workers 2
# Evolution at the small preset's budget for the potential stage's bodies (No-BO and
# Best-Many, 5 seeds); potential at 10 x the evolution's samples per body (50 against 5);
# BO effectiveness on 12 random bodies (numpy default_rng(2026), random_body), 15
# samples, paired by body and seed. 6,200 episodes.
tasks: [simple]
strategies: [no-bo, best-many]
seeds: 5
budget: {pop: 8, gens: 5, evals: 5, n0: 2}
stages: [evolution, potential, bo-effectiveness]
potential: {evals: 50}
bo-effectiveness:
  evals: 15
  bodies: [13230/22442/22402/04143/43000, 00143/04422/02142/00004/00000, 22431/32232/30344/12233/00003, 22000/40430/44340/41000/11200, 01000/01400/03200/42233/00044, 21001/01414/04320/00030/00022, 00233/00043/00044/00313/00104, 00200/00420/04300/22130/30000, 00300/02430/00210/00242/33311, 03141/03113/00413/03432/12324, 32312/41230/14100/40000/00000, 31323/33102/20000/32000/14000]
in_flight: 3

"""Two weights of docs/method.md that need no simulation: how many bodies have a
diagonal-only contact (whose point masses the authors' code numbers wrongly), and how
often breaking a Similar-* tie by fitness changes the Similar-One teacher.

    .venv/bin/python tools/divergences.py [--bodies 4000] [--seed 1]
"""
import argparse

import numpy as np

from vsr_evolution.core.genotype import mutate, random_body
from vsr_sim.body import dissimilarity, has_diagonal_contact

POPULATION = 20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bodies", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=1)
    options = parser.parse_args()
    rng = np.random.default_rng(options.seed)
    bodies = [random_body(rng) for _ in range(options.bodies)]
    mutants = [mutate(random_body(rng), rng) for _ in range(options.bodies)]
    for name, group in (("random bodies", bodies), ("mutants of random bodies", mutants)):
        share = np.mean([has_diagonal_contact(b) for b in group])
        print(f"{name}: {100 * share:.1f}% of {len(group)} have a diagonal-only contact")
    changed, offspring = 0, 0
    for _ in range(options.bodies // (2 * POPULATION)):
        population = [random_body(rng) for _ in range(POPULATION)]
        fitness = rng.normal(size=POPULATION)
        for _ in range(POPULATION):
            child = mutate(population[rng.integers(POPULATION)], rng)
            distance = np.array([dissimilarity(child, b) for b in population])
            changed += np.argsort(distance, kind="stable")[0] != np.lexsort((-fitness, distance))[0]
            offspring += 1
    print(f"Similar-One: {changed} of {offspring} mutants of random populations of {POPULATION} get another "
          f"teacher when a tie in dissimilarity goes to the fitter")


if __name__ == "__main__":
    main()

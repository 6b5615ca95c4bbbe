"""The weights of docs/method.md that need no simulation: how many bodies have a
diagonal-only contact (whose point masses the authors' code numbers wrongly), how often
breaking a Similar-* tie by fitness, or the authors' dissimilarity, changes the
Similar-One teacher, and what the `authors` profile's random bodies, mutation and
tournaments do differently from the `paper` profile's.

    .venv/bin/python tools/divergences.py [--bodies 4000] [--seed 1]
"""
import argparse

import numpy as np

from vsr_evolution.core.genotype import mutate, mutate_voxels, random_body
from vsr_sim.body import SIZE, active_rate, dissimilarity, has_diagonal_contact

POPULATION = 20
PAPER_POPULATION, TOURNAMENT = 200, 4


def authors_dissimilarity(a: np.ndarray, b: np.ndarray) -> int:
    """The authors' Hamming distance (individual.py, hamming_distance): the fewest differing
    cells over every shift of the two bodies that keeps both inside the 5 x 5 grid."""
    best = None
    canvas = 3 * SIZE
    placed_a = np.zeros((canvas, canvas), dtype=np.int64)
    placed_a[SIZE:2 * SIZE, SIZE:2 * SIZE] = a
    for dr in range(-SIZE + 1, SIZE):
        for dc in range(-SIZE + 1, SIZE):
            placed_b = np.zeros_like(placed_a)
            placed_b[SIZE + dr:2 * SIZE + dr, SIZE + dc:2 * SIZE + dc] = b
            rows, cols = np.nonzero(placed_a | placed_b)
            if rows.max() - rows.min() >= SIZE or cols.max() - cols.min() >= SIZE:
                continue                      # no shift of both keeps them inside the grid
            distance = int(np.count_nonzero(placed_a != placed_b))
            best = distance if best is None else min(best, distance)
    return best


def similar_one_changes(rng: np.random.Generator, rounds: int) -> tuple[int, int, int]:
    """(offspring, teachers changed by the fitness tie-break, by the authors' distance) of
    mutants of random populations of POPULATION with random fitness."""
    ties = distances = offspring = 0
    for _ in range(rounds):
        population = [random_body(rng) for _ in range(POPULATION)]
        fitness = rng.normal(size=POPULATION)
        for _ in range(POPULATION):
            child = mutate(population[rng.integers(POPULATION)], rng)
            ours = np.array([dissimilarity(child, b) for b in population])
            theirs = np.array([authors_dissimilarity(child, b) for b in population])
            chosen = np.lexsort((-fitness, ours))[0]
            ties += np.argsort(ours, kind="stable")[0] != chosen
            distances += np.lexsort((-fitness, theirs))[0] != chosen
            offspring += 1
    return offspring, ties, distances


def tournament_winners(rng: np.random.Generator, with_replacement: bool, draws: int) -> np.ndarray:
    """The rank (0: the fittest) of the winners of `draws` tournaments in a population of
    PAPER_POPULATION of distinct fitness."""
    contestants = np.array([rng.choice(PAPER_POPULATION, size=TOURNAMENT, replace=with_replacement)
                            for _ in range(draws)])
    return contestants.min(axis=1)            # ranks: the lowest is the fittest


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
    offspring, ties, distances = similar_one_changes(rng, options.bodies // (2 * POPULATION))
    print(f"Similar-One: {ties} of {offspring} mutants of random populations of {POPULATION} get another "
          f"teacher when a tie in dissimilarity goes to the fitter; {distances} with the authors' dissimilarity")
    pairs = [(random_body(rng), random_body(rng)) for _ in range(options.bodies // 4)]
    difference = np.array([authors_dissimilarity(a, b) - dissimilarity(a, b) for a, b in pairs])
    print(f"dissimilarity of {len(pairs)} pairs of random bodies: the authors' is lower than ours for "
          f"{100 * np.mean(difference < 0):.1f}%, higher for {100 * np.mean(difference > 0):.1f}%; "
          f"median difference where they differ {np.median(difference[difference != 0]):g}")
    grown = [random_body(rng, from_actuator=True) for _ in range(options.bodies)]
    for name, group in (("paper", bodies), ("authors", grown)):
        print(f"random bodies, {name}: actuator share {np.mean([active_rate(b) for b in group]):.3f}, "
              f"voxels {np.mean([np.count_nonzero(b) for b in group]):.2f}")
    for name, operator in (("paper", mutate), ("authors", mutate_voxels)):
        parents = [random_body(rng) for _ in range(options.bodies)]
        children = [operator(p, rng) for p in parents]
        resized = np.mean([np.count_nonzero(c) != np.count_nonzero(p) for c, p in zip(children, parents)])
        distance = np.mean([dissimilarity(c, p) for c, p in zip(children, parents)])
        print(f"mutation, {name}: {100 * resized:.1f}% of {len(children)} mutants change the voxel count; "
              f"dissimilarity to the parent {distance:.2f} on average")
    for name, replace in (("paper", False), ("authors", True)):
        ranks = tournament_winners(rng, replace, 100_000)
        print(f"tournaments of {TOURNAMENT} in {PAPER_POPULATION}, {name}: the winner is in the top 10% in "
              f"{100 * np.mean(ranks < PAPER_POPULATION // 10):.2f}% of 100,000; mean rank {ranks.mean():.2f}")


if __name__ == "__main__":
    main()

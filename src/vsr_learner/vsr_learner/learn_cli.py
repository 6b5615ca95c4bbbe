"""vsr-learn: learn the brain of one fixed body by BO (or at random), as in the paper's
experiments on fixed bodies, and print the best q after every sample."""
import argparse
import csv

from tqdm import tqdm

from vsr_learner.bo import BOSettings, Learning, learn
from vsr_sim.episode import Arena
from vsr_sim.episode_cli import body_argument
from vsr_sim.seeding import stream
from vsr_sim.tasks import TASKS, make_task


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-learn", description=__doc__)
    parser.add_argument("--task", choices=TASKS, default="simple")
    parser.add_argument("--body", type=body_argument, required=True,
                        help="5 rows of 5 voxel types, top row first, e.g. 00000/33333/30003/30003/40004")
    parser.add_argument("--evals", type=int, default=50, help="samples to evaluate (n_final)")
    parser.add_argument("--n0", type=int, default=8, help="random samples before BO starts")
    parser.add_argument("--no-bo", action="store_true", help="every sample uniformly random")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="CSV file for every sample: index, q, best q so far")
    options = parser.parse_args(argv)
    try:
        settings = BOSettings(n_final=options.evals, n_0=options.n0)
    except ValueError as error:
        parser.error(str(error))
    task = make_task(options.task, rng=stream(options.seed, "task"))
    arena = Arena(options.body, task)
    bar = tqdm(total=settings.n_final, unit="episode", desc="learning")
    best = [-float("inf")]

    def evaluate(x):
        q = arena.run(x)
        best[0] = max(best[0], q)
        bar.set_postfix(best_q=f"{best[0]:.3f}")
        bar.update()
        return q

    samples = learn(evaluate, Learning(task.parameter_count, [], settings, stream(options.seed, "bo"),
                                       use_bo=not options.no_bo))
    bar.close()
    if options.out:
        with open(options.out, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["sample", "q", "best_q"])
            running = -float("inf")
            for i, q in enumerate(samples.q):
                running = max(running, q)
                writer.writerow([i, repr(q), repr(running)])
    print(f"best q: {samples.best()[1]!r}")
    return 0

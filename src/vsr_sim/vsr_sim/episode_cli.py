"""vsr-episode: run one episode of a body on a task and print its q."""
import argparse

from vsr_sim.body import parse
from vsr_sim.episode import run_episode
from vsr_sim.seeding import stream
from vsr_sim.tasks import TASKS, make_task


def body_argument(text: str):
    """argparse type of a --body option: the problem in the error message."""
    try:
        return parse(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-episode", description="Run one Evolution Gym episode of a body with a random brain and print q.")
    parser.add_argument("--task", choices=TASKS, default="simple")
    parser.add_argument("--body", type=body_argument, default=parse("00000/33333/30003/30003/40004"),
                        help="5 rows of 5 voxel types (0 empty, 1 rigid, 2 soft, 3/4 actuators), "
                             "top row first, e.g. 00000/33333/30003/30003/40004")
    parser.add_argument("--seed", type=int, default=0, help="seed of the brain and of Catch's offsets")
    options = parser.parse_args(argv)
    task = make_task(options.task, rng=stream(options.seed, "task"))
    parameters = stream(options.seed, "brain").random(task.parameter_count)
    print(f"q: {run_episode(options.body, parameters, task)!r}")
    return 0

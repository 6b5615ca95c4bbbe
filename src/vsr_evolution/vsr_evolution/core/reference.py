"""The reference run: a whole evolution in this process, or on a local pool of processes,
into a folder's generations.csv and result.json (identical for the same settings, with
any number of processes) and run.log (timings, host and the Evolution Gym build)."""
import importlib.metadata
import multiprocessing
import platform
import sys
import time
from datetime import timedelta
from pathlib import Path

from tqdm import tqdm

from vsr_evolution.core.records import GENERATIONS, RESULT, RUN_LOG, write_generations, write_result
from vsr_evolution.core.run import RunConfig, RunResult, evolve
from vsr_learner.job import LearningJob, LearningResult, run_job

PROGRESS_PERIOD = 0.2   # s between updates of the bar from a pool's episodes
_episodes_done = None   # in a pool's process: the queue its episodes are counted into


def evolve_locally(config: RunConfig, out: Path, jobs: int = 1) -> RunResult:
    """Evolve a run in `jobs` local processes into `out`, with a progress bar of episodes
    and a line a generation."""
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    total_episodes = config.pop * config.gens * config.evals
    bar = tqdm(total=total_episodes, unit="episode", desc="learning", file=sys.stderr)
    log = open(out / RUN_LOG, "w")
    log.write(f"host {platform.node()}\nstarted {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
              f"command {' '.join(sys.argv)}\njobs {jobs}\n"
              f"evogym {importlib.metadata.version('evogym')}\n")
    pool = episodes_done = None
    if jobs > 1:
        context = multiprocessing.get_context("spawn")
        episodes_done = context.SimpleQueue()
        pool = context.Pool(jobs, _count_episodes_into, (episodes_done,))

    def evaluate(batch):
        if not pool:
            return [run_job(job, bar.update) for job in batch]
        mapped, results = pool.imap_unordered(_run_job_counted, batch), []
        while len(results) < len(batch):
            try:
                results.append(mapped.next(timeout=PROGRESS_PERIOD))
            except multiprocessing.TimeoutError:
                pass
            while not episodes_done.empty():
                bar.update(episodes_done.get())
        return results

    def report(stats):
        elapsed = time.monotonic() - started
        eta = elapsed / stats.episodes * (total_episodes - stats.episodes)
        line = (f"generation {stats.generation + 1}/{config.gens}: best q {stats.best_q:.3f}, "
                f"median q {stats.median_q:.3f}, diversity {stats.diversity:.2f}, "
                f"episodes {stats.episodes}, elapsed {timedelta(seconds=round(elapsed))}, "
                f"ETA {timedelta(seconds=round(eta))}")
        tqdm.write(line)
        log.write(f"{line}\n")
        log.flush()

    try:
        run = evolve(config, evaluate, report)
    finally:
        bar.close()
        if pool:
            pool.close()
            pool.join()
    write_generations(out / GENERATIONS, run.generations)
    write_result(out / RESULT, run)
    log.write(f"finished in {time.monotonic() - started:.1f} s\n")
    log.close()
    return run


def _count_episodes_into(queue) -> None:
    global _episodes_done
    _episodes_done = queue


def _run_job_counted(job: LearningJob) -> LearningResult:
    """run_job in a pool's process, each episode counted into the parent's queue."""
    return run_job(job, lambda: _episodes_done.put(1))

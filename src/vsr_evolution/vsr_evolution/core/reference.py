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
from vsr_learner.job import run_job


def evolve_locally(config: RunConfig, out: Path, jobs: int = 1) -> RunResult:
    """Evolve a run in `jobs` local processes into `out`, with a progress bar and a line
    a generation."""
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    total_jobs = config.pop * config.gens
    bar = tqdm(total=total_jobs, unit="robot", desc="learning", file=sys.stderr)
    log = open(out / RUN_LOG, "w")
    log.write(f"host {platform.node()}\nstarted {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
              f"command {' '.join(sys.argv)}\njobs {jobs}\n"
              f"evogym {importlib.metadata.version('evogym')}\n")
    pool = multiprocessing.get_context("spawn").Pool(jobs) if jobs > 1 else None

    def evaluate(batch):
        mapped = pool.imap_unordered(run_job, batch) if pool else map(run_job, batch)
        results = []
        for result in mapped:
            results.append(result)
            bar.update()
        return results

    def report(stats):
        elapsed = time.monotonic() - started
        done = (stats.generation + 1) * config.pop
        eta = elapsed / done * (total_jobs - done)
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

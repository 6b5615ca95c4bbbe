"""Whether the assignment keeps the workers busy while episodes wait, measured by the
workers' own time rather than by what the consumers say: 8 learners and 32 stand-in
workers (bench/messaging.py) whose episodes cost no CPU and sleep EPISODE_SECONDS, in a
No-BO run with twice as many jobs as workers (jobs end unevenly at a generation's end,
and the workers must move to the learners that still have some), against 1 learner and
4 workers with the same jobs per worker, where nothing moves. For each it prints the run,
the workers' busy share (the episodes' time over the workers' time from the manager's
start to its last status; 1.0 would be workers that never wait) and Balance's share
(worker time idle beside waiting episodes, by the consumers' heartbeats), then last
`busy_share_over_one_learner: X`.
"""
from messaging import measure

EPISODE_SECONDS = 0.1
JOBS_PER_WORKER, GENS, EVALS = 2, 2, 100
SIZES = [(1, 4), (8, 32)]


def main() -> None:
    busy = {}
    for learners, workers in SIZES:
        pop = JOBS_PER_WORKER * workers
        got = measure(learners=learners, workers=workers, pop=pop, gens=GENS, evals=EVALS, slots=pop // learners,
                      per_process=16, settle=10.0, episode_seconds=EPISODE_SECONDS)
        busy[learners, workers] = got.episodes * EPISODE_SECONDS / (workers * got.run_seconds)
        print(f"({learners}, {workers}), episodes of {EPISODE_SECONDS:g} s: {got.episodes} episodes in "
              f"{got.run_seconds:.1f} s (at least {GENS * JOBS_PER_WORKER * EVALS * EPISODE_SECONDS:.0f} s); "
              f"workers busy {busy[learners, workers]:.3f} of the time; {got.served} of {workers} served; "
              f"false departures: {len(got.false_departures)}; worker time idle while episodes waited (by the "
              f"consumers' demand): {got.idle_while_waiting:.4f}", flush=True)
    print(f"busy_share_over_one_learner: {busy[8, 32] / busy[1, 4]:.3f}")


if __name__ == "__main__":
    main()

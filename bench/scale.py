"""The messaging at cluster size: 1 manager, 8 learners and 32 workers on this machine,
with episodes that cost nothing (bench/messaging.py's workers), then the
messaging bench's own size (1 learner, 2 workers) in the same run as the baseline.
Prints how long until every worker had an episode, the false departures (live nodes
taken for gone: must be 0), the baseline's rate, and last `scale_round_trips_per_s: X`.
"""
from messaging import measure

LEARNERS, WORKERS = 8, 32
POP, GENS, EVALS = 64, 2, 40     # 8 learners x 4 slots: 32 jobs in flight, one episode each


def main() -> None:
    scale = measure(learners=LEARNERS, workers=WORKERS, pop=POP, gens=GENS, evals=EVALS, slots=POP // LEARNERS // 2)
    base = measure(learners=1, workers=2, pop=POP, gens=GENS, evals=EVALS, slots=POP)
    print(f"{scale.episodes} episodes through {LEARNERS} learners and {WORKERS} stand-in workers in "
          f"{scale.run_seconds:.1f} s of run")
    print(f"{scale.served} of {WORKERS} workers had episodes; the last had its first {scale.all_busy_after:.1f} s "
          f"after the manager started")
    for line in scale.false_departures:
        print(line)
    print(f"false_departures: {len(scale.false_departures)}")
    print(f"baseline (1 learner, 2 workers) round_trips_per_s: {base.round_trips_per_s:.0f}")
    print(f"scale_over_baseline: {scale.round_trips_per_s / base.round_trips_per_s:.2f}")
    print(f"scale_round_trips_per_s: {scale.round_trips_per_s:.0f}")


if __name__ == "__main__":
    main()

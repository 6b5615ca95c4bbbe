"""How the messaging's cost grows with the cluster: for (learners, workers) = (1, 2),
(8, 32) and (8, 128), a No-BO run through the real archive, assigner, manager and
learners and the real worker node with an episode that costs nothing (bench/messaging.py's
stand-ins, 16 per process), measuring the CPU per round trip over every process (/proc),
and, for IDLE_SECONDS before the run, the CPU of an idle learner and of an idle worker
process. Prints each size's figures, the workers served, the false departures (live nodes
taken for gone: must be 0) and the workers' time the assignment left idle while episodes
waited (bench/messaging.py's Balance), then last `scale_cpu_growth: X`, the CPU per
round trip at (8, 128) over that at (1, 2). Goals: X <= 1.5, and an idle learner below
0.01 of a core at 128 workers.
"""
from messaging import IDLE_SECONDS, measure

PER_PROCESS = 16                 # stand-in workers per process
EVALS, GENS = 156, 2            # runs of 10 s or more (the job feedback's lag, 1 s, stays small), with jobs of
                                # one length: a job's CPU per episode grows with its samples
SIZES = [(1, 2), (8, 32), (8, 128)]
SETTLE = 20.0                   # seconds for the nodes of (8, 128) to find each other before the idle CPU is read


def main() -> None:
    cpu = {}
    for learners, workers in SIZES:
        pop = max(workers, 64)                     # a job in flight for every worker, and runs long enough
        slots = pop // learners
        got = measure(learners=learners, workers=workers, pop=pop, gens=GENS, evals=EVALS,
                      slots=slots, per_process=PER_PROCESS, settle=SETTLE)
        cpu[learners, workers] = got.cpu_per_round_trip
        print(f"({learners}, {workers}): {got.episodes} episodes in {got.run_seconds:.1f} s, "
              f"{got.round_trips_per_s:.0f} round trips/s, {1000 * got.cpu_per_round_trip:.2f} ms of CPU per "
              f"round trip; idle ({IDLE_SECONDS:g} s, no run): a learner {got.idle_learner:.4f} of a core "
              f"({got.learner_mib:.0f} MiB), "
              f"a process of {min(workers, PER_PROCESS)} workers {got.idle_worker_process:.4f}, "
              f"the assigner {got.idle_assigner:.4f}; "
              f"{got.served} of {workers} workers served; false departures: {len(got.false_departures)}",
              flush=True)
        print("  ms of CPU per round trip: " + ", ".join(f"{role} {1000 * used:.2f}"
                                                       for role, used in got.cpu_by_role.items()))
        print(f"  worker time idle while episodes waited (by the consumers' demand): {got.idle_while_waiting:.4f}; "
              f"a consumer's heartbeats a second: {got.consumer_beats_per_s:.2f}")
        if got.unserved:
            print("  never served: " + ", ".join(got.unserved))
        for line in got.false_departures:
            print("  " + line)
    print(f"scale_cpu_growth: {cpu[8, 128] / cpu[1, 2]:.2f}")


if __name__ == "__main__":
    main()

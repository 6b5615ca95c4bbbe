"""Which simulation workers serve which consumer of episodes (a learner, or a manager
that verifies results), without ROS.

Each consumer says its demand in its heartbeats (vsr_sim.serving.workers): the most
episodes it held or had waiting since its last beat, so a job's pause between episodes
does not move its worker. Each consumer's share is in proportion to its demand; when
there are more workers than demand, its demand and an even part of the rest if it has
any demand (for the next burst), or an even part of all if none has any. A worker moves
only where it serves episodes that wait (`assign`): each move costs the consumers a new
client, and every process of the domain the discovery of its endpoints. A consumer left
with no worker of its own (a verifying manager, mostly idle) is lent one of the consumer
with the most (the next one for the next such consumer), so that its few episodes never
wait for the next assignment. Everything is ordered by name: the same inputs, the same
answer.
"""
from collections import defaultdict, deque


def hamilton(weights: dict[str, int], total: int) -> dict[str, int]:
    """`total` units split in proportion to `weights` (largest remainders, ties to the
    first name); all zero weights split evenly."""
    names = sorted(weights)
    if not names or total <= 0:
        return dict.fromkeys(names, 0)
    if not any(weights.values()):
        weights = dict.fromkeys(names, 1)
    whole = sum(weights.values())
    parts = {name: total * weights[name] // whole for name in names}
    left = total - sum(parts.values())
    for name in sorted(names, key=lambda n: (-(total * weights[n] % whole), n))[:left]:
        parts[name] += 1
    return parts


def shares(demand: dict[str, int], workers: int) -> dict[str, int]:
    """How many of `workers` each consumer gets for its `demand`."""
    wanted = sum(demand.values())
    if wanted == 0 or wanted >= workers:
        return hamilton(demand, workers)
    spare = hamilton({name: 1 for name, d in demand.items() if d > 0}, workers - wanted)
    return {name: d + spare.get(name, 0) for name, d in demand.items()}


def assign(workers: list[str], demand: dict[str, int], current: dict[str, str]) -> dict[str, str]:
    """Worker -> consumer for the live `workers` and consumers (`demand`), keeping the
    `current` pairs but where a move serves episodes that wait: a worker new or freed goes
    to a consumer with episodes waiting, else to one below its share; a worker its consumer
    does not need goes to one with episodes waiting; and a consumer with episodes waiting
    and at least a quarter below its share is filled up to it from those above theirs. A
    consumer's demand changing by one, when all have more than their workers, moves none."""
    target = shares(demand, len(workers))
    own: dict[str, list[str]] = {consumer: [] for consumer in target}
    free = deque()
    for worker in sorted(workers):
        (own[current[worker]] if current.get(worker) in own else free).append(worker)

    def waiting(consumer: str) -> int:
        """Its episodes without a worker (negative: its workers without an episode)."""
        return demand[consumer] - len(own[consumer])

    def below(consumer: str) -> int:
        return target[consumer] - len(own[consumer])

    def neediest(consumers: list[str]) -> str:
        return max(sorted(consumers), key=below)

    for wanting in (lambda c: waiting(c) > 0, lambda c: below(c) > 0):
        while free and (takers := [c for c in own if wanting(c)]):
            own[neediest(takers)].append(free.popleft())
    while (takers := [c for c in own if waiting(c) > 0]) and (givers := [c for c in own if waiting(c) < 0]):
        giver = min(sorted(givers), key=waiting)                      # the one with the most idle
        own[neediest(takers)].append(own[giver].pop())
    for taker in sorted(own, key=lambda c: (-below(c), c)):
        if waiting(taker) > 0 and below(taker) >= -(-target[taker] // 4):     # a quarter, rounded up
            while waiting(taker) > 0 and below(taker) > 0 and (givers := [c for c in own if below(c) < 0]):
                own[taker].append(own[min(sorted(givers), key=below)].pop())
    return {worker: consumer for consumer, mine in own.items() for worker in mine}


def served_by(assigned: dict[str, str], consumers: set[str]) -> dict[str, list[str]]:
    """Each consumer's workers: its own, or if it has none, one lent by the consumer with
    the most (its last, the one before for the next such consumer: a lent worker serves two)."""
    own = defaultdict(list)
    for worker, consumer in sorted(assigned.items()):
        own[consumer].append(worker)
    richest = own[max(sorted(consumers), key=lambda consumer: len(own[consumer]))] if consumers else []
    served, lent = {}, 0
    for consumer in sorted(consumers):
        if own[consumer] or not richest:
            served[consumer] = own[consumer]
        else:
            served[consumer] = [richest[-1 - lent % len(richest)]]
            lent += 1
    return served

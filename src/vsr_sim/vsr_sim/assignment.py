"""Which simulation workers serve which consumer of episodes (a learner, or a manager
that verifies results), without ROS.

Each consumer says its demand in its heartbeats: the episodes it holds or has waiting;
its highest over the last DEMAND_WINDOW counts, so a job's pause between episodes does
not move its worker. The workers are shared out in proportion to demand; when there are
more workers than demand, each consumer gets its demand and the rest go evenly to those
with demand (for the next burst), or to all if none has any. A consumer left with no
worker of its own (a verifying manager, mostly idle) is lent one of the consumer with the
most (the next one for the next such consumer), so that its few episodes never wait for
the next assignment. A worker stays with its
consumer while that consumer is within its share, so clients change only when the load
moves. Everything is ordered by name: the same inputs, the same answer.
"""
import time
from collections import defaultdict, deque
from typing import Callable

DEMAND_WINDOW = 3.0          # seconds over which a consumer's highest demand counts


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
    """Worker -> consumer for the live `workers` and consumers (`demand`), moving as few
    of the `current` pairs as the shares allow."""
    target = shares(demand, len(workers))
    count = dict.fromkeys(target, 0)
    assigned, free = {}, deque()
    for worker in sorted(workers):
        consumer = current.get(worker)
        if consumer in target and count[consumer] < target[consumer]:
            assigned[worker] = consumer
            count[consumer] += 1
        else:
            free.append(worker)
    for consumer in sorted(target):
        while count[consumer] < target[consumer]:
            assigned[free.popleft()] = consumer
            count[consumer] += 1
    return assigned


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


class Demand:
    """The consumers' demands as their heartbeats say, each its highest over the last
    DEMAND_WINDOW; time comes from `clock`, so tests need not sleep."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.heard: dict[str, deque] = {}          # consumer -> (when, demand), oldest first

    def hear(self, consumer: str, demand: int) -> None:
        beats = self.heard.setdefault(consumer, deque())
        beats.append((self.clock(), demand))
        self.trim(beats)

    def trim(self, beats: deque) -> None:
        """Forget the beats older than the window, but the newest."""
        while len(beats) > 1 and beats[0][0] < self.clock() - DEMAND_WINDOW:
            beats.popleft()

    def of(self, consumers: set[str]) -> dict[str, int]:
        """The demand of each of `consumers` (0 for one not heard yet); the others are forgotten."""
        for name in set(self.heard) - consumers:
            del self.heard[name]
        demand = {}
        for name in consumers:
            beats = self.heard.get(name, deque())
            self.trim(beats)
            demand[name] = max((d for _, d in beats), default=0)
        return demand

"""What a run's settings fix of every generation and result it may publish: the checks
that the archive and the recorder apply to what comes on the wire for a run."""
from dataclasses import dataclass

from vsr_sim.tasks import make_task


@dataclass(frozen=True)
class RunShape:
    pop: int
    gens: int
    evals: int
    dimension: int

    @classmethod
    def of(cls, msg) -> "RunShape":
        """The shape of a vsr_msgs/Run; ValueError if its settings cannot be a run's."""
        if min(msg.pop, msg.gens, msg.evals) < 1 or msg.n0 > msg.evals:
            raise ValueError(f"run {msg.run!r} has pop {msg.pop}, gens {msg.gens}, evals {msg.evals}, "
                             f"n0 {msg.n0}: each must be >= 1, and n0 <= evals")
        task = make_task(msg.task, msg.distance_inputs_always, offset=(0, 0))
        return cls(msg.pop, msg.gens, msg.evals, task.parameter_count)

    def check_generation(self, generation: int, size: int) -> None:
        if generation >= self.gens or size != self.pop:
            raise ValueError(f"generation {generation} of {size} bodies does not fit the run's "
                             f"{self.gens} generations of {self.pop}")

    def check_result(self, generation: int, robot: int) -> None:
        if generation >= self.gens or robot >= self.pop:
            raise ValueError(f"robot {robot} of generation {generation} is outside the run's "
                             f"{self.gens} generations of {self.pop}")

"""Runs hosted in the runner's own process (vsr-campaign): each run's manager and recorder
are nodes in the runner's rclpy context, on one executor spun in a thread, instead of two
new interpreters (and DDS participants) a run, whose start cost 1.5-2 s of CPU each. A
hosted flight has the methods of a Flight; its run ends when its manager's evolution
ends and its recorder has recorded the run's end, and its nodes are then destroyed (the
recorder's closes the bag). Each node logs into its run's nodes.log too."""
import threading
import time
import uuid
from argparse import Namespace
from dataclasses import dataclass
from typing import Callable

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import RunLog
from vsr_evolution.deploy.flight import Failed, manager_parameters
from vsr_evolution.deploy.folder import RunFolder
from vsr_evolution.deploy.pool import STOP_GRACE, Pool
from vsr_evolution.nodes.manager import Manager
from vsr_evolution.nodes.recorder import Recorder
from vsr_msgs.msg import RunStatus
from vsr_msgs_py.signing import Key
from vsr_msgs_py.spin import until_shutdown


class Host:
    """The hosted nodes of the runs in flight, spun in a thread by one single-threaded
    executor (each node's callbacks run one at a time, as in a node process); `error` is
    what a callback raised, which stops them all."""

    def __init__(self, context, key: Key):
        self.context, self.key = context, key
        self.executor = SingleThreadedExecutor(context=context)
        self.error: Exception | None = None
        self.thread = threading.Thread(target=self._spin, name="hosted runs", daemon=False)
        self.thread.start()

    def _spin(self) -> None:
        try:
            with until_shutdown(self.context):
                self.executor.spin()
        except Exception as error:       # a node's callback failed: the runner stops the runs
            self.error = error

    def add(self, node: Node) -> None:
        self.executor.add_node(node)

    def remove(self, node: Node) -> None:
        """Stop spinning `node` and destroy it, in the executor's thread: between two
        callbacks, never during one of the node's (a recorder's flush into the bag it
        closes)."""
        removed = threading.Event()

        def removal() -> None:
            try:
                self.executor.remove_node(node)
                node.destroy_node()
            finally:
                removed.set()
        if self.thread.is_alive():               # else stopped by an error, or by the context's shutdown
            self.executor.create_task(removal)    # (an error in it stops the host, as a callback's does)
            while not removed.wait(0.05) and self.thread.is_alive():
                pass
        if not removed.is_set():
            removal()

    def close(self) -> None:
        """Destroy every node still hosted (closing their bags) and stop the executor."""
        for node in self.executor.get_nodes():
            self.remove(node)
        self.executor.shutdown()
        self.thread.join()


@dataclass
class HostedFlight:
    """A run in flight in the runner's process: its hosted manager and recorder, and what
    was heard of it."""
    config: RunConfig
    folder: RunFolder
    run_id: str
    host: Host
    record: bool
    replayed: int = 0                    # the episodes its bag gives back (a resumed run's)
    manager: Manager | None = None
    recorder: Recorder | None = None
    code: int | None = None              # its manager's exit code, once its evolution ended
    recorded: bool = False               # its recorder has recorded the run's end
    ended: float | None = None           # when its manager ended with 0
    last: RunStatus | None = None

    @classmethod
    def start(cls, host: Host, config: RunConfig, folder: RunFolder, verify: float, log, resumed: RunLog | None,
              run_id: str | None = None, record: bool = True) -> "HostedFlight":
        """Add a run's manager and recorder to `host`: from `resumed`, its bag's log (read
        with its results for a resume, which the manager takes as it is), or afresh; Failed
        if its manager cannot start (bad settings or bag)."""
        folder.path.mkdir(parents=True, exist_ok=True)
        run_id = resumed.run if resumed else run_id or uuid.uuid4().hex
        flight = cls(config, folder, run_id, host, record,
                     replayed=len(resumed.learned) * config.evals if resumed else 0)
        values = manager_parameters(config, folder.path, run_id, folder.bag if resumed else None, verify)
        try:     # a resumed run's manager has read its bag once made: its recorder may append to it then
            flight.manager = Manager(Namespace(key=host.key), f"manager_{run_id[:8]}",
                                     tuple(Parameter(name, value=value) for name, value in values.items()),
                                     log, flight._manager_ended, resumed)
        except Exception as error:
            raise Failed(f"the manager of {folder.path} failed: {error}") from None
        host.add(flight.manager)
        if record:
            flight.recorder = Recorder(Namespace(out=folder.bag, append=resumed is not None, run=run_id,
                                                 name=f"recorder_{run_id[:8]}", key=host.key), log, flight._recorded)
            host.add(flight.recorder)
        return flight

    def _manager_ended(self, code: int) -> None:
        self.code = code

    def _recorded(self) -> None:
        self.recorded = True

    def finished(self, pool: Pool, say: Callable[[str], None]) -> bool:
        """True once the run has finished and its bag is whole (its nodes are destroyed
        then); Failed if it cannot go on."""
        if self.host.error is not None:
            raise Failed(f"the hosted nodes failed ({self.host.error!r}); see {self.folder.nodes_log}")
        if self.code is None:
            return False
        if self.code != 0:
            raise Failed(f"the manager of {self.folder.path} failed (exit {self.code}): see {self.folder.nodes_log}")
        self.ended = self.ended or time.monotonic()
        if self.recorder is not None and not self.recorded:
            if time.monotonic() - self.ended < STOP_GRACE:
                return False
            say(f"the recorder of {self.folder.path} did not see the run's end; stopping it")
        for node in (self.manager, self.recorder):
            if node is not None:
                self.host.remove(node)
        missing = self.record and self.folder.incomplete(self.run_id)
        if missing:
            raise Failed(f"{self.folder.path} finished, but its bag is not whole: {missing}")
        return True

    def processes(self) -> list:
        return []                        # its nodes are the host's, which the runner closes

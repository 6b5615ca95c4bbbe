"""One run in flight: its manager and its recording. A new run starts afresh; a run whose
folder has a bag goes on from it (the manager replays what it holds). A dead recorder is
started again and appends to the bag; the run is done once its manager has written the
files and its bag is whole."""
import dataclasses
import shutil
import subprocess
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import RunLog
from vsr_evolution.core.settings import EXTRA
from vsr_evolution.deploy.folder import RunFolder, holds_run, recovered, recovered_topics
from vsr_evolution.deploy.pool import STOP_GRACE, Children, Pool, ending, executable, stop
from vsr_msgs.msg import RunStatus


class Failed(Exception):
    """A run that cannot go on: the runner stops (what is finished is kept)."""


def parameter(name: str, value) -> list[str]:
    """`-p name:=value`; ROS reads the value as YAML, so a string is quoted (else an out
    folder named 2026 would arrive as an integer)."""
    if isinstance(value, bool):
        text = str(value).lower()
    elif isinstance(value, (str, Path)):
        text = "'" + str(value).replace("'", "''") + "'"
    else:
        text = repr(value)
    return ["-p", f"{name}:={text}"]


def manager_parameters(config: RunConfig | None, out: Path, run_id: str, resume: Path | None = None,
                       verify: float = EXTRA["verify"]) -> dict:
    """The manager's ROS parameters: every setting (or the bag it resumes), its folder and run id."""
    values = {"verify": float(verify)}
    for field in dataclasses.fields(RunConfig) if resume is None else ():
        values[field.name] = getattr(config, field.name)
    values |= {"resume": str(resume)} if resume else {}
    return values | {"out": str(out), "run_id": run_id}


def manager_arguments(config: RunConfig | None, out: Path, run_id: str, resume: Path | None = None,
                      verify: float = EXTRA["verify"]) -> list[str]:
    """The manager's command line: its parameters as ROS arguments."""
    return [executable("vsr-manager"), "--ros-args"] + [
        word for name, value in manager_parameters(config, out, run_id, resume, verify).items()
        for word in parameter(name, value)]


def resume_point(folder: RunFolder, config: RunConfig, say: Callable[[str], None],
                 results: str = "none") -> RunLog | None:
    """What a run goes on from: the log of its folder's bag (recovered if it was killed;
    with what `results` keeps of its results), None to start afresh (no bag, or one whose
    recorder died before it held the run); Failed if the bag cannot be read or is
    another run's."""
    if not folder.bag.exists():
        return None
    try:
        held = recovered_topics(folder.bag)
        if not holds_run(held):
            shutil.rmtree(folder.bag)
            say(f"{folder.bag} held no run (its recorder was killed first): {folder.path} starts afresh")
            return None
        log = recovered(folder.bag, say, results)
    except Exception as error:        # whatever the reader says of a broken bag, said as such
        raise Failed(f"cannot resume {folder.path} from {folder.bag}: {error}") from None
    if log.config != config:
        raise Failed(f"{folder.bag} is the bag of another run ({log.config}), not of {folder.path}")
    return log


@dataclass
class Flight:
    """A run in flight: its manager, its recorder, and what was heard of it."""
    config: RunConfig
    folder: RunFolder
    run_id: str
    manager: subprocess.Popen
    recorder: subprocess.Popen | None
    record: bool
    children: Children
    log: object
    replayed: int = 0                    # the episodes its bag gives back (a resumed run's)
    ended: float | None = None           # when its manager exited 0
    last: RunStatus | None = None

    @classmethod
    def start(cls, children: Children, config: RunConfig, folder: RunFolder, verify: float, log,
              resumed: RunLog | None, run_id: str | None = None, record: bool = True) -> "Flight":
        """Start a run's manager and its recorder: from `resumed`, its bag's log, or afresh.
        A resumed run's recorder opens the bag once the manager has read it (vsr-recorder)."""
        folder.path.mkdir(parents=True, exist_ok=True)
        run_id = resumed.run if resumed else run_id or uuid.uuid4().hex
        manager = children.start(manager_arguments(config, folder.path, run_id, folder.bag if resumed else None,
                                                   verify=verify), log, "-r", f"__node:=manager_{run_id[:8]}")
        flight = cls(config, folder, run_id, manager, None, record, children, log,
                     replayed=len(resumed.learned) * config.evals if resumed else 0)
        if record:
            flight.recorder = flight._recorder(append=resumed is not None)
        return flight

    def _recorder(self, append: bool) -> subprocess.Popen:
        return self.children.start([executable("vsr-recorder"), "--out", str(self.folder.bag), "--run", self.run_id,
                                    "--name", f"recorder_{self.run_id[:8]}"] + (["--append"] if append else []),
                                   self.log)

    def finished(self, pool: Pool, say: Callable[[str], None]) -> bool:
        """True once the run has finished and its bag is whole, starting its recorder again
        meanwhile if it dies; Failed if it cannot go on."""
        if self.recorder is not None and self.recorder.poll() not in (None, 0) and self.manager.poll() is None:
            pool.ended(f"the recorder of {self.folder.path}", self.recorder, say)     # another appends to the bag
            if self.folder.bag.exists():
                try:
                    recovered_topics(self.folder.bag)
                except Exception as error:
                    raise Failed(f"the bag of {self.folder.path} cannot be recovered: {error}") from None
            self.recorder = self._recorder(append=self.folder.bag.exists())
        code = self.manager.poll()
        if code is None:
            return False
        if code != 0:
            raise Failed(f"the manager of {self.folder.path} failed ({ending(code)}): see {self.folder.nodes_log}")
        self.ended = self.ended or time.monotonic()
        if self.recorder is not None and self.recorder.poll() is None:     # it stops once it has the run's end
            if time.monotonic() - self.ended < STOP_GRACE:
                return False
            say(f"the recorder of {self.folder.path} did not see the run's end; stopping it")
            stop([self.recorder])
        missing = self.record and self.folder.incomplete(self.run_id)
        if missing:
            raise Failed(f"{self.folder.path} finished, but its bag is not whole: {missing}")
        return True

    def processes(self) -> list[subprocess.Popen]:
        return [self.manager] + ([self.recorder] if self.recorder else [])

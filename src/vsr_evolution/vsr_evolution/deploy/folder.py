"""A run's folder, its layout in one place: the bag, nodes.log, the files vsr-evolve
writes too (generations.csv, result.json, run.log) and finished.json, which says that
the bag, as its files are now, is a finished and whole bag of the run."""
import csv
import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from vsr_evolution.core.records import GENERATIONS, RESULT, RUN_LOG
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import RunLog, read_run
from vsr_msgs_py import topics
from vsr_msgs_py.bag import EmptyFile, IncompleteBag, check, recover

BAG = "bag"
NODES_LOG = "nodes.log"
FINISHED = "finished.json"


@dataclass(frozen=True)
class RunFolder:
    path: Path

    @property
    def bag(self) -> Path:
        return self.path / BAG

    @property
    def nodes_log(self) -> Path:
        return self.path / NODES_LOG

    def clear(self) -> list[str]:
        """Remove the files of a run from the folder (its key and anything else stay); the
        names of those it held."""
        held = [name for name in (BAG, NODES_LOG, RESULT, GENERATIONS, FINISHED, RUN_LOG)
                if (self.path / name).exists()]
        for name in held:
            if name == BAG:
                shutil.rmtree(self.bag)
            else:
                (self.path / name).unlink()
        return held

    def episodes(self) -> int:
        """The episodes of a run whose files are written (the last row of its generations.csv)."""
        with open(self.path / GENERATIONS, newline="") as f:
            return int(list(csv.DictReader(f))[-1]["episodes"])

    def finished_episodes(self, config: RunConfig) -> int | None:
        """The episodes of the run if its files are written and its bag is whole, None if
        it is not finished; ValueError if its bag is another run's. A bag found whole once
        is not read again while its files are unchanged: a paper-size run's bag is 1.3 GB."""
        if (self.path / RESULT).exists() and self.marked(config):
            return self.episodes()
        try:
            log = read_run(self.bag, results="none")
            episodes = self.episodes()
        except Exception:          # no bag, a killed or broken one, no files yet: resumed (or started) later
            return None
        if log.config != config:
            raise ValueError(f"{self.bag} is the bag of another run ({log.config}), not of {self.path}")
        if not (log.finished and (self.path / RESULT).exists()):
            return None
        self.mark(config)
        return episodes

    def _bag_files(self) -> dict:
        return {path.name: [path.stat().st_size, path.stat().st_mtime_ns] for path in sorted(self.bag.iterdir())}

    def mark(self, config: RunConfig) -> None:
        """Say that the bag, as its files are now, is a finished bag of the run."""
        (self.path / FINISHED).write_text(json.dumps({"config": config.as_dict(), "bag": self._bag_files()},
                                                     indent=1) + "\n")

    def marked(self, config: RunConfig) -> bool:
        """True if the folder says its bag, as its files are now, is a finished bag of the run."""
        try:
            said = json.loads((self.path / FINISHED).read_text())
            return said == {"config": config.as_dict(), "bag": self._bag_files()}
        except (OSError, ValueError):
            return False

    def incomplete(self, run_id: str) -> str:
        """What the bag of a finished run lacks ('' if nothing): every generation's bodies,
        figures and results must be in it, for a resume, vsr-replay and vsr-analyze."""
        try:
            log = read_run(self.bag, run_id, results="none")
        except IncompleteBag:
            return "it was not closed (vsr-bag recover mends it)"
        except ValueError as error:
            return str(error)
        if not log.finished:
            return f"generation {log.last_complete() + 1} of {log.config.gens} is not complete in it"
        if topics.RUN_EXTRAS not in check(self.bag).topics:
            return f"it has no {topics.RUN_EXTRAS} (the run's fixed bodies and teacher samples)"
        return ""


def recovered(bag: Path, say: Callable[[str], None], results: str = "none") -> RunLog:
    """The run of a bag (its settings and run id, and what `results` keeps of its results:
    runlog.KEPT), recovered first if its recorder was killed; ValueError if it is not a
    run's bag."""
    try:
        return read_run(bag, results=results)
    except IncompleteBag:
        info = recover(bag)
        say(f"{bag} was not closed (the run was killed): recovered, {info.message_count} messages saved")
        return read_run(bag, results=results)


def recovered_topics(bag: Path) -> set[str]:
    """The topics a bag holds, recovered first if its writer was killed; none if it was
    killed before its one file had a header."""
    try:
        return set(check(bag).topics)
    except IncompleteBag:
        try:
            recover(bag)
        except EmptyFile:
            return set()
        return set(check(bag).topics)


def holds_run(held: set[str]) -> bool:
    """Whether a bag holding the topics `held` holds something of a run: a result, or all of
    its settings (a recorder killed as its run began may have recorded some of them only, and
    one without /vsr/run_rules reads as a run of the rules of before 2026-12-20)."""
    return topics.RUN in held and (topics.RESULTS in held or {topics.RUN_EXTRAS, topics.RUN_RULES} <= held)

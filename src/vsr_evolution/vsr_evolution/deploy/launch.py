"""One run on a pool of its own (vsr-launch, and `ros2 launch vsr_evolution
evolution.launch.py`): a runner of one run, whose folder holds the pool's log and key too."""
import uuid
from pathlib import Path
from typing import Callable

from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import RunLog
from vsr_evolution.deploy.folder import RunFolder, holds_run, recovered, recovered_topics
from vsr_evolution.deploy.pool import PoolSettings, pool_key
from vsr_evolution.deploy.runner import Progress, Runner, Scheduled
from vsr_msgs.msg import CampaignStatus, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.text import plural


def resumed_run(out: Path, say: Callable[[str], None]) -> RunLog:
    """The run of OUT's bag to go on with, recovered first if it was killed; ValueError
    if OUT holds no run's bag, or one killed as its run began (nothing to go on from)."""
    bag = RunFolder(out).bag
    if not bag.exists():
        raise ValueError(f"{out} has no bag ({bag}) to resume from")
    held = recovered_topics(bag)
    if topics.RUN in held and not holds_run(held):        # without /vsr/run, recovered says what it is
        raise ValueError(f"{bag} holds no result and not all of the run's settings (its recorder was killed as "
                         f"the run began): nothing to go on from; start the run again (--overwrite)")
    return recovered(bag, say)


def launch_run(config: RunConfig, out: Path, settings: PoolSettings, resumed: RunLog | None, record: bool,
               say: Callable[[str], None], report: Callable[[RunStatus], None], overwrite: bool = False) -> int:
    """Run one run into OUT (afresh, or on from `resumed`) on a pool of its own; `report`
    gets each status of the run. The exit code: 0, 1 failed, 130 interrupted; ValueError
    before anything starts if OUT holds a recorded run already (unless `overwrite`: then
    its files are removed first) or the key is unreadable."""
    folder = RunFolder(out)
    key_file, key = pool_key(settings.key, out, say)
    if overwrite and not resumed:
        removed = folder.clear()
        if removed:
            say(f"--overwrite: removed {', '.join(removed)} from {out}")
    if not resumed and record and folder.bag.exists():
        raise ValueError(f"{folder.bag} exists: a run was recorded there; --resume {out}, --overwrite, or choose "
                         f"another --out")
    run_id = resumed.run if resumed else uuid.uuid4().hex
    scheduled = Scheduled(config, folder, config.pop * config.gens, resumed=resumed, run_id=run_id)

    def heard(status: CampaignStatus, run: RunStatus | None) -> None:
        if run is not None:
            report(run)
    nodes = ["the recorder"] * record + ["the archive", "the assigner", "the manager",
                                         plural(settings.learners, "learner"), plural(settings.workers, "worker")]
    say(f"starting {', '.join(nodes[:-1])} and {nodes[-1]}, each a process; their output goes to "
        f"{folder.nodes_log}")
    runner = Runner(settings, key_file, key, out, run_id[:8], in_flight=1, bodies_in_flight=config.pop,
                    name="launcher", label=str(out), say=say, report=heard, record=record, publish=False)
    return runner.run([scheduled], Progress(scheduled.jobs, scheduled.jobs * config.evals, 1))

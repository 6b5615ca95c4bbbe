"""A campaign on one pool (vsr-campaign): its folder (DIR/campaign.yaml, the key, nodes.log,
and each run's folder DIR/<stage>/<task>/<strategy>/seed<k>/), the runs still to do, and
the runner that does them. A later stage's run starts once the evolution runs whose best
bodies it learns on are finished."""
import json
import uuid
from pathlib import Path
from typing import Callable

import numpy as np

from vsr_evolution.campaign.plan import FILE, PRESETS, Campaign, PlannedRun
from vsr_evolution.core.records import RESULT
from vsr_evolution.deploy.folder import BAG, RunFolder
from vsr_evolution.deploy.pool import PoolSettings, pool_key
from vsr_evolution.deploy.runner import Progress, Runner, Scheduled
from vsr_msgs.msg import CampaignStatus, RunStatus
from vsr_msgs_py.text import plural
from vsr_sim.body import to_text


def settled_campaign(name: str | None, out: Path | None, resume: Path | None) -> tuple[Path, Campaign]:
    """The campaign's folder and settings (run_campaign makes a new one's folder);
    ValueError for a bad file, or a folder that is not the campaign's or would be
    overwritten (nothing is written then)."""
    if resume:
        if out:
            raise ValueError("give --out for a new campaign or --resume for one that was stopped, not both")
        if not (resume / FILE).exists():
            raise ValueError(f"{resume} is not a campaign's folder: it has no {FILE}")
        campaign = Campaign.saved(resume)
        other = name and campaign.diff(Campaign.named(name))
        if other:
            raise ValueError(f"{resume} is a campaign of other settings than {name} ({other}: the folder's first); "
                             f"resume it without naming a campaign, or choose another folder")
        return resume, campaign
    if not name or not out:
        raise ValueError(f"give a campaign (a file, or one of {', '.join(PRESETS)}) and --out DIR, or --resume DIR")
    campaign = Campaign.named(name)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} is a file: a campaign needs a folder of its own")
    if (out / FILE).exists():
        raise ValueError(f"{out} holds a campaign already: --resume {out} goes on with it")
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"{out} is not empty: a new campaign needs a folder of its own")
    return out, campaign


def best_in(folder: Path) -> Callable[[Path], tuple[float, str]]:
    """The `best` of PlannedRun.resolved: (q*, body text) of a finished run of the campaign."""
    def best(run: Path) -> tuple[float, str]:
        result = json.loads((folder / run / RESULT).read_text())
        return result["q_star"], to_text(np.array(result["body"]))
    return best


def strays(folder: Path, runs: list[PlannedRun]) -> list[Path]:
    """The run folders of `folder` (stage/task/strategy/seed<k>/ with a bag) that its plan
    does not name: an earlier layout's, which the campaign neither uses nor removes."""
    planned = {folder / run.folder for run in runs}
    return sorted(bag.parent for bag in folder.glob(f"*/*/*/seed*/{BAG}") if bag.parent not in planned)


def schedule(folder: Path, runs: list[PlannedRun]) -> tuple[list[Scheduled], Progress]:
    """The campaign's runs still to do, and what is done; ValueError (or OSError) if a
    finished run's files cannot be read or its bag is another run's."""
    progress = Progress(sum(r.jobs for r in runs), sum(r.jobs * r.config.evals for r in runs), len(runs))
    pending = []
    for planned in runs:
        def ready(done: set, planned=planned) -> bool:
            return all(folder / source in done for group in planned.sources for source in group)

        scheduled = Scheduled(planned.config, RunFolder(folder / planned.folder), planned.jobs, ready,
                              resolve=(lambda planned=planned: planned.resolved(best_in(folder)).config)
                              if planned.sources else None)
        episodes = None               # its bodies are not evolved yet, or it is not finished
        if ready(progress.done):
            scheduled.config, scheduled.resolve = planned.resolved(best_in(folder)).config, None    # resolved once
            episodes = scheduled.folder.finished_episodes(scheduled.config)
        if episodes is None:
            pending.append(scheduled)
        else:
            progress.count(scheduled, episodes)
    return pending, progress


def run_campaign(folder: Path, campaign: Campaign, settings: PoolSettings, say: Callable[[str], None],
                 report: Callable[[CampaignStatus, RunStatus | None], None]) -> int:
    """Do what is left of a settled campaign on a pool of its own, then its analysis (into
    DIR/analysis): the exit code (0, 1 failed, 130 interrupted); ValueError before
    anything is written if the key is unreadable."""
    key_file, key = pool_key(settings.key, folder, say)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / FILE).exists():
        campaign.save(folder)
    runs = campaign.runs()
    for stray in strays(folder, runs):
        say(f"{stray} is not a run of this campaign's plan (an earlier layout's?): left as it is, not used")
    try:
        pending, progress = schedule(folder, runs)
    except (OSError, ValueError, KeyError) as error:
        say(f"{error}; nothing was started")
        return 1
    say(f"campaign {folder}: {len(runs)} runs, {progress.runs_done} finished, {len(pending)} to run "
        f"({campaign.in_flight} at once)")
    if pending:
        in_flight = min(campaign.in_flight, len(runs))
        runner = Runner(settings, key_file, key, folder, uuid.uuid4().hex[:8], in_flight,
                        bodies_in_flight=max(r.config.pop for r in runs) * in_flight, name="campaign",
                        label=str(folder.resolve()), say=say, report=report, hosted=True)
        code = runner.run(pending, progress)
        if code:
            return code
    # Imported here: with matplotlib and scipy it costs 1.5-2 s, which the runs need not wait for.
    from vsr_evolution.analysis.report import analyze_campaign

    try:
        analysis = analyze_campaign(folder, say=say)
    except ValueError as error:
        say(f"the analysis failed: {error}")
        return 1
    say(f"{plural(analysis.runs, 'run')} analysed; {len(analysis.files)} files in {analysis.out}/ (open index.html)")
    return 0

"""vsr-campaign: the runs of a campaign (a file, or a preset: paper, small, smoke; see
vsr_evolution.campaign.plan and docs/campaigns.md) on one pool of nodes: one archive,
L learners and W simulation workers serve every run, and up to `in_flight` runs (each
its manager and recorder, nodes of this process) are in flight at once, so that the pool
keeps busy while a run waits at its generation barrier. Each run's files (generations.csv, result.json,
run.log, its bag, nodes.log; finished.json once its bag is found whole) go to
DIR/<stage>/<task>/<strategy>/seed<k>/; its
generations.csv and result.json are vsr-evolve's with the same options, byte for byte.
A later stage's run starts once the evolution runs whose best bodies it learns on are
finished (vsr_evolution.campaign.plan says which).
DIR/campaign.yaml holds the resolved settings, DIR/analysis/ the figures and tests of
vsr-analyze at the end.
One live progress line (runs, jobs, episodes, rate, ETA) goes to the terminal, and the
same to /vsr/campaign (vsr_msgs/CampaignStatus) for remote watching. Stopped or killed,
`vsr-campaign --resume DIR` goes on: finished runs are kept as they are, unfinished
ones go on from their bags, and the files at the end are those of an uninterrupted
campaign. A node that dies is started again, as vsr-launch does. More learners and
workers can join from other hosts with the key
(DIR/key, or --key); `--discovery-server` runs the campaign without multicast, as
vsr-launch's does.
"""
import argparse
import os
import sys
import time
from pathlib import Path

from tqdm import tqdm

from vsr_evolution.campaign.plan import PRESETS
from vsr_evolution.core.options import input_error
from vsr_evolution.deploy.campaign import run_campaign, settled_campaign
from vsr_evolution.deploy.pool import add_pool_arguments, pool_settings, start_errors
from vsr_msgs.msg import CampaignStatus, RunStatus
from vsr_msgs_py.text import LINE_PERIOD, seconds

FALLBACK_SIZE = (100, 24)     # columns and rows of a terminal that reports none


def say(said: str) -> None:
    """A line above the progress bar."""
    tqdm.write(said, file=sys.stderr)


def line(status: CampaignStatus) -> str:
    """The progress line of a log file."""
    return (f"runs {status.runs_done}/{status.runs_total} ({status.runs_in_flight} in flight), "
            f"jobs {status.jobs_done}/{status.jobs_total}, episodes {status.episodes} "
            f"({status.episodes_per_s:.2f}/s), elapsed {seconds(status.elapsed)}, ETA {seconds(status.eta)}")


class Bar:
    """The campaign's progress: a bar in a terminal, elsewhere a line every LINE_PERIOD."""

    def __init__(self):
        self.live, self.bar, self.printed = sys.stderr.isatty(), None, 0.0
        # A terminal of unknown size (0 x 0, as a new pseudo-terminal's) gets a bar of
        # FALLBACK_SIZE: tqdm would draw none at all.
        self.columns = os.get_terminal_size(sys.stderr.fileno()).columns if self.live else 0

    def __call__(self, status: CampaignStatus, heard: RunStatus | None) -> None:
        if heard is not None:
            return
        if self.bar is None:
            known = self.columns > 0
            self.bar = tqdm(total=status.jobs_total, initial=status.jobs_done, unit="robot", desc="campaign",
                            file=sys.stderr, dynamic_ncols=known, ncols=None if known else FALLBACK_SIZE[0],
                            nrows=None if known else FALLBACK_SIZE[1],
                            disable=not self.live, bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} robots{postfix}")
        self.bar.update(status.jobs_done - self.bar.n)
        self.bar.set_postfix_str(f"runs {status.runs_done}/{status.runs_total} ({status.runs_in_flight} in flight), "
                                 f"episodes {status.episodes}, {status.episodes_per_s:.2f}/s, "
                                 f"elapsed {seconds(status.elapsed)}, ETA {seconds(status.eta)}", refresh=True)
        done = status.runs_done == status.runs_total
        if not self.live and (time.monotonic() - self.printed >= LINE_PERIOD or done):
            self.printed = time.monotonic()
            print(line(status), file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-campaign", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("campaign", nargs="?", help=f"a campaign file, or a preset: {', '.join(PRESETS)}")
    parser.add_argument("--out", type=Path, metavar="DIR", help="the new campaign's folder (new or empty)")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="go on with the campaign of DIR")
    add_pool_arguments(parser, "DIR")
    options = parser.parse_args(argv)
    errors = start_errors(options, options.out or options.resume or Path())
    try:
        folder, campaign = settled_campaign(options.campaign, options.out, options.resume)
    except ValueError as error:
        errors.insert(0, str(error))
    if errors:
        input_error(parser, errors)
    bar = Bar()
    try:
        code = run_campaign(folder, campaign, pool_settings(options), say, bar)
    except ValueError as error:
        parser.error(str(error))
    finally:
        bar.close()
    if code == 1:
        print(f"vsr-campaign: what is finished is kept: --resume {folder} goes on", file=sys.stderr)
    elif code == 130:
        print(f"vsr-campaign: --resume {folder} goes on", file=sys.stderr)
    return code

"""vsr-analyze: the analysis of recorded runs, from their bags alone.

Per run: q*, best and median q and diversity per generation, descriptors of the best
body. Across runs, grouped by task and strategy: boxplots of q* and pairwise two-sided
Mann-Whitney U tests with Benjamini-Hochberg correction, as in the paper. Writes
runs.csv, generations.csv, tests.csv, PNG figures (fitness, diversity, q*, descriptors
per task), summary.md and index.html (all of them in one page, with an animation of the
best robot of each task and strategy in robots/, for a browser) into --out. A run that did not finish counts with the
generations it completed (and says so). Given a campaign's folder (vsr-campaign), it
analyses the campaign's runs, each named by its folder, into DIR/analysis; a run whose
bag is unreadable (killed: vsr-bag recover mends it) or has no complete generation yet
is left out, and said so. A non-empty --out is refused unless --overwrite is given
(then files of the same names are replaced); a campaign's own DIR/analysis is always
written anew. The later stages' finished runs add potential.csv and .png
(each best body re-learned on each task, with a Kruskal-Wallis test across strategies in
potential_tests.csv) and bo_effectiveness.csv and _<task>.png (best q so far against
learning iteration for No-BO, IL and SL, with the Mann-Whitney U tests of the pairs in
bo_effectiveness_tests.csv), and their sections of summary.md.
"""
import argparse
import sys
from functools import partial
from pathlib import Path

from vsr_evolution.analysis.report import analyze_bags, analyze_campaign
from vsr_evolution.campaign.plan import FILE
from vsr_evolution.core.options import input_error, out_errors
from vsr_msgs_py.text import plural


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-analyze", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", type=Path,
                        help="bag folders (a run's RUN_DIR/bag), or one campaign's folder (vsr-campaign's DIR)")
    parser.add_argument("--out", type=Path,
                        help="folder for the tables, figures and summary (default for a campaign: DIR/analysis)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out, replacing the files of an earlier analysis")
    options = parser.parse_args(argv)
    campaign = len(options.bags) == 1 and (options.bags[0] / FILE).exists()
    if not campaign and options.out is None:
        parser.error("--out is required unless the one folder given is a campaign's")
    errors = out_errors(options.out, options.overwrite, what="analysis") if options.out else []
    if errors:
        input_error(parser, errors)
    say = partial(print, file=sys.stderr)
    try:
        if campaign:
            analysis = analyze_campaign(options.bags[0], options.out, say=say)
        else:
            analysis = analyze_bags(options.bags, options.out, say=say)
    except ValueError as error:                    # a bag that is not a run's, or has no generation
        print(f"vsr-analyze: {error}", file=sys.stderr)
        return 2
    print(f"{plural(analysis.runs, 'run')} analysed; {len(analysis.files)} files in {analysis.out}/ "
          f"(open index.html, or read summary.md)")
    return 0

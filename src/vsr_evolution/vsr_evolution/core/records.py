"""The files a run leaves in its output folder, identical for identical runs.

generations.csv and result.json hold only what the seed and settings decide (floats
in full precision), so two runs can be compared byte for byte; timings and host names
go to run.log.
"""
import csv
import json
from pathlib import Path

from vsr_evolution.core.run import GenerationStats, RunResult

GENERATIONS, RESULT, RUN_LOG = "generations.csv", "result.json", "run.log"       # their names
GENERATION_FIELDS = ("generation", "best_q", "median_q", "diversity", "episodes", "unstable")


def write_csv(path: Path, fields, rows) -> Path:
    """`rows` (mappings) as CSV: floats as repr (full precision), None as empty, "\\n" line ends,
    so the same rows always give the same bytes. Also vsr-analyze's tables."""
    def cell(value):
        return "" if value is None else repr(value) if isinstance(value, float) else value
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(fields)
        writer.writerows([cell(row[k]) for k in fields] for row in rows)
    return path


def write_generations(path: Path, generations: list[GenerationStats]) -> None:
    write_csv(path, GENERATION_FIELDS, ({k: getattr(g, k) for k in GENERATION_FIELDS} for g in generations))


def write_result(path: Path, run: RunResult) -> None:
    result = {
        "q_star": run.q_star,
        "unstable_episodes": run.unstable,
        "generation": run.best.generation,
        "robot": run.best.robot,
        "body": run.best_body.tolist(),
        "parameters": run.best.brain.tolist(),
        "seed": run.config.seed,
        "config": run.config.as_dict(),
    }
    Path(path).write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")

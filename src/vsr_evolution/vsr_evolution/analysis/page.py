"""index.html of an analysis: its robots, summary, figures and tables in one page that a
browser reads offline, with no script and no file from outside the analysis folder.

The robots are the best of each task and strategy: the robot of the best run's q*, drawn
from its bag (vsr-replay robot --best) into robots/<task>_<strategy>.gif.
"""
import csv
import html
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import markdown

from vsr_evolution.analysis.replay import replayed_robot
from vsr_evolution.analysis.style import paper_name

PAGE = "index.html"
ROBOTS = "robots"
TABLE_ROWS = 40              # a longer table is linked, not shown
STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 70em; padding: 0 1em; color: #222; }
h1, h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
figure { display: inline-block; margin: .5em; vertical-align: top; text-align: center; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #555; }
table { border-collapse: collapse; margin: .5em 0 1.5em; font-size: .85em; }
th, td { border: 1px solid #ccc; padding: .2em .5em; text-align: right; }
th { background: #f3f3f3; }
"""


@dataclass(frozen=True)
class Best:
    """The best run of a task and strategy: where its robot of q* is recorded."""
    task: str
    strategy: str
    run: str                 # its name in the analysis
    q_star: float
    bag: Path
    run_id: str


def write_page(out: Path, files: list[Path], best: list[Best], title: str) -> list[Path]:
    """index.html in `out` and the robots it shows; the paths written."""
    drawn = [_draw(b, out) for b in best]
    drawn_paths = [path for _, path in drawn if path]
    parts = [f"<h1>{html.escape(title)}</h1>",
             f"<p>Written {datetime.now():%Y-%m-%d %H:%M} by vsr-analyze into {html.escape(str(out))}.</p>"]
    if drawn:
        parts += ["<h2>The best robot of each task and strategy</h2>"] + [figure for figure, _ in drawn]
    summary = out / "summary.md"
    if summary.exists():
        parts.append(markdown.markdown(summary.read_text(), extensions=["tables"]))
    figures = [f for f in files if f.suffix == ".png"]
    if figures:
        parts += ["<h2>Figures</h2>"] + [_image(f.name, f.stem.replace("_", " ")) for f in figures]
    tables = [f for f in files if f.suffix == ".csv"]
    if tables:
        parts += ["<h2>Tables</h2>"] + [_table(f) for f in tables]
    page = out / PAGE
    page.write_text('<!DOCTYPE html>\n<html lang="en">\n<head><meta charset="utf-8">'
                    f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>\n<body>\n"
                    + "\n".join(parts) + "\n</body>\n</html>\n")
    return drawn_paths + [page]


def _draw(best: Best, out: Path) -> tuple[str, Path | None]:
    """The figure of a best robot, drawn from its bag, and the GIF's path; if it cannot be
    drawn, a line saying why and None (the rest of the page does not depend on it)."""
    path = out / ROBOTS / f"{best.task}_{best.strategy}.gif"
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        replayed = replayed_robot(best.bag, best.run_id, None, 0, True, path)
    except Exception as error:             # the page, after hours of a campaign, is written all the same
        said = f"{best.task}, {paper_name(best.strategy)}: the robot of {best.run} could not be drawn: {error}"
        return f"<p>{html.escape(said)}</p>", None
    check = "replayed bit for bit" if replayed.q == replayed.recorded_q else f"replayed q {replayed.q:.3f} DIFFERS"
    caption = (f"{best.task}, {paper_name(best.strategy)}: q* {best.q_star:.3f} ({best.run}, generation "
               f"{replayed.generation}, robot {replayed.robot}; {check})")
    return _image(f"{ROBOTS}/{path.name}", caption), path


def _image(src: str, caption: str) -> str:
    return (f'<figure><img src="{html.escape(src)}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _table(path: Path) -> str:
    """A CSV as an HTML table under its name, or a link to it if it is long."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    link = f'<h3><a href="{html.escape(path.name)}">{html.escape(path.name)}</a></h3>'
    if len(rows) - 1 > TABLE_ROWS:
        return link + f"<p>{len(rows) - 1} rows.</p>"
    head, *body = rows or [[]]
    cells = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    lines = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in body)
    return f"{link}<table><tr>{cells}</tr>{lines}</table>"

"""`reproduce report`: one static HTML page with every figure and table, ours beside the paper's.

    reproduce report                                   # results/ -> paper_figures/report.html
    reproduce report --results results --out paper_figures/report.html --reps 2000

Each experiment's figures and tables are redrawn from its results CSV into the report's folder
(so the page never shows a stale figure); an experiment without results is listed as
"not run yet: `reproduce <name>`". Runs of different profiles (smoke, small, paper) get a
subsection each, never one pooled figure; the viewmaps of results/viewmap/ close the page. The
paper's side is its caption and, where the appendix tables publish them, its numbers. Imports
neither torch nor dm_control.
"""
from __future__ import annotations

import argparse
import html
import re
import os
import sys
from pathlib import Path

from reproduce.experiments import EXPERIMENTS
from reproduce.figures.common import PAPER_TABLES, Options, fmt, paper_numbers, task_title
from reproduce.hooks import Request, hooks_of
from reproduce.results.collect import MissingResultsError, ResultsError

def paper_caption(name: str) -> str:
    """The paper's side of a section: its experiment spec's caption."""
    return EXPERIMENTS[name].paper if name in EXPERIMENTS else ""


CHECK_JS = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images), ok = 0;
  imgs.forEach(function (img) {
    var good = img.complete && img.naturalWidth > 0;
    img.setAttribute('data-loaded', good ? 'yes' : 'no');
    if (good) { ok += 1; }
  });
  var box = document.getElementById('image-check');
  box.setAttribute('data-total', imgs.length);
  box.setAttribute('data-ok', ok);
  box.textContent = ok + ' of ' + imgs.length + ' images loaded';
});
</script>"""
STYLE = """<style>
body { font-family: sans-serif; margin: 1.5em; max-width: 1500px; }
section { border-top: 1px solid #ccc; padding: 0.5em 0 1em; }
.pair { display: flex; gap: 2em; align-items: flex-start; }
.ours { flex: 3; } .paper { flex: 1; background: #f6f6f6; padding: 0.6em; font-size: 0.9em; }
img { max-width: 100%; display: block; margin: 0.4em 0; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.4em 0; }
td, th { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
.missing { color: #a00; } .error { color: #a00; white-space: pre-wrap; }
</style>"""


def inline_html(text: str) -> str:
    """Escaped `text` with Markdown's inline **bold** and `code` as HTML (what the tables use)."""
    out = html.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def md_table_html(text: str) -> str:
    """HTML of Markdown as written by figures.common.write_table and `reproduce claims`: '# ' headings,
    paragraphs and one pipe table, with inline bold and code."""
    parts, rows = [], [line for line in text.splitlines() if line.startswith("|")]
    for block in re.split(r"\n\s*\n", "\n".join(line for line in text.splitlines() if not line.startswith("|"))):
        block = " ".join(block.split())
        if block.startswith("#"):
            parts.append(f"<h3>{inline_html(block.lstrip('#').strip())}</h3>")
        elif block:
            parts.append(f"<p>{inline_html(block)}</p>")
    cells = [[inline_html(c.strip()) for c in row.strip("|").split("|")] for row in rows if not row.startswith("|---")]
    if cells:
        head = "".join(f"<th>{c}</th>" for c in cells[0])
        body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in cells[1:])
        parts.append(f"<table><tr>{head}</tr>{body}</table>")
    return "\n".join(parts)


def _paper_side(name: str, paper_tables: Path) -> str:
    text = f"<p><b>Paper.</b> {html.escape(paper_caption(name))}</p>"
    numbers = EXPERIMENTS[name].paper_numbers if name in EXPERIMENTS else None
    if numbers is None:
        return text
    table, tasks = numbers
    ref = paper_numbers(table, paper_tables)
    if tasks is not None:
        ref = ref[ref["task"].isin(tasks)]
    if ref.empty:
        return text
    cols = list(dict.fromkeys(ref["task"]))
    head = "<th>method</th>" + "".join(f"<th>{html.escape(task_title(t))}</th>" for t in cols)
    body = ""
    for method, part in ref.groupby("method", sort=False):
        cells = {r.task: fmt(r.mean, r.std, exact=True) for r in part.itertuples()}
        body += f"<tr><td>{html.escape(method)}</td>" + "".join(f"<td>{cells.get(t, '–')}</td>" for t in cols) + "</tr>"
    return text + f"<p>Appendix {table.replace('table', 'Table ')} (final return):</p><table><tr>{head}</tr>{body}</table>"


def _ours(paths: list[Path], page_dir: Path) -> str:
    parts = []
    for path in paths:
        rel = html.escape(os.path.relpath(path, page_dir))
        if path.suffix == ".png":
            parts.append(f'<img src="{rel}" alt="{html.escape(path.stem)}">')
        elif path.suffix == ".md":
            parts.append(md_table_html(path.read_text()))
    links = " ".join(f'<a href="{html.escape(os.path.relpath(p, page_dir))}">{html.escape(p.name)}</a>'
                     for p in paths if p.suffix in (".pdf", ".csv"))
    return "\n".join(parts) + (f"<p>Files: {links}</p>" if links else "")


def _by_profile(drawn: dict[str, list[Path]], page_dir: Path) -> str:
    """Ours, one subsection per profile (paper, small, smoke): the figures an experiment's hooks drew."""
    parts = []
    for profile, paths in drawn.items():
        tag = html.escape(profile)
        parts.append(f'<h3 data-profile="{tag}">profile {tag}</h3>' + _ours(paths, page_dir))
    return "\n".join(parts)


def viewmap_section(results: Path, page_dir: Path) -> tuple[str, str]:
    """(status, HTML) of the viewmaps (`reproduce viewmap`): one subsection per <results>/viewmap/<run>.json.

    Shows the heat maps `reproduce viewmap` drew beside the page; where it drew none there, they are
    drawn from the CSV (with the evaluation camera path when the run directory is at hand), and an
    existing figure is never overwritten."""
    import json

    import numpy as np

    from reproduce.figures.viewmap import AXES, plot_viewmap

    head = ('<section id="viewmap" data-status="{}"><h2>Viewmaps: a run\'s intrinsic rewards over fixed camera poses '
            '(reproduce viewmap)</h2>')
    metas = [p for p in sorted((results / "viewmap").glob("*.json")) if p.with_suffix(".csv").exists()]
    if not metas:
        return "missing", (head.format("missing") + '<p class="missing">not run yet: <code>reproduce viewmap RUN_DIR'
                           '</code></p></section>')
    parts = []
    for path in metas:
        try:
            meta = json.loads(path.read_text())
            run = meta["run"]
            pngs = [page_dir / f"viewmap_{run}_{grid}.png" for grid in (*AXES, "frames")]
            if not any(p.exists() for p in pngs[:len(AXES)]):
                states = Path(meta.get("run_dir", "")) / "eval_states.npz"
                pose = np.load(states)["camera_pose"] if states.is_file() else None
                plot_viewmap(path.with_suffix(".csv"), meta, pose, page_dir)
            body = _ours([p for p in pngs if p.exists()], page_dir)
            title = f"{run} ({meta['task']}, eval step {meta['eval_step']:,})"
        except (OSError, ValueError, KeyError) as err:
            title = path.stem
            body = f'<p class="error">could not draw {html.escape(str(path))}: {html.escape(str(err))}</p>'
        parts.append(f"<h3>{html.escape(title)}</h3>{body}")
    return "ok", head.format("ok") + "\n".join(parts) + "</section>"


def section(name: str, results: Path, page_dir: Path, opts: Options) -> tuple[str, str]:
    """(status, HTML) of one experiment: status 'ok', 'missing' or 'error'."""
    spec, hooks = EXPERIMENTS[name], hooks_of(name)
    title = f"{spec.figure}: {spec.description}" + (f" ({hooks.note})" if hooks.note else "")
    try:  # drawn by its hooks from its results (Fig. 1's own from results/fig1.csv)
        drawn = hooks.draw(name, Request(results=str(results), figures=str(page_dir)), opts=opts)
        status, ours = "ok", _by_profile(drawn, page_dir)
    except MissingResultsError:
        status, ours = "missing", f'<p class="missing">not run yet: <code>reproduce {name}</code></p>'
    except (ResultsError, ValueError, KeyError) as err:
        status, ours = "error", f'<p class="error">could not draw {name}: {html.escape(str(err))}</p>'
    body = (f'<section id="{name}" data-status="{status}"><h2>{html.escape(title)}</h2><div class="pair">'
            f'<div class="ours"><p><b>Ours.</b></p>{ours}</div>'
            f'<div class="paper">{_paper_side(name, opts.paper_tables)}</div></div></section>')
    return status, body


def claims_section(results: Path) -> tuple[str, str]:
    """(status, HTML) of the claims table: results/claims.csv as `reproduce claims` wrote it."""
    path = results / "claims.csv"
    head = '<section id="claims" data-status="{}"><h2>The paper\'s claims and their verdicts (reproduce claims)</h2>'
    if not path.exists():
        return "missing", head.format("missing") + '<p class="missing">not run yet: <code>reproduce claims</code></p></section>'
    import pandas as pd

    from reproduce.analyses.claims import to_markdown

    try:
        table = pd.read_csv(path, keep_default_na=False)
        text = to_markdown(table, str(table["runs_root"].iloc[0]) if len(table) else "?",
                           str(table["profile"].iloc[0]) if len(table) else "?")
    except (ValueError, KeyError, pd.errors.ParserError) as err:
        return "error", head.format("error") + f'<p class="error">could not read {html.escape(str(path))}: {html.escape(str(err))}</p></section>'
    return "ok", head.format("ok") + md_table_html(text) + "</section>"


def build(results: str | Path = "results", out: str | Path = "paper_figures/report.html",
          opts: Options | None = None) -> tuple[Path, dict[str, str]]:
    """Write the report page; returns its path and {experiment: 'ok' | 'missing' | 'error'}."""
    results, out = Path(results), Path(out)
    opts = opts or Options(quiet=True, paper_tables=PAPER_TABLES)
    out.parent.mkdir(parents=True, exist_ok=True)
    statuses, sections = {}, []
    statuses["claims"], text = claims_section(results)
    sections.append(text)
    for name in EXPERIMENTS:
        statuses[name], text = section(name, results, out.parent, opts)
        sections.append(text)
    statuses["viewmap"], text = viewmap_section(results, out.parent)
    sections.append(text)
    missing = [n for n, s in statuses.items() if s == "missing"]
    summary = ("<p>Not run yet: " + ", ".join(f"<code>reproduce {n}</code>" for n in missing) + "</p>") if missing else ""
    toc = " · ".join(f'<a href="#{n}">{n}</a>' for n in statuses)
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>MOSER reproduction report</title>{STYLE}"
            f"</head><body><h1>MOSER reproduction: ours beside the paper</h1>"
            f"<p>Every figure and table is drawn from <code>{html.escape(str(results))}/</code> CSVs only. "
            f"<span id='image-check'>images not checked (JavaScript off)</span></p><p>{toc}</p>{summary}"
            + "\n".join(sections) + f"{CHECK_JS}</body></html>")
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, out)
    return out, statuses


def main(argv: list[str] | None = None) -> int:
    """`reproduce report [--results DIR] [--out FILE] [--reps N]`; returns an exit code."""
    parser = argparse.ArgumentParser(prog="reproduce report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="results", help="folder of results CSVs (default results)")
    parser.add_argument("--out", default="paper_figures/report.html", help="the HTML page; figures go beside it")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replications for Fig. 4 (default 2000)")
    args = parser.parse_args(argv)
    if args.reps < 1:
        print("reproduce report: --reps must be >= 1", file=sys.stderr)
        return 2
    from reproduce.results.collect import check_writable

    if not Path(args.results).is_dir():
        print(f"reproduce report: --results {args.results} is not a folder; give the folder of results CSVs "
              "(default results)", file=sys.stderr)
        return 2

    try:
        check_writable(Path(args.out).parent, "--out")
    except ValueError as err:
        print(f"reproduce report: {err}", file=sys.stderr)
        return 2
    path, statuses = build(args.results, args.out, Options(reps=args.reps, quiet=True))
    for name, status in statuses.items():
        print(f"  {name:<10} {status}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

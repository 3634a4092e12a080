"""`reproduce report`: the HTML page from fixture CSVs, opened in a real headless browser."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from reproduce.commands import report
from reproduce.experiments import EXPERIMENTS
from reproduce.figures.common import Options

RESULTS = Path(__file__).parent / "fixtures" / "results"
FIGURES = ["fig3", "fig4", "fig5a", "fig5b", "fig6", "fig6_training", "fig7", "alpha", "intrinsic", "precision",
           "camera_variants", "fixed_camera", "camera_question", "sugarl_inverse", "sugarl_backbone"]
VIEWMAP_RUN = "moser_walker_walk_small_default_seed0"  # fixtures/results/viewmap/, as `reproduce viewmap` wrote it
VIEWMAPS = [f"viewmap_{VIEWMAP_RUN}_{grid}" for grid in ("d_el", "az_el")]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The report of every fixture experiment (Fig. 1's from fixtures/results/fig1.csv, through its hooks)."""
    out = tmp_path_factory.mktemp("report") / "figures" / "report.html"
    out.parent.mkdir()
    path, statuses = report.build(RESULTS, out, Options(reps=50, quiet=True))
    return path, statuses


def test_every_experiment_is_in_the_report(page):
    path, statuses = page
    assert statuses == {"claims": "ok", "fig1": "ok", **{name: "ok" for name in EXPERIMENTS}, "viewmap": "ok"}
    text = path.read_text()
    # The claims table (fixtures/results/claims.csv, as `reproduce claims` wrote it) with its rule.
    assert 'id="claims" data-status="ok"' in text and "Verdict rule." in text and "not enough evidence" in text
    for name in FIGURES + ["fig1"] + VIEWMAPS:
        assert f'src="{name}.png"' in text, name
    # Every experiment, Fig. 1 included, drawn by its hooks from the fixtures' one profile.
    assert text.count('<h3 data-profile="smoke">profile smoke</h3>') == len(EXPERIMENTS)
    assert "537 ± 64" in text and "| " not in text  # Table 1 as an HTML table, the paper's numbers beside
    assert "performance range under different runs" in text  # the paper's caption beside ours


def _browser() -> str | None:
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


def test_report_opens_in_a_headless_browser_and_every_image_loads(page, tmp_path):
    browser = _browser()
    if browser is None:
        pytest.skip("no chromium on PATH (scripts/setup.sh installs Debian's chromium with apt-get when run as root)")
    path, _ = page
    done = subprocess.run([browser, "--headless", "--disable-gpu", "--no-sandbox", f"--user-data-dir={tmp_path}",
                           "--allow-file-access-from-files", "--virtual-time-budget=10000", "--dump-dom",
                           path.resolve().as_uri()], capture_output=True, text=True, timeout=90)
    dom = done.stdout
    assert "<h1>MOSER reproduction" in dom, done.stderr[-2000:]
    check = re.search(r'id="image-check"[^>]*data-total="(\d+)"[^>]*data-ok="(\d+)"', dom)
    assert check, "the page's image check did not run:\n" + dom[:500]
    images = re.findall(r"<img [^>]*>", dom)
    assert int(check.group(1)) == len(images) == len(FIGURES) + 1 + len(VIEWMAPS)
    assert int(check.group(2)) == len(images), [i for i in images if 'data-loaded="yes"' not in i]
    assert all('data-loaded="yes"' in i for i in images)


def test_missing_and_corrupt_results_are_listed(tmp_path, capsys):
    results = tmp_path / "results"
    results.mkdir()
    (results / "fig5b.csv").write_text('experiment,method\n"broken,\n')
    out = tmp_path / "figures" / "report.html"
    assert report.main(["--results", str(results), "--out", str(out), "--reps", "10"]) == 0
    text = out.read_text()
    assert "not run yet: <code>reproduce fig3</code>" in text and "not run yet: <code>reproduce fig1</code>" in text
    assert re.search(r'id="fig5b" data-status="error".*?fig5b\.csv is not a readable CSV', text, re.S)
    assert "<img" not in text
    assert "fig5b      error" in capsys.readouterr().out


def test_profiles_are_drawn_apart(tmp_path):
    """A results CSV holding smoke and small runs: one subsection and one figure per profile, the
    small one first, and no figure pools the two profiles' seeds."""
    results = tmp_path / "results"
    results.mkdir()
    smoke = pd.read_csv(RESULTS / "precision.csv")  # final returns 100, 120 (MOSER), 110, 130 (fp32)
    small = smoke.assign(profile="small", **{"return": smoke["return"] + 1000})
    pd.concat([smoke, small]).to_csv(results / "precision.csv", index=False)
    out = tmp_path / "figures" / "report.html"
    _, statuses = report.build(results, out, Options(reps=10, quiet=True))
    assert statuses["precision"] == "ok"
    text = out.read_text()
    small_at, smoke_at = (text.index(f'<h3 data-profile="{p}">profile {p}</h3>') for p in ("small", "smoke"))
    assert small_at < smoke_at < text.index('id="fixed_camera"')
    assert text.index('src="small/precision.png"') < smoke_at < text.index('src="smoke/precision.png"')
    for profile, mean in (("small", 1110), ("smoke", 110)):
        tidy = pd.read_csv(out.parent / profile / "precision.csv").set_index("label")
        assert tidy.loc["MOSER", "final_mean"] == pytest.approx(mean) and tidy.loc["MOSER", "seeds"] == 2, profile


def test_viewmaps_are_shown_and_never_overwritten(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(RESULTS / "viewmap", results / "viewmap")
    out = tmp_path / "figures" / "report.html"
    out.parent.mkdir()
    _, statuses = report.build(results, out, Options(reps=10, quiet=True))
    text = out.read_text()
    assert statuses["viewmap"] == "ok" and f"<h3>{VIEWMAP_RUN} (walker_walk, eval step 100,000)</h3>" in text
    for name in VIEWMAPS:  # drawn from the CSV: `reproduce viewmap` drew none beside this page
        assert f'src="{name}.png"' in text and (out.parent / f"{name}.png").stat().st_size > 10_000
    mine = out.parent / f"{VIEWMAPS[0]}.png"
    mine.write_bytes(b"drawn by reproduce viewmap, with the camera path")
    report.build(results, out, Options(reps=10, quiet=True))
    assert mine.read_bytes() == b"drawn by reproduce viewmap, with the camera path"
    shutil.rmtree(results / "viewmap")
    _, statuses = report.build(results, out, Options(reps=10, quiet=True))
    assert statuses["viewmap"] == "missing" and "not run yet: <code>reproduce viewmap RUN_DIR</code>" in out.read_text()


def test_markdown_of_the_tables_is_rendered_not_shown():
    """The claims table's Markdown (a heading, paragraphs, bold verdicts, code) reaches the page as HTML."""
    from reproduce.commands.report import md_table_html

    page = md_table_html("# The claims, from `results/evidence`\n\nVerdict rule. Welch's\nt interval.\n\n"
                         "| claim | verdict |\n|---|---|\n| a < b | **not run** |")
    assert page.startswith("<h3>The claims, from <code>results/evidence</code></h3>")
    assert "<p>Verdict rule. Welch's t interval.</p>" in page.replace("&#x27;", "'")
    assert "<td>a &lt; b</td><td><b>not run</b></td>" in page
    assert "**" not in page and "`" not in page and "#" not in page.replace("&#x27;", "")

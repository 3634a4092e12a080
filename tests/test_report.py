"""`reproduce report`: the HTML page from fixture CSVs, opened in a real headless browser."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from reproduce.commands import report
from reproduce.experiments import EXPERIMENTS
from reproduce.figures.common import Options

RESULTS = Path(__file__).parent / "fixtures" / "results"
FIGURES = ["fig3", "fig4", "fig5a", "fig5b", "fig6", "fig6_training", "fig7", "alpha", "intrinsic", "precision",
           "camera_variants", "fixed_camera"]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The report of every fixture experiment, with a stand-in fig1.png from `reproduce fig1`."""
    out = tmp_path_factory.mktemp("report") / "figures" / "report.html"
    out.parent.mkdir()
    from reproduce.figures.common import plt

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    fig.savefig(out.parent / "fig1.png")
    plt.close(fig)
    path, statuses = report.build(RESULTS, out, Options(reps=50, quiet=True))
    return path, statuses


def test_every_experiment_is_in_the_report(page):
    path, statuses = page
    assert statuses == {"claims": "ok", "fig1": "ok", **{name: "ok" for name in EXPERIMENTS}}
    text = path.read_text()
    # The claims table (fixtures/results/claims.csv, as `reproduce claims` wrote it) with its rule.
    assert 'id="claims" data-status="ok"' in text and "Verdict rule." in text and "not enough evidence" in text
    for name in FIGURES + ["fig1"]:
        assert f'src="{name}.png"' in text, name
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
    assert int(check.group(1)) == len(images) == len(FIGURES) + 1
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

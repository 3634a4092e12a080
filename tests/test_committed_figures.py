"""The committed figures are what the drawers make of the committed CSVs: every figure and table that
`reproduce plot` / `reproduce report` would (re)write into paper_figures/ is drawn here into a scratch
folder from results/ and compared with the committed file, so a fresh clone's first report rewrites
nothing. Figures are compared as decoded pixels (PNG bytes change with zlib and matplotlib's
metadata); tables as text. PDFs are not compared: their bytes are vector output of one matplotlib
version, and each is drawn in the same call as its PNG.

A failure names the file and the command that redraws it (`reproduce plot <experiment>`).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image

from reproduce.experiments import EXPERIMENTS
from reproduce.figures.common import Options
from reproduce.hooks import Request, hooks_of
from reproduce.results.collect import MissingResultsError

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "paper_figures"
RESULTS = ROOT / "results"
DRAWN_FROM_RESULTS = {"fig1", "precision", "fixed_camera", "camera_variants", "camera_question", "sugarl_inverse",
                      "sugarl_backbone"}
"""The experiments whose results CSVs are committed today: each must be drawn (a lost CSV must not
pass by drawing nothing)."""
LEVEL = 32
"""A pixel differs when a channel moves by more than this (antialiasing noise stays below)."""
SAME_VERSION_SHARE, OTHER_VERSION_SHARE = 1e-4, 1e-2
"""The share of pixels that may differ: about 30 of a 660 x 473 figure when matplotlib is the version
that drew the committed file (a curve moved by one pixel moves some 50); with another version its
text rendering may differ, so only a changed layout or a changed figure fails."""


@pytest.fixture(scope="module")
def drawn(tmp_path_factory) -> dict[str, list[Path]]:
    """experiment -> the files its hooks draw from results/, into a scratch folder of its own."""
    out = {}
    for name in EXPERIMENTS:
        folder = tmp_path_factory.mktemp(name)
        try:
            by_profile = hooks_of(name).draw(name, Request(results=str(RESULTS), figures=str(folder)),
                                             opts=Options(quiet=True))
        except MissingResultsError:  # not run: nothing of it is committed
            continue
        out[name] = [(folder, p) for paths in by_profile.values() for p in paths]
    return out


def _version(png: Path) -> str:
    """The matplotlib version that wrote `png` (its 'Software' text chunk), '' when not recorded."""
    software = Image.open(png).info.get("Software", "")
    return software.split("version")[-1].split(",")[0].strip() if "Matplotlib" in software else ""


def _pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def test_every_committed_results_csv_is_drawn(drawn):
    assert DRAWN_FROM_RESULTS <= set(drawn), f"not drawn from results/: {sorted(DRAWN_FROM_RESULTS - set(drawn))}"


def test_committed_figures_and_tables_are_what_the_drawers_make(drawn):
    stale, compared = [], []
    for name, files in drawn.items():
        for folder, path in files:
            committed = COMMITTED / path.relative_to(folder)
            if not committed.exists() or path.suffix not in (".png", ".md", ".csv"):
                continue
            compared.append(committed.name)
            redraw = f"{committed.relative_to(ROOT)} is stale: `reproduce plot {name}` redraws it"
            if path.suffix != ".png":
                if path.read_text() != committed.read_text():
                    stale.append(redraw)
                continue
            new, old = _pixels(path), _pixels(committed)
            if new.shape != old.shape:
                stale.append(f"{redraw} (drawn {new.shape[1]}x{new.shape[0]}, committed {old.shape[1]}x{old.shape[0]})")
                continue
            share = float((np.abs(new - old).max(axis=-1) > LEVEL).mean())
            same = _version(committed) == matplotlib.__version__
            if share > (SAME_VERSION_SHARE if same else OTHER_VERSION_SHARE):
                stale.append(f"{redraw} ({share:.3%} of its pixels differ"
                             + ("" if same else f"; committed by matplotlib {_version(committed) or '?'}, "
                                f"this is {matplotlib.__version__}") + ")")
    assert {f"{n}.png" for n in DRAWN_FROM_RESULTS} <= set(compared), f"compared only {sorted(compared)}"
    assert not stale, "\n".join(stale)

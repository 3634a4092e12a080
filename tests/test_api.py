"""The Python API of docs/api.md: the README's example run as written, the re-exported names, the
version flag and the house papers (licence, citation, changelog)."""
from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import reproduce
from reproduce.cli import main as cli_main
from runtools import rows

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def readme_example() -> str:
    """The python block of the README's "Using it" section."""
    section = README.split("## Using it", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "the README's Using it section should hold one python example"
    return blocks[0]


def test_the_readme_example_runs_as_written(tmp_path: Path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", readme_example()], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    run = tmp_path / "runs" / "drq" / "reacher_easy" / "smoke" / "default" / "seed0"
    evals = rows(run / "eval.csv")
    assert [int(r["step"]) for r in evals] == [0, 1000]
    # What it printed is what the run wrote: the config's task, then eval.csv's steps and returns.
    expected = [{"step": int(r["step"]), "return": float(r["return"])} for r in evals]
    printed = next(line for line in done.stdout.splitlines() if line.startswith("reacher_easy "))
    assert ast.literal_eval(printed.split(" ", 1)[1]) == expected
    assert (tmp_path / "results" / "fig3.csv").exists() and (tmp_path / "paper_figures" / "fig3.png").exists()


def test_the_readme_keeps_its_two_setup_commands():
    assert README.count("bash scripts/setup.sh && ") == 2


def test_every_api_name_resolves_and_import_stays_light():
    code = ("import sys, reproduce, harness; names = [getattr(reproduce, n) for n in reproduce.__all__]; "
            "heavy = [m for m in ('torch', 'dm_control', 'mujoco') if m in sys.modules]; print(heavy)")
    light = subprocess.run([sys.executable, "-c", "import sys, reproduce, harness, harness.envs; "
                            "print([m for m in ('torch', 'dm_control', 'mujoco') if m in sys.modules])"],
                           capture_output=True, text=True, timeout=120)
    assert light.returncode == 0 and light.stdout.strip() == "[]", light.stderr
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=300).returncode == 0
    from harness import train
    from harness.trainer import train as trainer_train
    from reproduce.results.collect import read_run
    from reproduce.registry import run_method

    assert train is trainer_train and reproduce.run_method is run_method and reproduce.read_run is read_run
    with pytest.raises(AttributeError):
        reproduce.no_such_name  # noqa: B018


def test_read_run_names_what_is_missing(tmp_path: Path):
    from reproduce.results.collect import ResultsError, read_run

    with pytest.raises(ResultsError, match="no config.json"):
        read_run(tmp_path)
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(ResultsError, match="not valid JSON"):
        read_run(tmp_path)


def test_version_flag_prints_the_package_version(capsys):
    assert cli_main(["--version"]) == 0
    out = capsys.readouterr().out.strip()
    assert out == f"reproduce (moser-repro) {PYPROJECT['project']['version']}"
    assert reproduce.__version__ == PYPROJECT["project"]["version"]


def test_licence_citation_and_changelog():
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert PYPROJECT["project"]["license"] == "MIT"
    cff = (ROOT / "CITATION.cff").read_text()  # YAML; read by pattern, as PyYAML is not a dependency
    assert cff.startswith("cff-version: 1.2.0\n")
    assert re.search(r"^version: (\S+)$", cff, re.M).group(1) == PYPROJECT["project"]["version"]
    references = cff.split("\nreferences:\n", 1)[1]
    paper_title = re.search(r'title: "([^"]+)"', references).group(1)
    title = re.search(r'\*\*MOSER\*\* \("([^"]+)", IJCAI 2024\)', README.replace("\n", " ")).group(1)
    assert paper_title == f"MOSER: {title}" and "year: 2024" in references and "type: conference-paper" in references
    assert "## Unreleased" in (ROOT / "CHANGELOG.md").read_text()
    assert set(PYPROJECT["project"]["optional-dependencies"]) >= {"plots", "slurm", "tensorboard", "dev"}

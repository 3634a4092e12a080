"""The dry run's projection at paper scale: the published GPU reference, a variant that resolves
to the default's config on this machine, `reproduce paper`, and figures drawn per profile."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from harness import machine
from reproduce import cli
from reproduce.experiments import plan


def test_published_gpu_hours_are_spread_over_the_papers_env_steps(tmp_path, capsys):
    from reproduce.sweep.projection import paper_env_steps

    # By hand, at `paper` with 4 seeds, 1M env steps a DMC or Jaco run: Fig. 3 6 methods x 4 tasks x 4
    # seeds = 96M; Fig. 4 the same on Jaco = 96M; Fig. 5a 4 ablations x 4 tasks x 4 = 64M (the default
    # is Fig. 3's); Fig. 5b 5 k x 4 tasks x 4 = 80 runs less each task's own k (Fig. 3's run) = 64M;
    # Fig. 7 4 runs of 500k on Quadruped x 4 seeds = 8M. 328M in all.
    assert paper_env_steps() == 328_000_000
    assert cli.main(["fig3", "--profile", "paper", "--seeds", "1", "--methods", "moser", "--dry-run",
                     "--bench", str(tmp_path), "--runs", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    moser = next(line for line in out.splitlines() if line.strip().startswith("moser "))
    # 4 runs x 1M env steps x 2,000 h / 328M = 24.39 h, marked as the published reference; no CPU benchmark here
    assert moser.split()[-4:] == ["-", "24.4*", "-", "-"], moser
    assert "2,000 RTX 3090 hours from the MOSER paper, appendix D.3" in out
    assert cli.main(["fig3", "--profile", "smoke", "--methods", "moser", "--dry-run", "--bench", str(tmp_path),
                     "--runs", str(tmp_path / "runs")]) == 0  # runs left by the README's first command count as done
    smoke = next(line for line in capsys.readouterr().out.splitlines() if line.strip().startswith("moser "))
    assert "*" not in smoke  # the paper's hours say nothing about smoke-sized networks


@pytest.mark.parametrize("flags, gpu, here, runs", [
    (frozenset(), False, True, 1),                  # auto is fp32 here: fp32 is the default run
    (frozenset({"avx512_bf16"}), False, True, 2),   # auto is bf16 here: two runs
    (frozenset(), True, True, 2),                   # a GPU decides auto: torch-free planning cannot tell
    (frozenset(), False, False, 2),                 # planned for other machines (SLURM)
])
def test_precision_plans_one_run_where_auto_is_fp32(monkeypatch, capsys, tmp_path, flags, gpu, here, runs):
    monkeypatch.setattr(machine, "cpu_flags", lambda: flags)
    monkeypatch.setattr(machine, "nvidia_gpu_visible", lambda: gpu)
    specs = plan("precision", "smoke", here=here)
    assert len({s.run_dir() for s in specs}) == runs
    if runs == 1 and here:
        assert cli.main(["precision", "--dry-run", "--runs", str(tmp_path / "runs")]) == 0
        out = capsys.readouterr().out
        assert "1 runs (0 done, 1 to do)" in out
        assert "moser walker_walk fp32: the default run, trained once" in out and "auto is fp32 here" in out


def test_no_two_runs_share_a_trained_config_where_auto_is_fp32(monkeypatch):
    """As tests/test_registry.py's paper-wide check, on a machine where auto computes in fp32."""
    from harness.config import trained_dict
    from reproduce.experiments import EXPERIMENTS
    from reproduce.registry import method_config

    monkeypatch.setattr(machine, "cpu_flags", lambda: frozenset())
    monkeypatch.setattr(machine, "nvidia_gpu_visible", lambda: False)
    runs = {r.run_dir(): r for name in EXPERIMENTS for r in plan(name, "smoke")}
    seen: dict[str, str] = {}
    for run_dir, run in runs.items():
        cfg = trained_dict(method_config(run.method, "smoke", [o for o in run.overrides if "from_run" not in o],
                                         task=run.task, seed=run.seed))
        key = json.dumps([run.method, cfg, [o for o in run.overrides if "from_run" in o]], sort_keys=True)
        assert key not in seen, f"{run_dir} and {seen[key]} train the same config"
        seen[key] = run_dir


def test_paper_dry_run_plans_each_run_once(tmp_path, capsys):
    assert cli.main(["paper", "--profile", "paper", "--dry-run", "--bench", str(tmp_path), "--runs", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in out.splitlines()[:20] if line.startswith("  ") and line.split()[1:2] == ["paper"]}
    # new runs per experiment (the hand count of the test above), shared ones counted where first planned
    assert {k: int(v[2]) for k, v in rows.items() if k.startswith(("fig", "table", "total"))} == {
        "fig1": 7, "fig3": 96, "fig4": 96, "fig5a": 64, "fig5b": 64, "fig6": 0, "fig7": 16, "table1": 0, "table2": 0, "total": 336}
    assert rows["total"][3] == "328,000,000" and rows["total"][5] == "2,000*"
    assert "fig1" in out and "not projected" in out and not (tmp_path / "r").exists()
    with pytest.raises(SystemExit) as refused:  # the paper is every task
        cli.main(["paper", "--tasks", "walker_walk", "--dry-run"])
    assert refused.value.code == 2


def test_plot_draws_each_profile_apart(tmp_path, capsys):
    rows = [{"experiment": "fig3", "method": "moser", "label": "MOSER", "variant": "", "task": "walker_walk", "seed": seed,
             "profile": profile, "step": step, "return": 10.0 * step / 1000 + seed}
            for profile in ("smoke", "small") for seed in (0, 1) for step in (0, 1000, 2000)]
    csv = tmp_path / "fig3.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    assert cli.main(["plot", "fig3", "--from", str(csv), "--out", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    assert "profiles small, smoke: each is drawn apart" in out
    assert (tmp_path / "figs" / "small" / "fig3.png").exists() and (tmp_path / "figs" / "smoke" / "fig3.png").exists()
    assert not (tmp_path / "figs" / "fig3.png").exists()  # never one figure pooling both budgets' seeds
    single = tmp_path / "one.csv"
    pd.DataFrame([r for r in rows if r["profile"] == "small"]).to_csv(single, index=False)
    assert cli.main(["plot", "fig3", "--from", str(single), "--out", str(tmp_path / "one")]) == 0
    assert Path(tmp_path / "one" / "fig3.png").exists()


def test_paper_collect_only_writes_each_experiments_results(tmp_path, capsys):
    from harness.trainer import EVAL_COLUMNS

    runs = tmp_path / "runs"
    for spec in [r for r in plan("fig3", "smoke") if r.method == "moser"]:  # four logged runs, nothing else
        d = Path(spec.run_dir(str(runs)))
        d.mkdir(parents=True)
        (d / "eval.csv").write_text(",".join(EVAL_COLUMNS) + "\n" + ",".join(["0", "5"] + ["1"] * (len(EVAL_COLUMNS) - 2)) + "\n")
    argv = ["paper", "--collect-only", "--runs", str(runs), "--results", str(tmp_path / "results"),
            "--figures", str(tmp_path / "figs")]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    tidy = pd.read_csv(tmp_path / "results" / "fig3.csv")
    assert sorted(set(tidy["task"])) == ["cheetah_run", "quadruped_run", "reacher_easy", "walker_walk"]
    assert (tmp_path / "figs" / "fig3.png").exists() and "4 runs collected" in out
    assert not (tmp_path / "results" / "fig1.csv").exists()  # Fig. 1's pipeline would train: not run by collect-only


def test_runs_per_job_divides_gpu_hours_by_the_measured_speedup(tmp_path, capsys):
    argv = ["fig3", "--profile", "paper", "--seeds", "1", "--methods", "moser", "--dry-run", "--bench", str(tmp_path),
            "--runs", str(tmp_path / "runs"),
            "--runs-per-job", "2"]
    assert cli.main(argv) == 0
    # 24.39 GPU hours (the published reference, above) over 2 runs as fast as alone: 12.2, labelled a lower bound
    assert "with --runs-per-job 2: 12.2 GPU hours if 2 runs sharing one GPU each run as fast as alone: a lower bound" \
        in capsys.readouterr().out
    (tmp_path / "runs_per_gpu.json").write_text(json.dumps({"results": [
        {"method": "moser", "preset": "paper", "runs": 1, "speedup": 1.0},
        {"method": "moser", "preset": "paper", "runs": 2, "speedup": 1.6}]}))
    assert cli.main(argv) == 0
    # measured: 2 runs together train 1.6 runs' worth, so 24.39 / 1.6 = 15.2 hours
    assert "with --runs-per-job 2: 15.2 GPU hours: 2 runs on one GPU train 1.60 runs' worth" in capsys.readouterr().out

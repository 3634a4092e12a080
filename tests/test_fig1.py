"""Fig. 1 pipeline: smoke end to end, skip on rerun, refusal of a changed config, plot from CSV."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from reproduce.fig1 import pipeline as fig1
from reproduce.fig1.walker import VIEWPOINTS


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    import torch

    n = torch.get_num_threads()  # fig1.main sets 1 thread (its default); restore it for other modules
    yield
    torch.set_num_threads(n)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_plan_and_profiles():
    runs = fig1.plan("smoke", 2)
    assert len(runs) == 12 and runs[0] == fig1.Fig1Run("smoke", VIEWPOINTS[0].name, 0)
    assert runs[1].run_dir("results").as_posix() == f"results/fig1/smoke/runs/{VIEWPOINTS[0].name}_seed1"
    with pytest.raises(ValueError, match="unknown viewpoint"):
        fig1.plan("smoke", 1, ["nowhere"])
    with pytest.raises(ValueError, match="unknown fig1 profile"):
        fig1.get_profile("huge")
    assert set(fig1.PROFILE_NAMES) == {"smoke", "small", "paper"}
    assert len(VIEWPOINTS) == 6 and len({v.name for v in VIEWPOINTS}) == 6


def test_smoke_end_to_end_then_skip(tmp_path, capsys):
    out, figs = tmp_path / "results", tmp_path / "figs"
    args = ["--profile", "smoke", "--out", str(out), "--figures", str(figs), "--viewpoints", "side_close,behind"]
    assert fig1.main(args) == 0
    rows = _rows(out / "fig1.csv")
    assert [r["viewpoint"] for r in rows] == ["side_close", "behind"]
    for r in rows:
        assert r["profile"] == "smoke" and r["mi_unit"] == "nats" and int(r["n_samples"]) >= 100
        assert np.isfinite(float(r["mi"])) and np.isfinite(float(r["return"]))
    assert (figs / "fig1.png").stat().st_size > 10_000 and (figs / "fig1.pdf").exists()
    run_dir = out / "fig1" / "smoke" / "runs" / "side_close_seed0"
    assert (run_dir / "result.json").exists() and not (run_dir / "rollouts.npz").exists()
    stamp = (run_dir / "result.json").stat().st_mtime_ns
    capsys.readouterr()

    # Second call: every run is skipped, nothing is recomputed, the CSV has no duplicate rows.
    assert fig1.main(args) == 0
    log = capsys.readouterr().out
    assert log.count("done, skipped") == 2 and "DAgger" not in log
    assert (run_dir / "result.json").stat().st_mtime_ns == stamp
    assert len(_rows(out / "fig1.csv")) == 2

    # A run directory holding another config is refused, not silently mixed.
    cfg = json.loads((run_dir / "config.json").read_text())
    cfg["profile"]["test_episodes"] = 99
    (run_dir / "config.json").write_text(json.dumps(cfg))
    assert fig1.main(args) == 2
    assert "another config" in capsys.readouterr().err


def test_dagger_resumes_after_last_round(tmp_path):
    from reproduce.fig1.policy import StudentConfig, Teacher, TeacherConfig, train_student

    teacher = Teacher(TeacherConfig(hidden=16))
    vp = VIEWPOINTS[0]
    cfg = StudentConfig(iterations=1, steps_per_iteration=20, grad_steps_per_iteration=2, batch_size=4,
                        max_episode_steps=50)
    logs: list[str] = []
    train_student(cfg, teacher, vp, tmp_path, seed=0, log=logs.append)
    assert json.loads((tmp_path / "dagger.json").read_text()) == {"rounds_done": 1}
    logs.clear()
    train_student(cfg.__class__(**{**cfg.__dict__, "iterations": 2}), teacher, vp, tmp_path, seed=0,
                  log=logs.append)
    assert any("resuming DAgger after round 1" in s for s in logs)
    assert any("round 2/2" in s for s in logs) and not any("round 1/2" in s for s in logs)
    with np.load(tmp_path / "dagger_data.npz") as z:
        assert z["frames"].shape == (40, 3, 64, 64) and z["labels"].shape == (40, 6)


def test_plot_from_csv_only(tmp_path):
    rows = []
    for i, v in enumerate(VIEWPOINTS):
        for seed in range(2):
            rows.append({"profile": "small", "viewpoint": v.name, "seed": seed, "return": 100 * (6 - i) + seed,
                         "return_std": 5, "mi": 2.0 - 0.3 * i + 0.01 * seed, "mi_std": 0.05})
    path = tmp_path / "fig1.csv"
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    png = fig1.plot(path, tmp_path / "figs", "small")
    assert png.exists() and (tmp_path / "figs" / "fig1.pdf").exists()
    summary = json.loads((tmp_path / "figs" / "fig1_spearman.json").read_text())
    assert summary["seeds"] == 2 and summary["spearman"] == pytest.approx(1.0) and summary["ci95"] == [1.0, 1.0]
    assert fig1._spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    assert fig1._spearman([1, 2, 3], [1, 2, 2]) == pytest.approx(0.75 ** 0.5)  # tied ranks averaged
    with pytest.raises(ValueError, match="no rows of profile"):
        fig1.plot(path, tmp_path / "figs", "paper")


def test_spearman_ci_over_seeds():
    # Six viewpoints whose seeds agree on the order: every resample gives rho = 1.
    mi = [[2.0 - 0.3 * i, 2.01 - 0.3 * i] for i in range(6)]
    ret = [[600 - 100 * i, 610 - 100 * i] for i in range(6)]
    assert fig1.spearman_ci(mi, ret) == (pytest.approx(1.0), pytest.approx(1.0), pytest.approx(1.0))
    # Two viewpoints swap places between the two seeds. Means: MI (1, 2, 3) vs return
    # (10, 25, 25 + e) -> rho = 1; a resample that draws seed 1 for both swapped viewpoints
    # orders returns (10, 30, 20): rho = 0.5, so the CI reaches down to 0.5 but not below.
    mi = [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]
    ret = [[10.0, 10.0], [20.0, 30.0], [30.1, 20.0]]
    rho, low, high = fig1.spearman_ci(mi, ret, reps=500)
    assert rho == pytest.approx(1.0) and low == pytest.approx(0.5) and high == pytest.approx(1.0)
    # One seed: no CI.
    rho, low, high = fig1.spearman_ci([[1.0], [2.0], [3.0]], [[3.0], [2.0], [1.0]])
    assert rho == pytest.approx(-1.0) and math.isnan(low) and math.isnan(high)


def test_cli_rejects_bad_arguments(tmp_path, capsys):
    assert fig1.main(["--viewpoints", "nowhere", "--out", str(tmp_path)]) == 2
    assert "unknown viewpoint" in capsys.readouterr().err
    assert fig1.main(["--stage", "plot", "--out", str(tmp_path)]) == 2  # nothing finished yet
    assert "run the sweep first" in capsys.readouterr().err


def test_sweep_refuses_a_teacher_of_an_older_format_before_starting(tmp_path, capsys):
    from reproduce.commands.experiment import fig1_main

    teacher = fig1.teacher_dir(tmp_path, "smoke")
    teacher.mkdir(parents=True)
    (teacher / "teacher.json").write_text(json.dumps({"format": 1}))
    assert fig1_main(["--profile", "smoke", "--out", str(tmp_path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "format 1" in err and f"delete {teacher}" in err  # not 6 runs failing on load


def test_plot_stage_needs_neither_torch_nor_mujoco_and_keeps_the_csv(tmp_path):
    import subprocess
    import sys

    (tmp_path / "fig1.csv").write_text(
        ",".join(fig1.CSV_FIELDS) + "\n"
        + "\n".join(f"small,{v.name},{v.distance},{v.azimuth},{v.elevation},1,0,{100 * i},10,5,300,{2 - 0.2 * i},"
                    f"0.1,2,nats,proprio,8000,1000,700,8000,100,50,20,30,cpu" for i, v in enumerate(VIEWPOINTS)) + "\n")
    code = ("import sys; from reproduce.fig1 import pipeline as fig1; "
            f"rc = fig1.main(['--stage', 'plot', '--profile', 'small', '--out', r'{tmp_path}', "
            f"'--figures', r'{tmp_path / 'figs'}']); "
            "assert rc == 0, rc; "
            # gymnasium's core may load (harness.envs registers its ids with it), never a simulator
            "bad = [m for m in ('torch', 'mujoco', 'dm_control', 'gymnasium.envs.mujoco') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
    assert (tmp_path / "figs" / "fig1.png").exists()
    # A sweep into a folder whose runs are gone keeps the CSV's rows.
    assert len(fig1.collect(tmp_path)) == 6


def test_student_is_deterministic_given_seed(tmp_path):
    import torch

    from reproduce.fig1.policy import StudentConfig, Teacher, TeacherConfig, train_student

    torch.manual_seed(0)
    teacher = Teacher(TeacherConfig(hidden=16))
    cfg = StudentConfig(iterations=1, steps_per_iteration=10, grad_steps_per_iteration=2, batch_size=4,
                        max_episode_steps=20)
    nets = []
    for k in range(2):
        torch.manual_seed(1000 + k)  # a different global RNG state must not matter
        nets.append(train_student(cfg, teacher, VIEWPOINTS[1], tmp_path / str(k), seed=3, log=lambda s: None))
    for a, b in zip(nets[0].state_dict().values(), nets[1].state_dict().values()):
        assert torch.equal(a, b)

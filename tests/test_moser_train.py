"""MOSER's real entry point on the smoke preset: end to end, kill -9 after a mid-run checkpoint and
resume, restored state, determinism, refused config changes, non-finite losses, bad input."""
from __future__ import annotations

import dataclasses

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from harness.config import from_dict
from moser.config import MoserConfig
from moser.train import build_agent
from harness.trainer import Trainer
from reproduce.commands.train import main as train_main
from runtools import check_kill_and_resume, rows as _rows, run_train

SMOKE = ["--task", "walker_walk", "--preset", "smoke", "--seed", "3"]


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory) -> Path:
    """One uninterrupted smoke run through the real console entry point."""
    run = tmp_path_factory.mktemp("ref") / "run"
    run_train(*SMOKE, "--run-dir", str(run))
    return run


def test_smoke_run_writes_the_run_directory(reference_run: Path):
    for name in ("config.json", "env.json", "train.csv", "eval.csv", "checkpoint.pt", "DONE"):
        assert (reference_run / name).exists(), name
    train, evals = _rows(reference_run / "train.csv"), _rows(reference_run / "eval.csv")
    assert [int(r["step"]) for r in train] == [1000, 2000]
    assert [int(r["step"]) for r in evals] == [0, 1000, 2000]  # final performance = last evaluation
    # The sensory policy acted and was rewarded by the world model in the second episode.
    second = train[1]
    assert np.isfinite(float(second["r_amim"])) and float(second["r_nfp"]) < -11000 and second["sensor_alpha"]
    assert int(second["updates"]) > 0 and float(second["model_loss"]) > 0
    # Evaluation moves the camera: the sensory policy acts in evaluation episodes.
    assert any(abs(float(r["final_camera_d"]) - 3.0) > 1e-3 for r in evals)


def test_env_json_records_the_learning_math_version_across_resumes(reference_run: Path):
    """A run resumed across a learning-math change keeps every version it trained under, oldest
    first; runs from before the field existed count as version 1."""
    import json

    from harness.rundir import LEARNING_MATH_VERSION, learning_math_history

    info = json.loads((reference_run / "env.json").read_text())
    assert info["learning_math"] == LEARNING_MATH_VERSION
    assert info["learning_math_history"] == [LEARNING_MATH_VERSION]
    assert info["first_git_sha"] == info["git_sha"]
    assert learning_math_history({"git_sha": "abc"}) == [1, LEARNING_MATH_VERSION]  # a pre-field run
    assert learning_math_history({"learning_math_history": [1, LEARNING_MATH_VERSION]}) == [1, LEARNING_MATH_VERSION]
    assert learning_math_history(None) == [LEARNING_MATH_VERSION]


def test_kill_after_a_mid_run_checkpoint_resumes_from_it(reference_run: Path, tmp_path: Path):
    # Killed during the second episode, once the checkpoint at env step 1,000 (after the first
    # training episode and its evaluation) is on disk: resuming must restore mid-run state.
    check_kill_and_resume(SMOKE, tmp_path / "run", reference_run, "1,000")


def _same_tensors(a, b) -> bool:
    """Equality of nested optimiser state dicts (tensors compared exactly)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same_tensors(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same_tensors(x, y) for x, y in zip(a, b))
    if isinstance(a, torch.Tensor):
        return torch.equal(a, b)
    return a == b


def test_resume_restores_sensory_replay_optimisers_and_rng(reference_run: Path, tmp_path: Path):
    run = tmp_path / "run"
    shutil.copytree(reference_run, run)
    (run / "DONE").unlink()
    saved = torch.load(run / "checkpoint.pt", weights_only=False)
    cfg = from_dict(json.loads((run / "config.json").read_text()), MoserConfig)
    trainer = Trainer(cfg, run, build_agent, quiet=True)
    try:
        agent = trainer.agent
        assert torch.equal(torch.get_rng_state(), saved["torch_rng"])
        assert trainer.rng.bit_generator.state == saved["numpy_rng"]
        assert vars(trainer.counters) == saved["counters"] and trainer.counters.env_steps == 2000
        replay = saved["agent"]["sensory"]["replay"]
        assert replay["size"] > 0 and agent.sensory.replay.size == replay["size"]
        for key, rows in replay["data"].items():
            assert np.array_equal(agent.sensory.replay.data[key][: len(rows)], rows), key
        restored = {"wm_opt": agent.wm.optimizer, "actor_opt": agent.motor.actor_opt, "critic_opt": agent.motor.critic_opt}
        saved_opts = {"wm_opt": saved["agent"]["wm_opt"], **{k: saved["agent"]["motor"][k] for k in ("actor_opt", "critic_opt")}}
        for name in ("actor_opt", "critic_opt", "alpha_opt"):
            restored[f"sensory_{name}"] = getattr(agent.sensory, name)
            saved_opts[f"sensory_{name}"] = saved["agent"]["sensory"][name]
        for name, opt in restored.items():
            assert saved_opts[name]["state"], f"{name} has no state to restore"  # a fresh optimiser would pass trivially
            assert _same_tensors(opt.state_dict(), saved_opts[name]), name
        assert agent.replay.total == saved["agent"]["replay_rows"]
    finally:
        trainer.close()


def test_replay_capacity_counts_every_episode_reset_row(reference_run: Path):
    from harness.envs import get_task

    # Jaco at 1M env steps: 4000 episodes of 125 agent steps, each with its reset row.
    assert get_task("jaco_reach_top_left").replay_rows(1_000_000) == 4000 * 126
    # The smoke run: 1200 env steps of 500-step walker episodes run two whole episodes.
    assert get_task("walker_walk").replay_rows(1200) == 2 * 501
    rows = torch.load(reference_run / "checkpoint.pt", weights_only=False)["agent"]["replay_rows"]
    assert rows == 2 * 501


def test_changed_config_is_refused(reference_run: Path, capsys):
    code = train_main([*SMOKE, "--run-dir", str(reference_run), "model.deter=64"])
    assert code == 3
    err = capsys.readouterr().err
    assert "different config" in err and "model.deter" in err


def test_a_run_directory_in_use_is_refused(tmp_path: Path, capsys):
    from reproduce.registry import RunSpec
    from reproduce.sweep.jobs import run_state, train_job
    from runtools import lock_held_elsewhere

    run = tmp_path / "busy"
    run.mkdir()
    with lock_held_elsewhere(run):  # as a sweep worker (or another `reproduce train`) holds it
        assert train_main([*SMOKE, "--run-dir", str(run)]) == 3
        assert "another process is training" in capsys.readouterr().err
        assert not (run / "config.json").exists()  # nothing was written
        job = dataclasses.replace(train_job(RunSpec("moser", "walker_walk", 3, "smoke"), str(tmp_path)), run_dir=str(run))
        assert run_state(job).status == "running"  # what `reproduce status` shows for it


def test_bad_input_is_refused(tmp_path: Path, capsys):
    assert train_main(["--task", "walker_fly", "--preset", "smoke", "--run-dir", str(tmp_path / "a")]) == 2
    assert "known tasks" in capsys.readouterr().err
    assert train_main(["--preset", "giant", "--run-dir", str(tmp_path / "b")]) == 2
    assert "paper, small, smoke" in capsys.readouterr().err
    assert train_main(["--preset", "smoke", "--run-dir", str(tmp_path / "c"), "intrinsic.amim_form=entropy"]) == 2
    assert "posterior_entropy" in capsys.readouterr().err


def test_non_finite_loss_stops_and_keeps_the_checkpoint(tmp_path: Path, capsys):
    # An absurd learning rate drives the world model to inf/NaN within a few updates.
    run = tmp_path / "run"
    code = train_main([*SMOKE, "--run-dir", str(run), "model.lr=1e12", "model.grad_clip=1e30", "updates_per_train=20"])
    assert code == 3
    assert "non-finite" in (run / "FAILED").read_text() or "nan" in (run / "FAILED").read_text().lower()
    assert "last good checkpoint" in capsys.readouterr().err
    assert (run / "checkpoint.pt").exists() and not (run / "DONE").exists()


def test_an_option_added_later_resumes_only_at_its_old_value(tmp_path: Path):
    from harness.config import to_dict
    from moser.config import make_config
    from harness.trainer import ConfigMismatchError, check_run_config

    saved = to_dict(make_config("smoke"))
    del saved["camera"]["d_min"]  # a run saved before the distance floor existed
    (tmp_path / "config.json").write_text(json.dumps(saved))
    (tmp_path / "checkpoint.pt").write_bytes(b"")  # it has trained: a resume must keep what it computed
    check_run_config(tmp_path, make_config("smoke"))  # d_min=None computes what that run did
    with pytest.raises(ConfigMismatchError, match="camera.d_min"):
        check_run_config(tmp_path, make_config("smoke", ["camera.d_min=1"]))
    with pytest.raises(ConfigMismatchError, match="model.deter"):
        check_run_config(tmp_path, make_config("smoke", ["model.deter=17"]))


def test_a_resume_at_another_thread_count_says_so(tmp_path: Path, monkeypatch, capsys):
    """env.json records the run's torch threads (after the trainer sets them); a resume at another
    count prints one line, because the results then differ from an uninterrupted run."""
    import json

    import torch

    from harness.trainer import Trainer
    from moser.config import make_config
    from moser.train import build_agent

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr("harness.envs.make_env", stop)  # the trainer's next step after the run directory
    before = torch.get_num_threads()
    try:
        run = tmp_path / "run"
        with pytest.raises(Stop):
            Trainer(make_config("smoke", threads=1), run, build_agent)
        assert json.loads((run / "env.json").read_text())["torch_threads"] == 1
        assert "torch threads" not in capsys.readouterr().out
        with pytest.raises(Stop):
            Trainer(make_config("smoke", threads=2), run, build_agent)
        lines = [line for line in capsys.readouterr().out.splitlines() if "torch threads" in line]
        assert lines == ["[resume] torch threads 1 -> 2: the results will differ from an uninterrupted run "
                         "(they are bit-identical only at a fixed thread count and machine)"]
    finally:
        torch.set_num_threads(before)

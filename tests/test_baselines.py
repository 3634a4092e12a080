"""The baselines as agents of the one trainer: each method's real entry point on its smoke preset,
kill -9 and resume, multi-view shapes, fixed cameras, and bad names and poses refused."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from harness.config import ConfigError
from reproduce.registry import METHODS, method_config
from reproduce.commands.train import main as train_main
from runtools import check_kill_and_resume, rows, run_train
from harness.agent import AgentContext

ROOT = Path(__file__).resolve().parents[1]
POSE = (2.5, 80.0, -30.0)  # a legal walker pose that is not the start pose
DREAMER = ["--method", "dreamerv2", "--task", "walker_walk", "--preset", "smoke", "--seed", "1",
           f"camera.pose={','.join(map(str, POSE))}"]


@pytest.fixture(scope="module")
def dreamer_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("dreamer") / "run"
    run_train(*DREAMER, "--run-dir", str(run))
    return run


def test_dreamerv2_trains_on_the_fixed_pose_it_was_given(dreamer_run: Path):
    cfg = json.loads((dreamer_run / "config.json").read_text())
    assert cfg["camera"]["pose"] == list(POSE) and "sensory" not in cfg and cfg["model"]["condition"] == "none"
    evals = rows(dreamer_run / "eval.csv")
    assert [int(r["step"]) for r in evals] == [0, 1000, 2000]
    for r in evals:  # the camera never moves from the given pose
        assert [float(r[f"camera_{a}"]) for a in ("d", "az", "el")] == pytest.approx(POSE)
    train = rows(dreamer_run / "train.csv")
    assert int(train[-1]["updates"]) > 0 and float(train[-1]["model_loss"]) > 0 and "sensor_alpha" not in train[-1]  # no sensory policy, no sensory columns


def test_dreamerv2_resumes_after_kill(dreamer_run: Path, tmp_path: Path):
    check_kill_and_resume(DREAMER, tmp_path / "run", dreamer_run, "1,000")


@pytest.mark.parametrize("method", [m for m in METHODS if m not in ("moser", "dreamerv2", "drq")])
def test_each_method_smoke_entry_point(method: str, tmp_path: Path):
    run = tmp_path / "run"
    out = run_train("--method", method, "--task", "walker_walk", "--preset", "smoke", "--run-dir", str(run)).stdout
    for name in ("config.json", "env.json", "train.csv", "eval.csv", "checkpoint.pt", "DONE"):
        assert (run / name).exists(), name
    evals = rows(run / "eval.csv")
    assert [int(r["step"]) for r in evals] == [0, 1000, 2000] and all(np.isfinite(float(r["return"])) for r in evals)
    assert int(rows(run / "train.csv")[-1]["updates"]) > 0
    if method.startswith("sugarl"):  # an agent's declared metrics reach train.csv
        last = rows(run / "train.csv")[-1]
        assert float(last["inverse_loss"]) > 0 and float(last["motor_action_var"]) > 0 and "alpha" not in last  # SAC's columns are DrQ's, not DrQ-v2's
    if method in ("drqv2", "sugarl", "sugarl_camera"):  # DDPG: a scheduled std, no temperature
        last = rows(run / "train.csv")[-1]
        assert 0 < float(last["explore_std"]) < 1
        assert 0 <= float(last["actor_saturation"]) <= 1 and 0 < float(last["actor_spread"]) <= 1
        # scripts/diagnose_ddpg.py reads the finished run: its actor on a batch of its replay, JSON out
        numbers = tmp_path / "ddpg.json"
        done = subprocess.run([sys.executable, str(ROOT / "scripts/diagnose_ddpg.py"), str(run), "--method", method, "--batch",
                               "8", "--out", str(numbers)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        (found,) = json.loads(numbers.read_text())
        assert found["method"] == method and found["env_step"] == 2000 and 0 <= found["actor_saturation"] <= 1
        assert len(found["actor_spread"]) == len(found["pre_tanh_mean"]) and set(found["q_at"]) == {"mu", "-1", "0", "+1", "replay"}
    if METHODS[method].env_variant == "fovea":
        chunk = sorted((run / "replay").glob("chunk_*.npz"))[0]
        with np.load(chunk) as data:
            assert data["pixels"].shape[1:] == (3, 48, 48)  # the fovea's PVM stack of 3 grey frames (smoke size)
        assert "| cam fovea 30px on mjcf camera 0 |" in out
    if METHODS[method].env_variant == "active":  # the sensory policy moves the camera in evaluation
        assert any(abs(float(r["final_camera_d"]) - 3.0) > 1e-3 for r in evals)
    if METHODS[method].env_variant == "multiview":
        chunk = sorted((run / "replay").glob("chunk_*.npz"))[0]
        with np.load(chunk) as data:
            assert data["pixels"].shape[1:] == (6, 64, 64)  # two 3-channel views stacked
        assert "| cam mjcf camera 0 + mjcf camera 1 |" in out and "nan" not in out  # fixed views have no pose


def test_multiview_world_model_reads_and_writes_six_channels():
    from baselines.dreamer import build_dreamer

    cfg = method_config("mb_multiview", "smoke")
    agent = build_dreamer(AgentContext(cfg, 6, (6, 64, 64), 20, torch.device("cpu"), np.random.default_rng(0)))
    assert agent.sensory is None
    assert agent.wm.encoder.convs[0].in_channels == 6
    feat = torch.zeros(2, agent.wm.rssm.feat_size)
    assert agent.wm.decode(feat, None).shape == (2, 6, 64, 64)


def test_mb_free_rewards_its_sensory_policy_with_the_env_reward():
    cfg = method_config("mb_free", "smoke")
    assert cfg.intrinsic.source == "env" and cfg.model.condition == "none"
    with pytest.raises(ConfigError, match="needs a sensory policy"):
        method_config("dreamerv2", "smoke", ["model.condition=action"])


def test_bad_method_and_bad_pose_are_refused(tmp_path: Path, capsys):
    assert train_main(["--method", "dreamer", "--preset", "smoke", "--run-dir", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "unknown method 'dreamer'" in err and "moser, dreamerv2" in err
    assert train_main(["--method", "dreamerv2", "--preset", "smoke", "--run-dir", str(tmp_path / "b"),
                       "camera.pose=50,90,-45"]) == 2
    assert "outside the bounds" in capsys.readouterr().err
    assert train_main(["--method", "dreamerv2", "--preset", "turbo", "--run-dir", str(tmp_path / "c")]) == 2
    assert "dreamerv2-sizes" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="not both"):
        method_config("dreamerv2", "smoke", ["camera.mjcf=1", "camera.pose=3,90,-45"])


def test_camera_from_a_finished_moser_run(tmp_path: Path):
    source = tmp_path / "moser_run"
    source.mkdir()
    (source / "eval.csv").write_text("step,return,final_camera_d,final_camera_az,final_camera_el\n"
                                     "0,1.0,3,90,-45\n10000,5.0,1.75,93.5,-52.25\n")
    with pytest.raises(ConfigError, match="not a finished run"):
        method_config("dreamerv2", "smoke", [f"camera.from_run={source}"])
    (source / "DONE").write_text("10000\n")
    cfg = method_config("dreamerv2", "smoke", [f"camera.from_run={source}"])
    assert cfg.camera.pose == (1.75, 93.5, -52.25)  # the final evaluation's camera


def test_train_csv_widens_for_newly_declared_metrics_and_refuses_undeclared_ones(tmp_path: Path):
    """A run resumed after its agent declared more metrics keeps every row under a wider header;
    a metric no column is declared for stops the run with a message naming it."""
    from harness.rundir import CsvLog

    path = tmp_path / "train.csv"
    log = CsvLog(path, ["step", "return"])
    log.write({"step": 1, "return": 2.5})
    log.close()
    log = CsvLog(path, ["step", "return", "inverse_loss"])
    log.write({"step": 2, "return": 3.0, "inverse_loss": 0.25})
    log.close()
    assert path.read_text().splitlines() == ["step,return,inverse_loss", "1,2.5,", "2,3,0.25"]

    from harness.trainer import Trainer

    class Loud:  # the trainer's row assembly, with an agent reporting an undeclared metric
        updates, metrics = 0, ()

    trainer = Trainer.__new__(Trainer)
    trainer.train_columns = ["step"]
    with pytest.raises(RuntimeError, match=r"\['foo'\].*metrics"):
        trainer._check_metrics(Loud(), {"foo": 1.0}, {})


OLD_TRAIN_HEADER = ("step,episode,return,length,camera_d,camera_az,camera_el,sensor_reward,r_amim,r_nfp,r_frm,r_env,"
                    "sensor_out_of_bounds,sensor_alpha,sensor_critic_loss,sensor_actor_loss,sensor_entropy,model_loss,kl,"
                    "obs_loss,reward_loss,prior_entropy,post_entropy,model_grad_norm,actor_loss,critic_loss,imag_return,"
                    "alpha,entropy,sugarl_reward,updates,steps_per_s,wall_s,alpha_loss,batch_reward")
"""train.csv's header as a DrQ run wrote it while the trainer named every method's metrics."""


def test_an_old_runs_wider_train_header_is_kept_on_resume(tmp_path: Path):
    """A run started while train.csv held every method's columns resumes under its own header: its
    rows are left byte for byte, the new row fills the columns the agent still reports."""
    from baselines.drq import DrqAgent
    from harness.rundir import CsvLog
    from harness.trainer import TRAIN_COLUMNS

    path = tmp_path / "train.csv"
    old_row = "1000,1,12.5,500,3,90,-45," + "," * 22 + "0.5,1.2,2.3,1000,55.1,18.2,0.01,0.4"
    path.write_text(OLD_TRAIN_HEADER + "\n" + old_row + "\n")
    columns = TRAIN_COLUMNS + list(DrqAgent.metrics)
    assert "sensor_alpha" not in columns and set(columns) <= set(OLD_TRAIN_HEADER.split(","))
    log = CsvLog(path, columns)
    assert log.columns == OLD_TRAIN_HEADER.split(",")
    log.write({"step": 2000, "return": 20.0, "critic_loss": 0.75})
    log.close()
    lines = path.read_text().splitlines()
    assert lines[:2] == [OLD_TRAIN_HEADER, old_row]
    row = dict(zip(OLD_TRAIN_HEADER.split(","), lines[2].split(",")))
    assert (row["step"], row["return"], row["critic_loss"], row["sensor_alpha"]) == ("2000", "20", "0.75", "")


def test_a_run_that_failed_at_start_can_be_retried_with_the_corrected_command(tmp_path: Path, capsys):
    """`--method drq camera.d_min=1` is refused by the config (a fixed view has no distance floor), so
    nothing is written; a directory a run left before its first checkpoint may be taken over by the
    corrected command instead of being refused as a config change."""
    from reproduce.cli import main as cli_main

    run = tmp_path / "run"
    assert cli_main(["train", "--method", "drq", "--preset", "smoke", "camera.d_min=1", "--run-dir", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("reproduce train:") and "a fixed view has none" in err[0]
    assert not run.exists()  # refused before anything was written
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"task": "walker_walk", "camera": {"d_min": 1.0}}))  # as a start-up failure leaves it
    from harness.trainer import check_run_config

    check_run_config(run, method_config("drq", "smoke"))  # no checkpoint yet: the new config may take the directory over
    (run / "checkpoint.pt").write_bytes(b"")  # once a checkpoint exists, a changed config is refused again
    with pytest.raises(Exception, match="different config"):
        check_run_config(run, method_config("drq", "smoke", ["seed=5"]))

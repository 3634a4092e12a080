"""Tests at the seams: where the learning math is called, not only what it computes.

Each test spies on the callee at its call site (what it received) or builds a fixture that tells
two plausible implementations apart: free nats clamped after the mean; what the trainer's
evaluation feeds both policies; DrQ's K and M views and independent shifts inside the agent;
Fig. 4's IQM, mean and median on skewed scores; the tidy results' seed labels when seeds differ
from run order; and guards that two layers hold, each tested on its own.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from harness.evaluation import camera_pose
from reproduce.registry import method_config

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


# ----------------------------------------------------------------------------- 1. free nats
def _logits_with_kl(kl_values: list[float], classes: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
    """(post, prior) logits, one categorical variable per element, whose KL(post || uniform prior)
    are `kl_values`: mass p on class 0, the rest spread evenly; p found by bisection."""
    K = classes

    def kl_of(p):  # KL(post || uniform) = log K - H(post), written out
        return p * math.log(p * K) + (1 - p) * math.log((1 - p) * K / (K - 1))

    posts = []
    for target in kl_values:
        lo, hi = 1.0 / K, 1.0 - 1e-12
        for _ in range(200):
            p = (lo + hi) / 2
            lo, hi = (p, hi) if kl_of(p) < target else (lo, p)
        posts.append([math.log(p)] + [math.log((1 - p) / (K - 1))] * (K - 1))
    return torch.tensor(posts).unsqueeze(1), torch.zeros(len(kl_values), 1, K)  # (N, 1 variable, K)


def test_free_nats_clamp_the_mean_not_each_element():
    from moser.rssm import balanced_kl

    post, prior = _logits_with_kl([0.2, 1.4])  # mean 0.8 < free 1.0 < clamped-element mean (1.0 + 1.4) / 2
    post.requires_grad_(True)
    value = balanced_kl(post, prior, 0.8, 1.0)
    assert value.item() == pytest.approx(1.0, abs=1e-6)  # DreamerV2's free_avg: max(free, mean KL)
    value.backward()
    assert post.grad.abs().sum() == 0  # below the free nats: no gradient at all
    post2, prior2 = _logits_with_kl([0.6, 2.0])  # mean 1.3 > free: the plain mean
    assert balanced_kl(post2, prior2, 0.8, 1.0).item() == pytest.approx(1.3, abs=1e-6)


def test_world_model_passes_its_free_nats_to_the_kl(monkeypatch):
    """dreamerv2-sizes is the preset with free nats (1.0): its config reaches balanced_kl."""
    import moser.world_model as wm_module
    from moser.world_model import Batch, WorldModel

    cfg = method_config("dreamerv2", "dreamerv2-sizes").model
    assert cfg.free_nats == 1.0
    seen = {}
    real = wm_module.balanced_kl

    def spy(post, prior, balance, free):
        seen.update(balance=balance, free=free)
        return real(post, prior, balance, free)

    monkeypatch.setattr(wm_module, "balanced_kl", spy)
    torch.manual_seed(0)
    small = type(cfg)(**{**cfg.__dict__, "cnn_depth": 4, "embed": 32, "deter": 16, "hidden": 16, "stoch": 4, "classes": 4,
                         "reward_units": 8})
    wm = WorldModel(small, action_dim=2)
    T, B = 3, 2
    batch = Batch(pixels=torch.randint(0, 256, (T, B, 3, 64, 64), dtype=torch.uint8), action=torch.zeros(T, B, 2),
                  reward=torch.zeros(T, B), is_first=torch.tensor([[1.0, 1.0], [0, 0], [0, 0]]), condition=torch.zeros(T, B, 3))
    _, scalars, _ = wm.loss(batch)
    assert seen == {"balance": 0.8, "free": 1.0} and scalars["kl"] >= 1.0 - 1e-6


# ----------------------------------------------------------------------------- 2. evaluation
def test_evaluation_feeds_the_policies_the_normalised_camera_and_takes_the_motor_mode(tmp_path: Path):
    from moser.config import make_config
    from harness.envs.tasks import get_task
    from moser.train import build_agent
    from harness.trainer import Trainer

    cfg = make_config("smoke", task="reacher_easy", eval_episodes=1)
    trainer = Trainer(cfg, tmp_path / "run", build_agent, quiet=True)
    try:
        agent, env = trainer.agent, trainer.eval_env
        cameras, motor_calls, poses = [], [], []
        real_sensory, real_actor, real_step = agent.sensory.act, agent.motor.actor.forward, env.step
        agent.sensory.act = lambda camera, deterministic=False: (cameras.append((np.array(camera), deterministic))
                                                                  or real_sensory(camera, deterministic=deterministic))

        def actor_spy(feat, deterministic=False, mode_samples=100, generator=None):
            motor_calls.append((deterministic, mode_samples))
            return real_actor(feat, deterministic, mode_samples, generator)

        agent.motor.actor.forward = actor_spy

        def step_spy(action):
            out = real_step(action)
            poses.append(camera_pose(out[4]))
            return out

        env.step = step_spy
        trainer._evaluate(0.0)
    finally:
        trainer.close()
    lo, hi = (np.array(b, float) for b in zip(*get_task("reacher_easy").bounds))
    k = get_task("reacher_easy").sensor_every
    assert cameras and all(det for _, det in cameras)  # the sensory policy acts deterministically
    # The camera it sees at agent step t*k is the env's pose then, min-max normalised by hand.
    start = np.array(get_task("reacher_easy").start_pose, float)
    expected = [(start - lo) / (hi - lo)] + [(poses[t - 1] - lo) / (hi - lo) for t in range(k, len(poses), k)]
    assert len(cameras) == len(expected)
    for (seen, _), want in zip(cameras, expected):
        assert np.allclose(seen, want, atol=1e-5) and np.all((0 <= seen) & (seen <= 1))
    assert motor_calls and all(det and n == 100 for det, n in motor_calls)  # the most likely of 100 samples


# ----------------------------------------------------------------------------- 3. DrQ's views
def test_drq_agent_hands_sac_m_views_of_s_and_k_independent_views_of_s_prime(monkeypatch):
    import baselines.drq as drq

    cfg = method_config("drq", "smoke", ["k_target=3", "m_critic=2"])
    agent = drq.DrqAgent(cfg, 6, (3, 64, 64), 64, torch.device("cpu"), np.random.default_rng(0))
    frame = np.random.default_rng(1).integers(0, 256, (3, 64, 64), dtype=np.uint8)  # every frame the same: s == s'
    obs = {"pixels": frame, "camera": np.zeros(3, np.float32)}
    agent.begin_episode(obs, training=True)
    for _ in range(20):
        agent.observe(obs, np.zeros(6, np.float32), 0.0, {}, training=True)
    shifts, seen = [], {}
    real_shift = drq.random_shift
    monkeypatch.setattr(drq, "random_shift", lambda x, pad, generator=None: shifts.append(real_shift(x, pad)) or shifts[-1])
    monkeypatch.setattr(agent.sac, "update", lambda batch, o, n: seen.update(obs=o, next=n) or {"critic_loss": 0.0})
    torch.manual_seed(5)
    agent.train(1)
    assert len(seen["obs"]) == 2 and len(seen["next"]) == 3 and len(shifts) == 5  # M = 2 views of s, K = 3 of s'
    views = [*seen["obs"], *seen["next"]]
    # the views SAC got are the shifted frames, scaled to [0, 1] after the shift
    assert all(s.dtype == torch.uint8 and torch.equal(v, s.float() / 255.0) for v, s in zip(views, shifts))
    # s and s' are the same pixels, so equal views would mean shared offsets: each view is its own draw.
    for i in range(5):
        for j in range(i + 1, 5):
            assert not torch.equal(views[i], views[j]), (i, j)


# ----------------------------------------------------------------------------- 5. Fig. 4 statistics
def test_fig4_iqm_mean_and_median_on_skewed_scores_with_an_outlier_seed(tmp_path: Path):
    from reproduce.experiments import JACO_TASKS
    from reproduce.figures import aggregates
    from reproduce.figures.common import Options

    finals = {JACO_TASKS[0]: [10, 20, 30, 240], JACO_TASKS[1]: [10, 20, 30, 40],
              JACO_TASKS[2]: [5, 15, 25, 35], JACO_TASKS[3]: [50, 60, 70, 80]}  # seed 3 an outlier on the first
    rows = [{"experiment": "fig4", "method": "moser", "label": "MOSER", "variant": "", "task": task, "seed": seed,
             "profile": "small", "step": step, "return": ret if step else 0.0}
            for task, rets in finals.items() for seed, ret in zip((7, 3, 11, 5), rets) for step in (0, 1000)]
    frame = pd.DataFrame(rows)
    pooled = np.sort(np.concatenate([np.array(v, float) for v in finals.values()])) / 250
    iqm = pooled[4:12].mean()  # the middle half of 16 scores
    mean = pooled.mean()
    median = np.median([np.mean(v) / 250 for v in finals.values()])  # median of the task means
    assert len({round(iqm, 6), round(mean, 6), round(median, 6)}) == 3  # the fixture tells them apart
    aggregates.fig4(frame, tmp_path, Options(reps=50, quiet=True))
    est = pd.read_csv(tmp_path / "fig4.csv").set_index("metric")["point"]
    assert est["IQM"] == pytest.approx(iqm) and est["Mean"] == pytest.approx(mean)
    assert est["Median"] == pytest.approx(median) and est["Optimality Gap"] == pytest.approx(1 - mean)


# ----------------------------------------------------------------------------- 6. tidy labels
def test_collected_seeds_are_the_runs_seeds_not_their_order(tmp_path: Path):
    from reproduce.registry import RunSpec
    from reproduce.results.collect import collect

    runs = [RunSpec("moser", "walker_walk", 5, "smoke"), RunSpec("moser", "walker_walk", 2, "smoke")]
    for run, final in zip(runs, (555.0, 222.0)):
        d = Path(run.run_dir(str(tmp_path / "runs")))
        d.mkdir(parents=True)
        (d / "eval.csv").write_text(f"step,return\n0,1\n1000,{final}\n")
    tidy = pd.read_csv(collect("fig3", runs, root=str(tmp_path / "runs"), out=str(tmp_path / "res")))
    finals = tidy[tidy["step"] == 1000].set_index("seed")["return"]
    assert finals.to_dict() == {5: 555.0, 2: 222.0}


# ----------------------------------------------------------------------------- 7. guards, one layer at a time
def _done_job(tmp_path: Path):
    from reproduce.sweep.jobs import Job

    run = tmp_path / "run"
    run.mkdir()
    (run / "DONE").write_text("1\n")
    return Job(run_dir=str(run), target="test_seams:_must_not_train")


def _must_not_train(**kwargs):
    raise AssertionError("a finished run was trained again")


def test_execute_skips_a_finished_run_on_its_own(tmp_path: Path):
    """The SLURM path calls execute directly, so its DONE check must hold without the pool's."""
    from reproduce.sweep.jobs import execute

    job = _done_job(tmp_path)
    assert execute(job) == 0 and not (Path(job.run_dir) / "FAILED").exists()


def test_local_pool_skips_a_finished_run_without_starting_a_worker(tmp_path: Path, monkeypatch):
    import reproduce.sweep.jobs as sweep

    class NoProcesses:
        def Process(self, *args, **kwargs):  # noqa: N802 - multiprocessing's name
            raise AssertionError("the pool started a worker for a finished run")

    monkeypatch.setattr(sweep.mp, "get_context", lambda kind: NoProcesses())
    job = _done_job(tmp_path)
    report = sweep.run_local([job], workers=1, progress=False)
    assert report.done == [job.run_dir] and not report.failed


def test_fixed_view_dreamers_have_no_view_condition_in_every_layer():
    """The config default and every preset say 'none', each on its own (either alone would hide the other)."""
    from baselines.dreamer import DREAMERV2_PRESETS, MB_FREE_PRESETS
    from moser.config import DreamerConfig

    assert DreamerConfig().model.condition == "none"
    for name, preset in {**DREAMERV2_PRESETS, **{f"mb_free:{k}": v for k, v in MB_FREE_PRESETS.items()}}.items():
        assert preset["model"]["condition"] == "none", name

"""Five seams, each tested through the real call (scripts/mutants.py, "issue 35 seams", plants a
bug at each that the rest of the suite passed):

1. the evaluation return the trainer logs when an evaluation has several episodes;
2. the direction of the SAC temperature for the agents on the default target entropy (-|A|);
3. the sensory phase the joint camera methods act on against the phase they store;
4. the seed each run of a local sweep trains with when several runs are grouped per job;
5. the evaluation motor action as the MOSER agent really calls its actor (no spy in between).

Expected values are computed here by hand from their definitions, not by the code under test.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from reproduce.registry import method_config

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py
PLUGINS = Path(__file__).resolve().parent / "plugins"


# ----------------------------------------------------------------------------- an evaluation, watched
@pytest.fixture(scope="module")
def watched_evaluation(tmp_path_factory):
    """One trainer evaluation of an untrained smoke MOSER on walker_walk with 3 episodes. The env's
    rewards are summed per episode outside the code under test; before each evaluation act the
    agent's latent features and its evaluation generator are copied, and the actions the env got
    are kept."""
    from harness.trainer import Trainer
    from moser.config import make_config
    from moser.train import build_agent

    cfg = make_config("smoke", task="walker_walk", eval_episodes=3)
    trainer = Trainer(cfg, tmp_path_factory.mktemp("eval") / "run", build_agent, quiet=True)
    agent, env = trainer.agent, trainer.eval_env
    returns, acts, sent = [], [], []
    real_reset, real_step, real_act = env.reset, env.step, agent.act

    def reset(*args, **kwargs):
        returns.append(0.0)
        return real_reset(*args, **kwargs)

    def step(action):
        out = real_step(action)
        returns[-1] += float(out[1])
        sent.append(np.array(action, copy=True))
        return out

    def act(obs, sensor_due, mode):  # passes its arguments on unchanged: the agent calls its actor itself
        acts.append((agent.wm.rssm.feat(agent._state).detach().clone(), agent._eval_generator.get_state()))
        return real_act(obs, sensor_due, mode)

    env.reset, env.step, agent.act = reset, step, act
    try:
        trainer._evaluate(0.0)
    finally:
        trainer.close()
    with (trainer.run_dir / "eval.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return SimpleNamespace(cfg=cfg, agent=agent, returns=returns, rows=rows, acts=acts, sent=sent,
                           motor_dim=env.unwrapped.motor_dim)


def test_the_logged_evaluation_return_is_the_mean_of_its_episodes(watched_evaluation):
    w = watched_evaluation
    r = w.returns
    assert len(r) == 3 and len({round(x, 3) for x in r}) == 3  # the fixture tells mean, first and last apart
    mean = sum(r) / 3
    std = math.sqrt(sum((x - mean) ** 2 for x in r) / 3)  # over the episodes themselves (ddof 0)
    (row,) = w.rows
    assert int(row["episodes"]) == 3 and int(row["step"]) == 0
    assert float(row["return"]) == pytest.approx(mean, rel=1e-5)
    assert float(row["return_std"]) == pytest.approx(std, rel=1e-5)
    assert (float(row["return_min"]), float(row["return_max"])) == pytest.approx((min(r), max(r)), rel=1e-5)


def test_the_evaluation_motor_action_is_the_mode_the_agent_really_asks_its_actor_for(watched_evaluation):
    """At evaluation the actor acts with the most likely of 100 samples of its tanh-Gaussian (the
    release's mode), drawn from the agent's evaluation generator. Each act is redone by hand from the
    features and generator state just before it: the 100 samples, their tanh-Gaussian log densities
    (numpy, float64), the best; the env must have got that action."""
    w = watched_evaluation
    motor = w.cfg.motor
    net = w.agent.motor.actor.net
    raw_init = math.log(math.exp(motor.init_std) - 1)  # softplus(raw_init) = init_std
    assert len(w.acts) == len(w.sent) > 1000
    for (feat, state), action in zip(w.acts, w.sent):
        with torch.no_grad():
            out = net(feat).double().numpy()[0]
        d = w.motor_dim
        mean = 5.0 * np.tanh(out[:d] / 5.0)
        std = np.log1p(np.exp(out[d:2 * d] + raw_init)) + motor.min_std
        gen = torch.Generator()
        gen.set_state(state)
        eps = torch.randn(100, 1, d, generator=gen).double().numpy()[:, 0]
        pre = mean + std * eps
        log_sech2 = -2 * (np.abs(pre) + np.log1p(np.exp(-2 * np.abs(pre))) - math.log(2))  # log(1 - tanh^2)
        log_density = (-0.5 * eps ** 2 - np.log(std)).sum(-1) - log_sech2.sum(-1)
        got = np.asarray(action[:d], np.float64)
        match = np.abs(np.tanh(pre) - got).max(-1)
        j = int(match.argmin())
        assert match[j] < 1e-4, "the evaluation action is none of the 100 samples of the evaluation generator"
        assert log_density[j] >= log_density.max() - 1e-6 * max(1.0, abs(log_density.max())), (
            "the evaluation action is not the most likely of the 100 samples")


# ----------------------------------------------------------------------------- SAC temperature
def _filled_drq(method: str):
    """A smoke DrQ-family agent (walker's 6 motor dims) with 20 stored steps of one frame."""
    from baselines.drq import DrqAgent

    cfg = method_config(method, "smoke")
    assert cfg.sac.target_entropy is None  # the default: -|A|
    torch.manual_seed(0)
    agent = DrqAgent(cfg, 6, (3, 64, 64), 64, torch.device("cpu"), np.random.default_rng(0))
    frame = np.random.default_rng(1).integers(0, 256, (3, 64, 64), dtype=np.uint8)
    obs = {"pixels": frame, "camera": np.full(3, 0.5, np.float32)}
    agent.begin_episode(obs, training=True)
    for _ in range(20):
        agent.observe(obs, np.zeros(agent.action_dim, np.float32), 0.5, {}, training=True)
    return agent


@pytest.mark.parametrize("method, action_dim", [("drq", 6), ("mf_joint", 9)])
@pytest.mark.parametrize("wide", [False, True])
def test_sac_temperature_moves_towards_the_default_target_entropy(method, action_dim, wide):
    """alpha_loss = alpha (H - H*) with H* = -|A| by default, so Adam's first step moves log alpha by
    about -lr * sign(H + |A|): down when the policy's entropy is above -|A|, up when below. The DrQ
    init is narrow (H far below -|A|); `wide` sets every log-std to 0, which puts H between -|A|
    and +|A|, where a target of the wrong sign would turn the step around."""
    agent = _filled_drq(method)
    sac = agent.sac
    if wide:
        last = sac.actor.net[-1]
        lo, hi = sac.cfg.log_std_min, sac.cfg.log_std_max
        with torch.no_grad():  # log_std = lo + (hi - lo) (tanh(raw) + 1) / 2 = 0
            last.weight[action_dim:] = 0.0
            last.bias[action_dim:] = math.atanh(2 * (0.0 - lo) / (hi - lo) - 1)
    alpha, lr = sac.cfg.init_alpha, sac.cfg.alpha_lr
    before = sac.log_alpha.item()
    assert before == pytest.approx(math.log(alpha))
    out = agent.train(1)  # the agent's own update: the actor and temperature step on its first
    entropy = out["entropy"]
    assert (-action_dim < entropy < action_dim) if wide else (entropy < -action_dim), entropy
    assert out["alpha_loss"] == pytest.approx(alpha * (entropy + action_dim), rel=1e-4, abs=1e-6)
    step = sac.log_alpha.item() - before
    assert step == pytest.approx(-lr * math.copysign(1.0, entropy + action_dim), rel=1e-2)


# ----------------------------------------------------------------------------- sensory phase
def _joint_agent(method: str):
    cfg = method_config(method, "smoke", ["sensor_every=4"])
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    if method == "sugarl_camera":
        from baselines.sugarl import SugarlAgent

        return SugarlAgent(cfg, 6, (3, 64, 64), 100, torch.device("cpu"), rng)
    from baselines.drq import DrqAgent

    return DrqAgent(cfg, 6, (3, 64, 64), 100, torch.device("cpu"), rng)


@pytest.mark.parametrize("method", ["mf_joint", "sugarl_camera"])
@pytest.mark.parametrize("mode", ["train", "eval"])
def test_joint_methods_act_on_the_sensory_phase_they_store(method, mode):
    """The state a joint camera method's policy acts on at agent step t carries the phase
    [t mod k == 0, (t mod k) / k] (k = 4, by hand), the same the replay stores for that state in row t
    (the episode's first row is its first state)."""
    agent = _joint_agent(method)
    k = agent.sensor_every
    assert k == 4 and agent.cfg.sensor_phase
    seen, real = [], agent.policy_action

    def watch(obs, deterministic):  # what the learner is handed; the agent built it
        seen.append(obs[1][0].numpy().copy())
        return real(obs, deterministic=deterministic)

    agent.policy_action = watch
    frames = np.random.default_rng(2).integers(0, 256, (11, 3, 64, 64), dtype=np.uint8)
    cameras = np.random.default_rng(3).uniform(0, 1, (11, 3)).astype(np.float32)
    agent.begin_episode({"pixels": frames[0], "camera": cameras[0]}, training=True)
    for t in range(10):
        action = agent.act({"pixels": frames[t], "camera": cameras[t]}, sensor_due=(t % k == 0), mode=mode)
        agent.observe({"pixels": frames[t + 1], "camera": cameras[t + 1]}, action, 0.0, {}, training=True)
    assert len(seen) == 10
    for t, state in enumerate(seen):
        phase = [1.0 if t % k == 0 else 0.0, (t % k) / k]
        assert np.allclose(state[:3], cameras[t]) and state[3:].tolist() == pytest.approx(phase), t
        assert agent.replay.condition[t][:2].tolist() == pytest.approx(phase), t


# ----------------------------------------------------------------------------- seeds of a local sweep
def test_runs_grouped_per_job_in_a_local_sweep_each_train_their_own_seed(tmp_path, monkeypatch):
    """`reproduce fig3 --backend local --runs-per-job 3`: three spawned workers at once; the config
    each one's train_run builds (recorded by tests/plugins/seed_probe.py in place of the trainer)
    has the seed of its own run directory, seed<k> -> k."""
    import reproduce.sweep.jobs as jobs
    from reproduce.commands.experiment import run_jobs
    from reproduce.hooks import Request, hooks_of

    monkeypatch.setattr(jobs, "run_method", jobs.run_method)  # restored even if the probe loads here
    monkeypatch.syspath_prepend(str(PLUGINS))  # a spawned worker gets this process's sys.path
    monkeypatch.setenv("REPRODUCE_PLUGINS", "seed_probe")
    req = Request(profile="smoke", seeds=3, tasks=("walker_walk",), methods=("moser",), runs=str(tmp_path / "runs"))
    planned = hooks_of("fig3").jobs("fig3", req)
    assert len(planned) == 3
    started = []
    real_local = jobs.run_local

    def local(jobs_, workers, **kwargs):
        started.append(workers)
        return real_local(jobs_, workers=workers, **kwargs)

    monkeypatch.setattr("reproduce.commands.experiment.run_local", local)
    args = SimpleNamespace(backend="local", workers=1, runs_per_job=3, threads_per_worker=1, no_progress=True)
    report = run_jobs(planned, args, "fig3")
    assert started == [3] and len(report.done) == 3, report.summary()
    seeds = {}
    for job in planned:
        probe = json.loads((Path(job.run_dir) / "probe.json").read_text())
        assert (probe["method"], probe["task"]) == ("moser", "walker_walk")
        seeds[Path(job.run_dir).name] = probe["seed"]
    assert seeds == {"seed0": 0, "seed1": 1, "seed2": 2}

"""DrQ-v2 (baselines/drqv2.py) and the replay's n-step transitions: the n-step return by hand across
episode ends, the update's target at its call site, the std schedule at the trainer's step, the
shift against DrQ-v2's grid_sample, its encoder and init, and the real entry point with kill -9."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from baselines.drq import random_shift
from baselines.drqv2 import DrqV2Agent, linear_std
from harness.replay import SequenceReplay
from reproduce.registry import method_config
from agentcases import critic_loss, filled_agent, pixels, target_value, windows
from runtools import check_kill_and_resume, rows, run_train

DRQV2 = ["--method", "drqv2", "--task", "walker_walk", "--preset", "smoke", "--seed", "3"]


def test_drqv2_smoke_run_and_resume_after_kill(tmp_path: Path):
    reference = tmp_path / "reference"
    run_train(*DRQV2, "--run-dir", str(reference))
    assert [int(r["step"]) for r in rows(reference / "eval.csv")] == [0, 1000, 2000]
    last = rows(reference / "train.csv")[-1]
    assert int(last["updates"]) > 0 and float(last["critic_loss"]) > 0 and "alpha" not in last  # DDPG: no temperature
    # smoke's schedule 1.0 -> 0.1 over 600 agent steps: episode 2's updates run from agent step 500 to 1000
    assert 0.1 < float(last["explore_std"]) < linear_std((1.0, 0.1, 600.0), 500)
    check_kill_and_resume(DRQV2, tmp_path / "run", reference, "1,000")


# ----- the n-step transitions of the replay, by hand -----------------------------------------------
def _episodes_replay(lengths, capacity, action_dim=2):
    """A replay of episodes of `lengths` rows; row t (counting every row ever added) shows t in its
    pixels, has action t and reward t / 10 (0 at an episode start, as agents store it)."""
    replay = SequenceReplay(capacity, (1, 2, 2), action_dim, verbose=False)
    t = 0
    for n in lengths:
        for j in range(n):
            replay.add(np.full((1, 2, 2), t, np.uint8), np.full(action_dim, t, np.float32), 0.0 if j == 0 else t / 10,
                       j == 0, np.zeros(3), np.zeros(3))
            t += 1
    episode_of = np.repeat(np.arange(len(lengths)), lengths)
    start_of = np.repeat(np.cumsum([0, *lengths[:-1]]), lengths)
    return replay, episode_of, start_of


@pytest.mark.parametrize("history, nstep, capacity", [(1, 3, 64), (2, 3, 64), (3, 1, 64), (2, 2, 13)])
def test_nstep_return_by_hand_across_episode_ends(history, nstep, capacity):
    gamma = 0.5
    lengths = [6, 4, 7, 5]
    replay, episode_of, start_of = _episodes_replay(lengths, capacity)
    oldest = sum(lengths) - replay.size
    got = replay.sample_transitions(600, history, np.random.default_rng(0), nstep, gamma)
    seen_valid, seen_crossing = 0, 0
    for b in range(600):
        end = int(got.frames[-1, b, 0, 0, 0])  # the window's newest row is never replaced
        t = end - nstep  # the row of o_t, the newest frame of s_t
        assert t - history + 1 >= oldest  # never a row the ring overwrote
        crossing = episode_of[t + nstep] != episode_of[t]
        if crossing:  # a_t .. s_{t+n} reach into the next episode: no transition
            assert got.weight[b] == 0
            seen_crossing += 1
            continue
        seen_valid += 1
        assert got.weight[b] == 1
        assert got.reward[b] == pytest.approx(sum(gamma**i * (t + 1 + i) / 10 for i in range(nstep)))
        assert got.discount[b] == pytest.approx(gamma**nstep)
        assert np.all(got.action[b] == t + 1)
        for k in (0, nstep):  # s_t and s_{t+n}: history frames, the episode's first frame before its start
            want = [max(start_of[t + k], t + k - history + 1 + j) for j in range(history)]
            assert [int(v) for v in got.stack(k)[b, :, 0, 0]] == want
            assert got.row(k)[b] == (t + k) % capacity
    assert seen_valid > 100 and seen_crossing > 10


# ----- the agent's update at its call site ----------------------------------------------------------
def test_drqv2_update_trains_the_critic_on_the_nstep_target():
    """critic_loss of one update = mean over valid rows of (Q_i(s_t, a_t) - y)^2, y = sum_i gamma^i
    r_{t+i} + gamma^n min Q'(s_{t+n}, mu(s_{t+n})): from the replay's arrays and the networks."""
    agent = filled_agent("drqv2", ["nstep=3", "batch=32"])
    assert agent.nstep == 3
    idx, valid = windows(agent, 3)
    reward = torch.as_tensor(sum(0.5**i * agent.replay.reward[idx[1 + i]] for i in range(3)))
    with torch.no_grad():
        rep, next_rep = agent.encoder(pixels(agent, idx[0])), agent.encoder(pixels(agent, idx[3]))
        target = reward + 0.5**3 * target_value(agent, next_rep)
        expected = critic_loss(agent, rep, torch.as_tensor(agent.replay.action[idx[1]]), target, valid)
    assert 0 < valid.sum() < len(valid)  # some windows cross the episode end
    assert agent.train(1)["critic_loss"] == pytest.approx(expected.item(), rel=1e-5)


def test_drqv2_actor_learns_on_detached_conv_maps_and_moves_only_its_own_weights():
    agent = filled_agent("drqv2", ["batch=16"])
    seen = []
    real = agent.actor.forward
    agent.actor.forward = lambda rep, state=None: seen.append(rep.requires_grad) or real(rep, state)
    before = {k: [p.detach().clone() for p in getattr(agent, k).parameters()] for k in ("encoder", "actor", "critic")}
    real_step = agent.actor_opt.step
    moved_by_actor = {}

    def actor_step():  # the actor's optimiser holds the actor's trunk and head, nothing else
        names = {id(p) for p in agent.actor.parameters()}
        assert {id(p) for g in agent.actor_opt.param_groups for p in g["params"]} == names
        moved_by_actor["trunk"] = agent.actor.trunk[0].weight.grad.abs().sum().item()
        real_step()

    agent.actor_opt.step = actor_step
    agent.train(1)
    assert seen == [False, False]  # the target's a' and the actor loss's a: the conv maps come detached
    assert moved_by_actor["trunk"] > 0  # the actor's own trunk learns from the actor loss
    for k in ("encoder", "actor", "critic"):
        assert all(not torch.equal(a, b) for a, b in zip(before[k], getattr(agent, k).parameters())), k


def test_drqv2_std_schedule_reaches_the_actor_at_the_trainers_agent_step(tmp_path, monkeypatch):
    import baselines.drqv2 as drqv2
    from harness.trainer import Trainer

    cfg = method_config("drqv2", "smoke", ["total_env_steps=1000", "std_schedule=1,0.2,300"])
    trainer = Trainer(cfg, tmp_path / "run", drqv2.build_drqv2, env_variant="fixed", quiet=True)
    calls = []
    real = drqv2.truncated_normal_sample
    monkeypatch.setattr(drqv2, "truncated_normal_sample",
                        lambda mu, std, clip, **kw: calls.append((std, trainer.counters.agent_steps, clip)) or real(mu, std, clip))
    trainer.run()
    acting = [(s, n) for s, n, clip in calls if clip is None]
    learning = [(s, n) for s, n, clip in calls if clip is not None]
    assert len(acting) == 500 - 200  # one sample per training step after the 200 seed steps, none in evaluation
    assert len(learning) == 2 * 31  # per update: the target's a' and the actor's a (every 10 agent steps, 200..500)
    for std, step in acting + learning:  # the std of the step the trainer is at, by DrQ-v2's linear(1, 0.2, 300)
        assert std == pytest.approx(1.0 - 0.8 * min(step / 300, 1.0))
    assert {n for _, n in learning} == set(range(200, 501, 10))
    assert min(s for s, _ in acting) == pytest.approx(0.2) and max(s for s, _ in acting) > 0.4


# ----- the parts --------------------------------------------------------------------------------------
def test_random_shift_equals_drqv2_bilinear_grid_sample_of_integer_shifts():
    """DrQ-v2's RandomShiftsAug samples a replicate-padded frame with F.grid_sample at pixel centres
    moved by whole pixels; the index crop of random_shift gives the same frames for the same shifts."""
    pad, n, h = 4, 12, 20
    x = torch.rand(n, 9, h, h)
    gen = torch.Generator().manual_seed(3)
    ours = random_shift(x, pad, generator=gen)
    gen = torch.Generator().manual_seed(3)
    oy = torch.randint(0, 2 * pad + 1, (n,), generator=gen)
    ox = torch.randint(0, 2 * pad + 1, (n,), generator=gen)
    size = h + 2 * pad  # DrQ-v2's grid: pixel centres of the padded frame, then a shift of whole pixels
    centres = torch.linspace(-1 + 1 / size, 1 - 1 / size, size)[:h]
    grid = torch.stack([centres[None, :].expand(h, h), centres[:, None].expand(h, h)], -1)
    shift = torch.stack([ox, oy], -1).float()[:, None, None, :] * 2 / size
    theirs = F.grid_sample(F.pad(x, (pad,) * 4, mode="replicate"), grid[None] + shift, padding_mode="zeros",
                           align_corners=False)
    assert torch.allclose(ours, theirs, atol=1e-5)
    assert len(set(zip(oy.tolist(), ox.tolist()))) > 1


def test_shifting_uint8_then_scaling_is_the_shift_of_the_scaled_frames():
    """The agents shift the uint8 frames and scale after (baselines/drq.py to_unit): for the same
    draws, the frames the update sees are exactly those of shifting pixels / 255."""
    from baselines.drq import to_unit

    frames = torch.randint(0, 256, (16, 9, 20, 20), dtype=torch.uint8)
    ours = to_unit(random_shift(frames, 4, generator=torch.Generator().manual_seed(7)))
    theirs = random_shift(frames.float() / 255.0, 4, generator=torch.Generator().manual_seed(7))
    assert ours.dtype == torch.float32 and torch.equal(ours, theirs)


def test_drqv2_batch_is_the_shifted_frames_scaled(monkeypatch):
    """At the call site: to_device hands the update uint8 shifts of the sampled stacks, in [0, 1]."""
    import baselines.drqv2 as v2

    frames = {"obs": np.random.default_rng(0).integers(0, 256, (8, 9, 20, 20), dtype=np.uint8),
              "next_obs": np.random.default_rng(1).integers(0, 256, (8, 9, 20, 20), dtype=np.uint8),
              "reward": np.ones(8, np.float32)}
    agent = object.__new__(v2.DrqV2Agent)
    agent._torch, agent.device = torch, torch.device("cpu")
    agent.cfg = type("C", (), {"image_pad": 4})()
    torch.manual_seed(3)
    out = agent.to_device(frames)
    torch.manual_seed(3)
    for key in ("obs", "next_obs"):  # same global draws, same order
        expected = random_shift(torch.as_tensor(frames[key]).float() / 255.0, 4)
        assert torch.equal(out[key], expected), key
    assert torch.equal(out["reward"], torch.ones(8))


def test_drqv2_encoder_and_init_as_the_original():
    cfg = method_config("drqv2", "paper")
    agent = DrqV2Agent(cfg, 6, (3, 84, 84), 10, torch.device("cpu"), np.random.default_rng(0))
    convs = [m for m in agent.encoder.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size, c.stride) for c in convs] == \
        [(9, 32, (3, 3), (2, 2))] + [(32, 32, (3, 3), (1, 1))] * 3
    assert agent.encoder.repr_dim == 32 * 35 * 35  # 84 -> 41 -> 39 -> 37 -> 35
    x = torch.full((1, 9, 84, 84), 0.5)  # pixels / 255 - 0.5 = 0: every conv sees its bias only (0)
    assert torch.count_nonzero(agent.encoder(x)) == 0
    gain = 2.0  # orthogonal with ReLU gain sqrt(2): W W^T = 2 I on the flattened rows
    for c in convs:
        w = c.weight.detach().flatten(1)
        assert torch.allclose(w @ w.T, gain * torch.eye(w.shape[0]), atol=1e-4) and torch.all(c.bias == 0)
    linears = [m for net in (agent.actor, agent.critic) for m in net.modules() if isinstance(m, torch.nn.Linear)]
    for m in linears:
        w = m.weight.detach()
        gram = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w
        assert torch.allclose(gram, torch.eye(gram.shape[0]), atol=1e-4) and torch.all(m.bias == 0)
    assert agent.actor.trunk[0].in_features == agent.critic.trunk[0].in_features == 32 * 35 * 35
    assert agent.actor.trunk[0].out_features == 50 and agent.actor.heads[0][0].out_features == 1024
    assert all(torch.equal(a, b) for a, b in zip(agent.critic.parameters(), agent.critic_target.parameters()))
    assert [g["lr"] for o in (agent.encoder_opt, agent.actor_opt, agent.critic_opt) for g in o.param_groups] == [1e-4] * 3
    # DrQ-v2's walker_walk settings (cfgs/task/walker_walk.yaml, easy.yaml); a medium task's otherwise
    assert (agent.nstep, agent.batch, agent.schedule) == (1, 512, (1.0, 0.1, 100_000.0))
    assert method_config("drqv2", "paper", task="cheetah_run").resolved() == (3, 256, (1.0, 0.1, 500_000.0))
    assert cfg.seed_env_steps == 4000 and cfg.train_every == 2 and cfg.precision == "fp32"


def test_linear_std_by_hand():
    assert [linear_std((1.0, 0.1, 50_000), s) for s in (0, 25_000, 50_000, 90_000)] == pytest.approx([1.0, 0.55, 0.1, 0.1])


def test_truncated_normal_sample_clips_the_noise_and_clamps_straight_through():
    from baselines.drqv2 import truncated_normal_sample

    torch.manual_seed(0)
    mu = torch.tensor([0.0, 0.95, -0.95] * 2000, requires_grad=True)
    a = truncated_normal_sample(mu, 1.0, 0.3)
    noise = (a - mu).detach()
    assert noise.abs().max() <= 0.3 + 1e-6 and (noise.abs() > 0.29).float().mean() > 0.5  # N(0, 1) clipped at 0.3
    assert a.max() <= 1 - 1e-6 and a.min() >= -1 + 1e-6
    a.sum().backward()
    assert torch.all(mu.grad == 1)  # the clamp passes the gradient straight through
    free = truncated_normal_sample(torch.zeros(20000), 0.5, None)
    assert 0.45 < free.std() < 0.55  # acting: unclipped noise (then clamped to the action box)


def test_target_critic_follows_the_critic_by_tau_every_update():
    agent = filled_agent("drqv2", ["batch=16", "tau=0.25"])
    target_before = [p.detach().clone() for p in agent.critic_target.parameters()]
    agent.train(1)
    for t0, p, t1 in zip(target_before, agent.critic.parameters(), agent.critic_target.parameters()):
        assert torch.allclose(t1, 0.75 * t0 + 0.25 * p.detach(), atol=1e-6)
    assert not all(torch.equal(a, b) for a, b in zip(target_before, agent.critic_target.parameters()))


def test_actor_saturation_is_the_share_of_mean_outputs_beyond_0_99():
    """The actor's heads set to constant pre-tanh outputs: the metric one update reports is the share
    of action dims with |tanh(b)| > 0.99 (|b| > atanh(0.99) = 2.647), counted by hand; on the motor and
    sensory heads of SUGARL too."""
    for method, bias in (("drqv2", [3.0, -2.5]), ("sugarl", [-9.0, 0.3, 2.7, -2.7])):
        agent = filled_agent(method, ["batch=16", "std_schedule=1,1,1"])  # noisy actions: the metric reads the mean
        with torch.no_grad():
            offset = 0
            for head in agent.actor.heads:
                last = head[-1]
                last.weight.zero_()
                last.bias.copy_(torch.tensor(bias[offset:offset + last.out_features]))
                offset += last.out_features
        assert offset == len(bias)
        expected = sum(abs(np.tanh(b)) > 0.99 for b in bias) / len(bias)  # drqv2 1/2, sugarl 3/4
        assert agent.train(1)["actor_saturation"] == pytest.approx(expected), method


def test_actor_spread_is_the_std_of_the_mean_over_the_batchs_states():
    """actor_spread = mean over action dims of the population std, over the batch's states s_t that
    start a transition, of the actor's mean: its windows drawn by hand (agentcases.windows), the actor run on their frames before
    the update moves it, the std taken in numpy."""
    agent = filled_agent("drqv2", ["batch=32", "std_schedule=1,1,1"])
    idx, valid = windows(agent, agent.nstep)
    with torch.no_grad():
        mu = agent.actor(agent.encoder(pixels(agent, idx[0]))).numpy()
    assert 0 < valid.sum() < len(valid)  # rows that are no transition are left out
    expected = np.std(mu[valid.numpy() > 0], axis=0).mean()
    assert expected > 1e-3  # the untrained actor's mean does vary over states
    assert agent.train(1)["actor_spread"] == pytest.approx(float(expected), rel=1e-4)

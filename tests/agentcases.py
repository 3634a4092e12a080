"""Hand-made cases the DrQ-v2 and SUGARL tests share: an agent whose replay holds known episodes,
the windows its next update draws, and the target and critic loss computed from its networks."""
from __future__ import annotations

import numpy as np
import torch

from baselines.drqv2 import DrqV2Agent
from reproduce.registry import method_config


def filled_agent(method: str, overrides=(), episodes=(9, 7), shape=(3, 16, 16), motor_dim=2, seed=0):
    """An agent of `method` (smoke preset, frame stack 1, no shift, std 0) whose replay holds
    episodes of known frames, actions and rewards."""
    cfg = method_config(method, "smoke", ["frame_stack=1", "image_pad=0", "std_schedule=0,0,1", "gamma=0.5", *overrides])
    torch.manual_seed(seed)
    if method == "drqv2":
        agent = DrqV2Agent(cfg, motor_dim, shape, 64, torch.device("cpu"), np.random.default_rng(seed))
    else:
        from baselines.sugarl import SugarlAgent

        agent = SugarlAgent(cfg, motor_dim, shape, 64, torch.device("cpu"), np.random.default_rng(seed))
    gen = np.random.default_rng(100 + seed)
    for n in episodes:
        frame = gen.integers(0, 256, shape, dtype=np.uint8)
        obs = {"pixels": frame, "camera": np.zeros(3, np.float32)}
        agent.begin_episode(obs, training=True)
        for _ in range(n - 1):
            obs = {"pixels": gen.integers(0, 256, shape, dtype=np.uint8), "camera": np.zeros(3, np.float32)}
            agent.observe(obs, gen.uniform(-1, 1, agent.action_dim).astype(np.float32), float(gen.uniform(0, 1)), {}, True)
    return agent


def windows(agent, nstep):
    """The windows the agent's next update draws (a copy of its generator), by hand: per row b the
    replay rows of s_t .. s_{t+n}, valid when no episode starts after s_t."""
    rng = np.random.default_rng()
    rng.bit_generator.state = agent.rng.bit_generator.state
    idx = agent.replay.sample_indices(agent.batch, 1 + nstep, rng)
    valid = np.all(agent.replay.is_first[idx[1:]] == 0, axis=0).astype(np.float32)
    return idx, torch.as_tensor(valid)


def pixels(agent, rows):
    """The replay's frames at `rows` as the update sees them (in [0, 1], frame stack 1, no shift)."""
    return torch.as_tensor(agent.replay.pixels[rows]).float() / 255.0


def target_value(agent, next_rep):
    """min over the twins of the target critic at the actor's mean (std 0: no noise), summed over parts."""
    a = agent.actor(next_rep).clamp(-1 + 1e-6, 1 - 1e-6)
    q1, q2 = agent.critic_target(next_rep, None, a)
    return torch.min(q1, q2).sum(-1)


def critic_loss(agent, rep, action, target, weight):
    """Both twins' squared errors of their summed parts against `target`, averaged over the rows of weight 1."""
    q1, q2 = agent.critic(rep, None, action)
    w = weight / weight.sum()
    return (w * (q1.sum(-1) - target) ** 2).sum() + (w * (q2.sum(-1) - target) ** 2).sum()

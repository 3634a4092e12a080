"""The agent contract: what the one trainer (harness/trainer.py) drives, as code.

Every method of the comparisons (MOSER, DreamerV2, MB-free, the DrQ family, SUGARL) is an
object with these members; baselines add agents, not loops. A method registers a builder,
`build(ctx: AgentContext) -> Agent`, and the trainer checks what it built before training
(`check_agent`), so a missing member is one line naming it, not an AttributeError an hour in.

Per episode the trainer calls begin_episode, then act / observe once per agent step, then
end_episode; train(n) between steps once the seed steps are done; begin_evaluation before each
evaluation episode; checkpoint / restore at episode boundaries (docs/extending.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class AgentContext:
    """Everything a builder needs, decided by the trainer from the config and the env."""

    cfg: Any
    """The run's validated config (a harness.config.RunConfig subclass: the method's own)."""
    motor_dim: int
    """Size of the env's motor action."""
    pixel_shape: tuple[int, ...]
    """(C, H, W) of the frames the agent sees (6 channels for two stacked views)."""
    capacity: int
    """Replay rows the run can fill: min(cfg.replay_capacity, rows the budget adds)."""
    device: Any
    """torch.device the updates run on."""
    rng: np.random.Generator
    """The run's numpy generator; checkpointed by the trainer, so an agent drawing from it resumes exactly."""
    env_variant: str = "active"
    """The camera variant the agent acts in: active, fixed, multiview or fovea."""


def context_for(cfg: Any, env: Any, device: Any, rng: np.random.Generator, env_variant: str = "active") -> AgentContext:
    """The AgentContext of a run of `cfg` acting in `env` (a camera env, or a wrapper of one): its
    replay sized for what the budget adds in whole episodes, capped at cfg.replay_capacity."""
    return AgentContext(cfg, env.unwrapped.motor_dim, tuple(env.observation_space["pixels"].shape),
                        env.unwrapped.task.replay_capacity(cfg), device,
                        rng, env_variant)


@runtime_checkable
class Agent(Protocol):
    """One method's acting, learning and checkpointing, as the trainer drives it."""

    replay: Any
    """A harness.replay.SequenceReplay (or anything with its flush(dir) / load(dir, rows) / total)."""
    updates: int
    """Gradient updates so far (train.csv's `updates`)."""
    metrics: tuple[str, ...]
    """train.csv columns the agent reports beyond the trainer's own; reporting any other is an error."""

    def begin_episode(self, obs: dict, training: bool) -> None:
        """A new episode starts at `obs` (the reset observation)."""

    def begin_evaluation(self, episode_seed: int) -> None:
        """An evaluation episode seeded `episode_seed` follows (draw its noise from its own stream)."""

    def act(self, obs: dict, sensor_due: bool, mode: str) -> np.ndarray:
        """The flat env action for `obs`; mode is 'seed', 'train' or 'eval'; the sensory part
        applies only where `sensor_due`."""

    def observe(self, obs: dict, action: np.ndarray, reward: float, info: dict, training: bool) -> None:
        """The env answered `action` with `obs`, `reward`, `info`; store it when `training`."""

    def end_episode(self, obs: dict, training: bool) -> dict[str, float]:
        """The episode ended at `obs`; returns per-episode scalars for train.csv (declared in `metrics`)."""

    def train(self, updates: int) -> dict[str, float]:
        """Run `updates` gradient updates; returns their mean scalars for train.csv."""

    def checkpoint(self) -> dict:
        """Everything needed to resume exactly, with `replay_rows` (the replay's row count)."""

    def restore(self, state: dict) -> None:
        """Undo checkpoint(): load `state` into this freshly built agent."""


CONTRACT_METHODS = ("begin_episode", "begin_evaluation", "act", "observe", "end_episode", "train", "checkpoint",
                    "restore")
CONTRACT_ATTRIBUTES = ("replay", "updates", "metrics")


class AgentContractError(TypeError):
    """A builder returned something the trainer cannot drive."""


def check_agent(agent: Any, builder: Any = None) -> Any:
    """Return `agent` if it has every member of the Agent contract; else AgentContractError naming
    the missing ones and the builder that made it."""
    missing = [m for m in CONTRACT_METHODS if not callable(getattr(agent, m, None))]
    missing += [a for a in CONTRACT_ATTRIBUTES if not hasattr(agent, a)]
    if missing:
        who = getattr(builder, "__qualname__", None) or type(agent).__name__
        raise AgentContractError(f"{who} built a {type(agent).__name__} that lacks {', '.join(missing)} of the agent "
                                 "contract (harness/agent.py, docs/extending.md)")
    metrics = agent.metrics
    if isinstance(metrics, str) or not all(isinstance(m, str) for m in metrics):
        raise AgentContractError(f"{type(agent).__name__}.metrics must be a tuple of column names; got {metrics!r}")
    return agent

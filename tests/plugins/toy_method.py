"""A method from outside the core: the worked example of docs/extending.md, "A new method".

This file is the whole method: a config, its presets, an agent that honours the contract of
harness/agent.py, and one registry entry. Nothing in harness/, moser/, baselines/ or reproduce/
names it; `REPRODUCE_PLUGINS=toy_method reproduce train --method toy_random` trains it.

The agent acts uniformly at random on the motor action and holds the camera still; it stores
every step in the shared replay (so checkpoints and resume work as for any method) and reports
one metric of its own, the mean |a^m| of the episode. `reproduce toy_summary RUN` is its analysis
(docs/extending.md, "A new analysis"): it reads a run through the run directory and checkpoint
modules only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.agent import AgentContext
from harness.config import ConfigError, RunConfig
from harness.rundir import RunDir, read_csv
from reproduce.cli import register_command
from reproduce.registry import MethodSpec, register_method


@dataclass(frozen=True)
class ToyConfig(RunConfig):
    """A random agent's run."""

    motor_scale: float = 1.0
    """Motor actions are uniform in [-motor_scale, motor_scale]."""

    def check(self) -> None:
        """motor_scale in (0, 1]; then the run-level checks."""
        if not 0 < self.motor_scale <= 1:
            raise ConfigError(f"motor_scale must be in (0, 1], got {self.motor_scale}")
        super().check()


_SMOKE = {"total_env_steps": 1000, "seed_env_steps": 0, "train_every": 10, "updates_per_train": 1,
          "eval_every_env_steps": 500, "eval_episodes": 1, "render_quality": "fast",
          "checkpoint_every_env_steps": 500, "threads": 1}
PRESETS = {"paper": {}, "small": {**_SMOKE, "total_env_steps": 20_000}, "smoke": _SMOKE}


class ToyAgent:
    """Uniform motor actions, a still camera, every step in the replay."""

    metrics = ("toy_action_mean",)

    def __init__(self, ctx: AgentContext):
        from harness.replay import SequenceReplay

        self.cfg, self.rng, self.motor_dim = ctx.cfg, ctx.rng, ctx.motor_dim
        self.sensor_dim = 3 if ctx.env_variant == "active" else 0
        self.replay = SequenceReplay(ctx.capacity, ctx.pixel_shape, ctx.motor_dim, verbose=False)
        self.updates = 0
        self._sizes: list[float] = []

    def begin_episode(self, obs: dict, training: bool) -> None:
        self._sizes = []
        if training:
            self.replay.add(obs["pixels"], np.zeros(self.motor_dim, np.float32), 0.0, True, np.zeros(3, np.float32),
                            np.zeros(3, np.float32))

    def begin_evaluation(self, episode_seed: int) -> None:
        pass

    def act(self, obs: dict, sensor_due: bool, mode: str) -> np.ndarray:
        motor = self.rng.uniform(-self.cfg.motor_scale, self.cfg.motor_scale, self.motor_dim).astype(np.float32)
        self._sizes.append(float(np.abs(motor).mean()))
        return np.concatenate([motor, np.zeros(self.sensor_dim, np.float32)])

    def observe(self, obs: dict, action: np.ndarray, reward: float, info: dict, training: bool) -> None:
        if training:
            self.replay.add(obs["pixels"], action[:self.motor_dim], reward, False, np.zeros(3, np.float32),
                            np.zeros(3, np.float32))

    def end_episode(self, obs: dict, training: bool) -> dict[str, float]:
        return {"toy_action_mean": float(np.mean(self._sizes))} if training and self._sizes else {}

    def train(self, updates: int) -> dict[str, float]:
        self.updates += updates  # nothing to learn: counts what the trainer asked for
        return {}

    def checkpoint(self) -> dict:
        return {"updates": self.updates, "replay_rows": self.replay.total}

    def restore(self, state: dict) -> None:
        self.updates = state["updates"]


def build_toy(ctx: AgentContext) -> ToyAgent:
    """The registry's builder (AgentContext -> Agent)."""
    return ToyAgent(ctx)


register_method(MethodSpec(
    name="toy_random", label="Toy (random)", colour="#17becf", env_variant="active",
    config="toy_method:ToyConfig", presets="toy_method:PRESETS", agent="toy_method:build_toy",
    paper_section="not in the paper (docs/extending.md's example)",
    description="uniform random motor actions, a still camera: the extension how-to's toy agent"))


def toy_summary(argv: list[str]) -> int:
    """`reproduce toy_summary RUN`: the run's status, last evaluation return and checkpointed replay rows."""
    from harness.checkpoint import load_agent_state

    run = RunDir(argv[0])
    agent, counters = load_agent_state(run)  # CheckpointError: one line at the CLI's boundary
    last = read_csv(run / RunDir.EVAL)[-1]
    print(f"{run.state().status} return={float(last['return']):.3f} replay_rows={agent['replay_rows']} "
          f"env_steps={counters['env_steps']}")
    return 0


register_command("toy_summary", "toy_method:toy_summary", "the toy method's run summary (docs/extending.md)")

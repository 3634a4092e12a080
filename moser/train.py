"""MOSER's agent factory and the one-call training entry (`reproduce train` is reproduce/train.py).

Rerunning the same run directory resumes from its last checkpoint.
"""
from __future__ import annotations

from pathlib import Path

from moser.config import MoserConfig, RunConfig


def build_agent(cfg: MoserConfig, motor_dim, pixel_shape, capacity, device, rng):
    """The agent factory the trainer calls for MOSER."""
    from moser.agent import MoserAgent

    return MoserAgent(cfg, motor_dim, pixel_shape, capacity, device, rng)


def train(cfg: RunConfig, run_dir: str | Path, quiet: bool = False, make_agent=build_agent,
          env_variant: str = "active") -> dict:
    """Train (or resume) one run of any method; returns the last evaluation row."""
    from moser.trainer import Trainer

    trainer = Trainer(cfg, run_dir, make_agent, env_variant=env_variant, quiet=quiet)
    return trainer.run()

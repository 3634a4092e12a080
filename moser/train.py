"""MOSER's agent factory: what the trainer (harness/trainer.py) calls to build MOSER's agent.

`reproduce train` is reproduce/train.py; harness.trainer.train trains or resumes one run.
"""
from __future__ import annotations

from moser.config import MoserConfig


def build_agent(cfg: MoserConfig, motor_dim, pixel_shape, capacity, device, rng):
    """The agent factory the trainer calls for MOSER."""
    from moser.agent import MoserAgent

    return MoserAgent(cfg, motor_dim, pixel_shape, capacity, device, rng)

"""MOSER's agent builder: what the trainer (harness/trainer.py) calls to build MOSER's agent.

`reproduce train` is reproduce/commands/train.py; harness.trainer.train trains or resumes one run.
"""
from __future__ import annotations

from harness.agent import AgentContext


def build_agent(ctx: AgentContext):
    """The agent builder the trainer calls for MOSER (the agent contract: harness/agent.py)."""
    from moser.agent import MoserAgent

    return MoserAgent(ctx.cfg, ctx.motor_dim, ctx.pixel_shape, ctx.capacity, ctx.device, ctx.rng)

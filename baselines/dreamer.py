"""The Dreamer family of baselines (§5.1, appendix D.2; Fig. 7): DreamerV2 on a fixed camera,
MB-multiview (two fixed views stacked as 6 channels) and MB-free (a separate sensory SAC on the
environment reward).

Every one is MOSER's own agent (moser/agent.py) with parts switched off: the world model
without its view condition, the same RSSM, encoder/decoder, replay, motor actor-critic, sensory
SAC and trainer. Only presets live here. Importing this module imports no torch.
"""
from __future__ import annotations

import copy
from typing import Any

from moser.config import PRESETS as MOSER_PRESETS


def _without_view(preset: dict[str, Any], drop_sensory: bool) -> dict[str, Any]:
    """A MOSER preset with the decoder's view condition off (and, for fixed views, no sensory SAC)."""
    out = copy.deepcopy(preset)
    if drop_sensory:
        out.pop("sensory", None)
    out["model"] = {**out.get("model", {}), "condition": "none"}
    return out


# `paper` is appendix Table 3 (what MOSER calls DreamerV2); `dreamerv2-sizes` takes danijar/dreamerv2's
# dmc_vision sizes, schedule, free nats and exploration (expl_noise 0), not its whole method: this
# Dreamer's convolutions use ReLU (official: ELU), its critic has no slow target (official: every
# 100 updates) and its actor is tanh-normal (docs/baselines.md lists every difference).
DREAMERV2_PRESETS: dict[str, dict[str, Any]] = {
    name: _without_view(preset, drop_sensory=True) for name, preset in MOSER_PRESETS.items()
}
DREAMERV2_PRESETS["dreamerv2-sizes"] = {
    "batch": 16, "seq_len": 50,
    "train_every": 5, "updates_per_train": 1,  # one 16 x 50 update every 5 agent steps (replay ratio ~160)
    "seed_env_steps": 2000,  # prefill 1000 agent steps
    "model": {"condition": "none", "cnn_depth": 48, "embed": 1536, "stoch": 32, "classes": 32,
              "free_nats": 1.0, "lr": 3e-4},
    "motor": {"critic_layers": 4, "min_std": 0.1, "explore_noise": 0.0},
}

# MB-free keeps MOSER's sensory SAC but rewards it with the environment reward of its block.
# Its sensory episode ends on a camera reset, as the release's does: the env reward is >= 0, so the
# terminal is a loss the policy learns to avoid (MOSER keeps it off: its r^s is negative, where a
# terminal would become a reward to seek; moser/config.py SensoryConfig.terminal_on_reset).
MB_FREE_PRESETS: dict[str, dict[str, Any]] = {
    name: {**_without_view(preset, drop_sensory=False), "intrinsic": {"source": "env"},
           "sensory": {**preset.get("sensory", {}), "terminal_on_reset": True}}
    for name, preset in MOSER_PRESETS.items()
}


def build_dreamer(ctx):
    """DreamerV2 / MB-multiview: MOSER's agent with no sensory policy (the camera never moves)."""
    from moser.agent import MoserAgent

    return MoserAgent(ctx.cfg, ctx.motor_dim, ctx.pixel_shape, ctx.capacity, ctx.device, ctx.rng, active_camera=False)


def build_mb_free(ctx):
    """MB-free: MOSER's agent whose sensory SAC is trained on the env reward (intrinsic.source=env)."""
    from moser.agent import MoserAgent

    cfg = ctx.cfg
    if cfg.intrinsic.source != "env" or cfg.model.condition != "none":
        raise ValueError("mb_free needs intrinsic.source=env and model.condition=none (its presets set both)")
    return MoserAgent(cfg, ctx.motor_dim, ctx.pixel_shape, ctx.capacity, ctx.device, ctx.rng)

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


# `paper` is appendix Table 3 (what MOSER calls DreamerV2); `dreamerv2-official` follows
# danijar/dreamerv2's dmc_vision config as far as this Dreamer has the same parts
# (docs/baselines.md lists what differs).
DREAMERV2_PRESETS: dict[str, dict[str, Any]] = {
    name: _without_view(preset, drop_sensory=True) for name, preset in MOSER_PRESETS.items()
}
DREAMERV2_PRESETS["dreamerv2-official"] = {
    "batch": 16, "seq_len": 50,
    "train_every": 5, "updates_per_train": 1,  # one 16 x 50 update every 5 agent steps (replay ratio ~160)
    "seed_env_steps": 2000,  # prefill 1000 agent steps
    "model": {"condition": "none", "cnn_depth": 48, "embed": 1536, "stoch": 32, "classes": 32,
              "free_nats": 1.0, "lr": 3e-4},
    "motor": {"critic_layers": 4, "min_std": 0.1},
}

# MB-free keeps MOSER's sensory SAC but rewards it with the environment reward of its block.
MB_FREE_PRESETS: dict[str, dict[str, Any]] = {
    name: {**_without_view(preset, drop_sensory=False), "intrinsic": {"source": "env"}}
    for name, preset in MOSER_PRESETS.items()
}


def build_dreamer(cfg, motor_dim, pixel_shape, capacity, device, rng):
    """DreamerV2 / MB-multiview: MOSER's agent with no sensory policy (the camera never moves)."""
    from moser.agent import MoserAgent

    return MoserAgent(cfg, motor_dim, pixel_shape, capacity, device, rng, active_camera=False)


def build_mb_free(cfg, motor_dim, pixel_shape, capacity, device, rng):
    """MB-free: MOSER's agent whose sensory SAC is trained on the env reward (intrinsic.source=env)."""
    from moser.agent import MoserAgent

    if cfg.intrinsic.source != "env" or cfg.model.condition != "none":
        raise ValueError("mb_free needs intrinsic.source=env and model.condition=none (its presets set both)")
    return MoserAgent(cfg, motor_dim, pixel_shape, capacity, device, rng)

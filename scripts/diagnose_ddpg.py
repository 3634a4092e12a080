"""Why a DrQ-v2 or SUGARL run stopped learning: its actor and critic on a batch of its own replay.

    python scripts/diagnose_ddpg.py RUN_DIR [RUN_DIR ...] [--method M] [--batch 256] [--out results/diagnostics/ddpg.json]

Loads each run's newest checkpoint and replay (read-only), draws one batch of its n-step transitions
and prints, per run:
- the actor's mean per action dim: its pre-tanh value (mean and spread over the batch's states),
  `actor_saturation`, the share of |mu| > 0.99, where tanh passes under 2% of the critic's gradient,
  and the spread of mu itself over the states (train.csv's `actor_spread` is its mean over dims);
- the critic's sensitivity to the action: min(Q1, Q2) at the actor's mean, at -1, 0 and +1 in every
  dim, and at the replay's actions, with the spread over 16 uniform actions per state (the action's
  effect) beside the spread of Q over states at the actor's action (the state's effect).
A saturated actor whose mu still varies over states is a bang-bang policy; one whose mu does not is a
constant action, and on a critic whose Q barely moves with the action it has no gradient to leave it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def diagnose(run_dir: Path, batch: int, method: str | None = None, seed: int = 0) -> dict:
    """The numbers above for one run, as a dict (`method`: when the path is not laid out as
    <method>/<task>/<profile>/<variant>/seed<k>)."""
    import numpy as np
    import torch

    from harness import checkpoint
    from harness.trainer import run_env
    from reproduce import method_agent, read_run
    from reproduce.analyses.rescore import method_of
    from reproduce.registry import get_method

    method = method_of(Path(run_dir), method)
    cfg = read_run(run_dir, method).config
    if not hasattr(cfg, "std_schedule"):
        raise SystemExit(f"diagnose_ddpg: error: {run_dir} is a {method} run; this reads DrQ-v2 and SUGARL runs")
    agent = method_agent(method, cfg, run_env(cfg, get_method(method).env_variant), rng=np.random.default_rng(seed))
    state, counters = checkpoint.load_agent_state(run_dir)
    agent.restore(state)
    agent.replay.load(Path(run_dir) / "replay", state["replay_rows"])
    torch.manual_seed(seed)
    b = agent.to_device(agent.sample_transitions(batch, agent.nstep, cfg.gamma))
    cam = agent.states(b, "camera")

    def q(action):
        return torch.min(*agent.critic(rep, cam, action)).sum(-1)

    with torch.no_grad():
        rep = agent.encoder(b["obs"])
        pre = agent.actor.pre_tanh(rep, cam)
        mu = torch.tanh(pre)
        corners = {"mu": mu, "-1": -torch.ones_like(mu), "0": torch.zeros_like(mu), "+1": torch.ones_like(mu),
                   "replay": b["action"].float()}
        q_of = {k: q(a) for k, a in corners.items()}
        q_at = {k: (v.mean().item(), v.std().item()) for k, v in q_of.items()}
        gen = torch.Generator().manual_seed(seed)
        uniform = torch.stack([q(torch.rand(mu.shape, generator=gen) * 2 - 1) for _ in range(16)])  # (16, B)
    return {
        "run": str(run_dir), "method": method, "env_step": counters.get("env_steps"), "explore_std": agent.std(),
        "pre_tanh_mean": pre.mean(0).tolist(), "pre_tanh_std_over_states": pre.std(0).tolist(),
        "actor_saturation": (mu.abs() > 0.99).float().mean().item(),
        "actor_spread": mu.std(0, correction=0).tolist(),
        "q_at": q_at,
        "q_spread_over_actions": uniform.std(0).mean().item(),
        "q_spread_over_states": q_at["mu"][1],
    }


def report(d: dict) -> str:
    """One run's numbers as Markdown lines."""
    fmt = lambda xs: ", ".join(f"{x:.1f}" for x in xs)  # noqa: E731
    q = "; ".join(f"{k} {m:.2f} ± {s:.2f}" for k, (m, s) in d["q_at"].items())
    return "\n".join([
        f"### {d['run']} ({d['method']}, env step {d['env_step']:,}, exploration std {d['explore_std']:.2f})",
        f"- actor pre-tanh mean per dim: {fmt(d['pre_tanh_mean'])}; spread over states: {fmt(d['pre_tanh_std_over_states'])}",
        f"- actor_saturation (|mu| > 0.99): {d['actor_saturation']:.2f}; spread of mu over states per dim: "
        f"{', '.join(f'{x:.2f}' for x in d['actor_spread'])}",
        f"- min(Q1, Q2) at: {q}",
        f"- Q's spread over 16 uniform actions per state {d['q_spread_over_actions']:.3f}, over states at mu "
        f"{d['q_spread_over_states']:.3f}",
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="DrQ-v2 or SUGARL run directories with a checkpoint")
    parser.add_argument("--method", help="the runs' method, where their paths do not name it (drqv2, sugarl, sugarl_camera)")
    parser.add_argument("--batch", type=int, default=256, help="transitions drawn from each run's replay")
    parser.add_argument("--out", type=Path, help="also write the numbers as JSON here")
    args = parser.parse_args(argv)
    found = []
    for run in args.runs:
        if not (run / "checkpoint.pt").exists():
            parser.error(f"{run} has no checkpoint.pt: give a run directory that has trained to its first checkpoint")
        try:
            found.append(diagnose(run, args.batch, args.method))
        except (ValueError, RuntimeError) as err:  # not a run of a known method, no loadable checkpoint
            raise SystemExit(f"diagnose_ddpg: error: {err}") from None
        print(report(found[-1]), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(found, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

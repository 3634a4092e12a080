"""`reproduce rescore RUN`: score a run's checkpoint again under either evaluation protocol, without
training (docs/moser.md, "Evaluation protocols").

'learned': the sensory policy moves the camera, deterministically (the paper's protocol, this
harness's default). 'start': the camera is held at the task's start pose (what the release's
evaluation measured: its env.reset() puts the camera back every episode). Both use the episodes of
the checkpoint's last evaluation (same env seeds, same evaluation generator), so 'learned' on a
checkpoint taken at an evaluation gives that evaluation's row again; the command checks it.

The rows go to <run>/rescore.csv (one per protocol and step; a rerun replaces its own rows); the
run's own files are only read.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

RESCORE_CSV = "rescore.csv"
COLUMNS = ["protocol", "step", "episodes", "return", "return_std", "return_min", "return_max", "camera_d", "camera_az",
           "camera_el", "final_camera_d", "final_camera_az", "final_camera_el", "run_return"]
"""run_return: the run's own eval.csv return at that step (empty where it has none)."""


class RescoreError(ValueError):
    """A directory that is not a run with a checkpoint, or an unknown method or protocol."""


def method_of(run_dir: Path, method: str | None) -> str:
    """The run's method: `method` if given, else the layout's <method>/<task>/<profile>/<variant>/seed<k>."""
    from harness.rundir import RunDir
    from reproduce.registry import METHODS

    if method is None:
        key = RunDir(run_dir.resolve()).layout()
        method = key.method if key is not None else None
        if method not in METHODS:
            raise RescoreError(f"{run_dir} is not laid out as <method>/<task>/<profile>/<variant>/seed<k>; "
                               f"name its method with --method ({', '.join(METHODS)})")
    elif method not in METHODS:
        raise RescoreError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")
    return method


def rescore(run_dir: str | Path, method: str | None = None, protocols=("learned", "start"),
            episodes: int | None = None) -> list[dict]:
    """Rows of `run_dir`'s newest checkpoint scored under each protocol (on the CPU), written to
    <run>/rescore.csv beside the run's own CSVs and returned."""
    import numpy as np
    import torch

    from harness.agent import check_agent, context_for
    from harness.checkpoint import CheckpointError, load_agent_state
    from harness.config import EVAL_CAMERAS, ConfigError, from_dict
    from harness.evaluation import evaluate
    from harness.rundir import RunDir, RunFileError, atomic_write_csv, read_csv
    from harness.trainer import evaluation_seeds, run_env
    from reproduce.registry import get_method, load

    run_dir, rd = Path(run_dir), RunDir(run_dir)
    bad = [p for p in protocols if p not in EVAL_CAMERAS]
    if bad:
        raise RescoreError(f"unknown protocol {bad[0]!r}; valid: {', '.join(EVAL_CAMERAS)}")
    if not (rd / RunDir.CONFIG).exists():
        raise RescoreError(f"{run_dir} is not a run directory (no config.json); give one made by `reproduce train`")
    spec = get_method(method_of(run_dir, method))
    try:
        cfg = from_dict(rd.config(), load(spec.config))
        state, counters = load_agent_state(run_dir)
        own_rows = rd.rows(RunDir.EVAL, ("step", "return"))
    except (ConfigError, CheckpointError, RunFileError) as err:
        raise RescoreError(f"{run_dir}: {err}") from None
    evals = int(counters.get("evals", 0))
    if evals < 1:
        raise RescoreError(f"{run_dir}'s checkpoint precedes its first evaluation; train it further first")
    step = int(counters["env_steps"])
    seeds = evaluation_seeds(cfg, evals - 1, episodes)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    own = {} if own_rows is None else {int(st): float(r) for st, r in zip(own_rows["step"], own_rows["return"])}
    env = run_env(cfg, spec.env_variant, evaluation=True)
    rows = []
    try:
        torch.manual_seed(cfg.seed)
        ctx = context_for(cfg, env, torch.device("cpu"), np.random.default_rng(cfg.seed), spec.env_variant)
        builder = load(spec.agent)
        agent = check_agent(builder(dataclasses.replace(ctx, capacity=2)), builder)  # no replay is needed to act
        agent.restore(state)
        for protocol in protocols:
            row = evaluate(agent, env, seeds, protocol).row(step)
            rows.append({"protocol": protocol, **row, "run_return": own.get(step, "")})
    finally:
        env.close()
    path = run_dir / RESCORE_CSV
    kept = [r for r in (read_csv(path) if path.exists() else [])
            if (r.get("protocol"), r.get("step")) not in {(p, str(step)) for p in protocols}]
    atomic_write_csv(path, COLUMNS, kept + [{k: _fmt(r[k]) for k in COLUMNS} for r in rows])
    return rows


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce rescore", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+", help="run directories made by `reproduce train` (with a checkpoint)")
    p.add_argument("--method", default=None, help="the runs' method (default: read from the run directory's layout)")
    p.add_argument("--protocol", choices=("learned", "start", "both"), default="both")
    p.add_argument("--episodes", type=int, default=None, help="episodes per protocol (default: the run's eval_episodes)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.episodes is not None and not 1 <= args.episodes <= 1000:
        print(f"reproduce rescore: --episodes must be in 1..1000, got {args.episodes}", file=sys.stderr)
        return 2
    protocols = ("learned", "start") if args.protocol == "both" else (args.protocol,)
    for run in args.run_dirs:
        try:
            rows = rescore(run, args.method, protocols, args.episodes)
        except RescoreError as err:
            print(f"reproduce rescore: {err}", file=sys.stderr)
            return 2
        for row in rows:
            own = f" (the run's own evaluation: {float(row['run_return']):.1f})" if row["run_return"] != "" else ""
            print(f"{run}: step {row['step']:,} | {row['protocol']:>7} camera | R {row['return']:.1f} +- "
                  f"{row['return_std']:.1f} over {row['episodes']} episodes | final d {row['final_camera_d']:.2f}{own}")
        print(f"  -> {Path(run) / RESCORE_CSV}")
    return 0

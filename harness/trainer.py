"""The one training loop (docs/extending.md, "The agent"): seed steps, the update schedule, evaluation with
the sensory policy acting, CSV logs, checkpoints and resume.

A method is an agent (the contract: harness/agent.py) built from an AgentContext; baselines add
agents, not loops. The trainer owns its run directory while it trains (harness/rundir.py RunDir:
it takes the run's lock itself). Checkpoints are taken at episode boundaries and every
episode's env seed is derived from (run seed, episode index), so a resumed run continues
exactly as an uninterrupted one would (on CPU).
"""
from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from harness import checkpoint
from harness.agent import check_agent, context_for
from harness.config import RunConfig, check_env_variant, to_dict
from harness.evaluation import camera_pose, evaluate
from harness.loggers import make_logger
from harness.rundir import (LOCK, ConfigMismatchError, CsvLog, RunDir, atomic_savez, atomic_write_csv, atomic_write_json,
                            environment_info, learning_math_history, read_csv, trim_csv, dotted)

__all__ = ["Trainer", "train", "episode_seed", "check_run_config", "ConfigMismatchError", "RunFailedError", "RunBusyError",
           "TRAIN_COLUMNS", "EVAL_COLUMNS"]

TRAIN_COLUMNS = ["step", "episode", "return", "length", "camera_d", "camera_az", "camera_el", "updates", "steps_per_s",
                 "wall_s"]
"""The trainer's own train.csv columns; the agent's `metrics` follow them, so a method's train.csv
holds its own metrics and no other method's."""
EVAL_COLUMNS = [
    "step", "return", "return_std", "return_min", "return_max", "episodes",
    "camera_d", "camera_az", "camera_el", "final_camera_d", "final_camera_az", "final_camera_el", "wall_s",
]


class RunFailedError(RuntimeError):
    """Training hit a non-finite loss, or no checkpoint loads; the last good checkpoint is kept."""


class RunBusyError(RuntimeError):
    """Another process holds the run directory's lock (it is training it now)."""


def resolve_device(name: str) -> torch.device:
    """'auto' -> CUDA when available, else CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("device=cuda was asked for but CUDA is not available; use device=auto or cpu")
    return torch.device(name)


@dataclass
class Counters:
    env_steps: int = 0
    agent_steps: int = 0
    episodes: int = 0
    next_eval: int = 0
    next_checkpoint: int = 0
    evals: int = 0
    wall_s: float = 0.0


def episode_seed(seed: int, index: int, evaluation: bool = False) -> int:
    """The env seed of training (or evaluation) episode `index` of a run seeded `seed`: disjoint
    streams for the two, derived from the run seed alone so that a resumed run replays them."""
    return (seed * 1_000_003 + index * 2 + int(evaluation)) % (2**31 - 1)


def evaluation_seeds(cfg: RunConfig, evaluation: int, episodes: int | None = None) -> list[int]:
    """The env seeds of evaluation number `evaluation` (0 first) of a run of `cfg`: its
    cfg.eval_episodes episodes, or `episodes` from its first on (`reproduce rescore`)."""
    n = cfg.eval_episodes if episodes is None else episodes
    return [episode_seed(cfg.seed, evaluation * cfg.eval_episodes + i, evaluation=True) for i in range(n)]


def peak_memory_bytes() -> int:
    """This process's peak resident memory so far (Linux: getrusage's ru_maxrss is in KiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_env(cfg: RunConfig, env_variant: str, evaluation: bool = False):
    """The camera env a run of `cfg` trains in (evaluation: its evaluation env, seeded apart)."""
    from harness.envs import make_env  # dm_control is imported only when training

    kwargs: dict[str, Any] = dict(render_quality=cfg.render_quality)
    if env_variant == "active":  # camera.pose, if given, is the start pose
        kwargs.update(sensor_every=cfg.sensor_every, sensor_scale=cfg.sensor_scale, out_of_bounds=cfg.out_of_bounds,
                      camera_pose=cfg.camera.pose, d_min=cfg.camera.d_min)
    elif env_variant in ("fixed", "fovea"):
        kwargs.update(camera=cfg.camera.mjcf, camera_pose=cfg.camera.pose)
    kwargs.update(cfg.env_options(env_variant))
    return make_env(cfg.task, env_variant, seed=cfg.seed + (10_000 if evaluation else 0), **kwargs)


def check_run_config(run_dir: str | Path, cfg: RunConfig) -> None:
    """Refuse to resume `run_dir` with a config that differs from its saved one (RunDir.check_config)."""
    RunDir(run_dir).check_config(cfg)


class Trainer:
    """Runs one (method, task, seed) in `run_dir`, resuming from its checkpoint when present."""

    def __init__(self, cfg: RunConfig, run_dir: str | Path, make_agent, env_variant: str = "active", quiet: bool = False):
        self.cfg, self.quiet = cfg, quiet
        self.rundir = RunDir(run_dir).create()
        self.run_dir = self.rundir.path
        # Held until close(): nobody else trains, or takes over, this directory meanwhile.
        self._lock = contextlib.ExitStack()
        if not self._lock.enter_context(self.rundir.lock()):
            self._lock.close()
            raise RunBusyError(f"another process is training {self.run_dir} (it holds {self.run_dir / LOCK}); "
                               "wait for it or stop it first")
        try:
            self._build(make_agent, env_variant)
        except BaseException:
            self.close()
            raise

    def _build(self, make_agent, env_variant: str) -> None:
        if self.cfg.threads:  # before env.json records the thread count
            torch.set_num_threads(self.cfg.threads)
        check_env_variant(self.cfg, env_variant)  # before config.json is written
        self._check_config()
        cfg = self.cfg  # a resumed run's own config (RunDir.adopt_changed_defaults)
        self.device = resolve_device(cfg.device)
        from harness.precision import emulated_bf16_warning

        warning = emulated_bf16_warning(cfg.precision, self.device)
        if warning:
            print(warning, flush=True)
        if cfg.seed_env_steps >= cfg.total_env_steps:  # allowed: such a run may be resumed with a larger budget
            print(f"[config] warning: seed_env_steps={cfg.seed_env_steps} is not below total_env_steps="
                  f"{cfg.total_env_steps}: this run collects random-policy steps only and never trains", flush=True)
        self.env = run_env(cfg, env_variant)
        self.eval_env = run_env(cfg, env_variant, evaluation=True)
        self.action_repeat = self.env.task.action_repeat
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        ctx = context_for(cfg, self.env, self.device, self.rng, env_variant)
        self.agent = check_agent(make_agent(ctx), make_agent)
        self.counters = Counters()
        self._resume()
        # train.csv: the trainer's columns, then exactly the metrics the agent declares. An older run's
        # header keeps every column it has (CsvLog adds the missing ones after them, drops none).
        self.train_columns = TRAIN_COLUMNS + [m for m in getattr(self.agent, "metrics", ()) if m not in TRAIN_COLUMNS]
        self.train_log = CsvLog(self.rundir / RunDir.TRAIN, self.train_columns)
        self.eval_log = CsvLog(self.rundir / RunDir.EVAL, EVAL_COLUMNS)
        # Beside the CSVs (harness/loggers.py); a resumed run's logger drops what came after its checkpoint.
        self.logger = make_logger(cfg.logger, self.run_dir, self.counters.env_steps if self.counters.evals else None)

    # ----- run directory ----------------------------------------------------------------------
    def _check_config(self) -> None:
        self.cfg, adopted = self.rundir.adopt_changed_defaults(self.cfg)
        if adopted:
            self._log(f"[resume] this run keeps the defaults it was saved with: {', '.join(f'{k}={dotted(to_dict(self.cfg), k)!r}' for k in adopted)} "
                      "(the defaults changed since; harness/rundir.py LEARNING_MATH_VERSION)")
        self.rundir.check_config(self.cfg)
        atomic_write_json(self.rundir / RunDir.CONFIG, to_dict(self.cfg))
        env_path = self.rundir / RunDir.ENV
        try:
            previous = json.loads(env_path.read_text()) if env_path.exists() else None
        except json.JSONDecodeError:
            previous = None
        info = environment_info(resolve_device(self.cfg.device))
        info["learning_math_history"] = learning_math_history(previous)
        info["first_git_sha"] = previous.get("first_git_sha", previous.get("git_sha")) if previous else info["git_sha"]
        if previous and previous.get("torch_threads") not in (None, info["torch_threads"]):
            self._log(f"[resume] torch threads {previous['torch_threads']} -> {info['torch_threads']}: the results will "
                      "differ from an uninterrupted run (they are bit-identical only at a fixed thread count and machine)")
        if len(info["learning_math_history"]) > 1:
            self._log(f"[resume] this run trained under learning-math versions {info['learning_math_history']} "
                      "(harness/rundir.py LEARNING_MATH_VERSION); its results mix them")
        atomic_write_json(env_path, info)

    def _resume(self) -> None:
        try:
            state = checkpoint.load(self.rundir, self.device, log=lambda text: print(text, flush=True))
        except checkpoint.CheckpointError as err:
            raise RunFailedError(str(err)) from None
        if state is None:
            # Nothing to resume from: logs and replay chunks of a run killed before its first
            # checkpoint are stale.
            for name in (RunDir.TRAIN, RunDir.EVAL):
                (self.rundir / name).unlink(missing_ok=True)
            self.agent.replay.load(self.rundir / RunDir.REPLAY, 0)
            return
        self.agent.restore(state["agent"])
        # Replay chunks are append-only and the checkpoint holds its row count, so an older
        # checkpoint loads too (chunks written after it are dropped).
        self.agent.replay.load(self.rundir / RunDir.REPLAY, state["agent"]["replay_rows"])
        self.counters = Counters(**state["counters"])
        self.rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        if torch.cuda.is_available() and state.get("cuda_rng") is not None:
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        for name in (RunDir.TRAIN, RunDir.EVAL):
            trim_csv(self.rundir / name, self.counters.env_steps)
        self._log(f"[resume] {self.run_dir} from env step {self.counters.env_steps:,} "
                  f"({self.counters.episodes} episodes, {self.agent.updates} updates)")

    def _checkpoint(self) -> None:
        self.agent.replay.flush(self.rundir / RunDir.REPLAY)
        checkpoint.save(self.rundir, checkpoint.trainer_state(self.agent, vars(self.counters), self.rng))
        self._log(f"[checkpoint] env step {self.counters.env_steps:,} | peak memory {peak_memory_bytes() / 1e9:.2f} GB")

    def _log(self, text: str) -> None:
        if not self.quiet:
            print(text, flush=True)

    # ----- loop -------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Train to total_env_steps; returns the last evaluation row."""
        cfg, c = self.cfg, self.counters
        if self.rundir.is_done() and c.env_steps >= cfg.total_env_steps:
            self._log(f"[done] {self.run_dir} already finished at env step {c.env_steps:,}")
            self.close()
            return self.last_eval()
        start_wall = time.time() - c.wall_s
        try:
            if c.evals == 0:
                self._evaluate(start_wall)  # the untrained agent, at step 0
                self._checkpoint()
            while c.env_steps < cfg.total_env_steps:
                self._train_episode(start_wall)
                # Evaluation and checkpoint happen at the same episode boundary, so a resumed run
                # never repeats or skips an evaluation.
                evaluated = c.env_steps >= c.next_eval or c.env_steps >= cfg.total_env_steps
                if evaluated:
                    self._evaluate(start_wall)
                if evaluated or c.env_steps >= c.next_checkpoint:
                    c.next_checkpoint = c.env_steps + cfg.checkpoint_every_env_steps
                    c.wall_s = time.time() - start_wall
                    self._checkpoint()
            self.rundir.mark_done(c.env_steps)  # inside the lock
        except FloatingPointError as err:
            self.rundir.mark_failed(f"non-finite loss at env step {c.env_steps}: {err}")
            raise RunFailedError(f"{err} at env step {c.env_steps:,}; the run stopped and its last good checkpoint "
                                 f"in {self.run_dir} is kept") from None
        finally:
            self.close()
        return self.last_eval()

    def _train_episode(self, start_wall: float) -> None:
        cfg, c, env, agent = self.cfg, self.counters, self.env, self.agent
        obs, info = env.reset(seed=episode_seed(cfg.seed, c.episodes))
        agent.begin_episode(obs, training=True)
        ep_return, length, poses, train_stats, n_train = 0.0, 0, [camera_pose(info)], {}, 0
        t0 = time.time()
        while True:
            mode = "seed" if c.env_steps < cfg.seed_env_steps else "train"
            action = agent.act(obs, env.sensor_due, mode)
            obs, reward, terminated, truncated, info = env.step(action)
            agent.observe(obs, action, reward, info, training=True)
            ep_return, length = ep_return + reward, length + 1
            poses.append(camera_pose(info))
            c.agent_steps += 1
            c.env_steps += self.action_repeat
            if c.env_steps >= cfg.seed_env_steps and c.agent_steps % cfg.train_every == 0 and cfg.updates_per_train:
                scalars = agent.train(cfg.updates_per_train)
                for k, v in scalars.items():
                    train_stats[k] = train_stats.get(k, 0.0) + v
                n_train += 1
            if terminated or truncated:
                break
        sensory_stats = agent.end_episode(obs, training=True)
        c.episodes += 1
        c.wall_s = time.time() - start_wall
        pose = np.mean(poses, axis=0)
        row = {"step": c.env_steps, "episode": c.episodes, "return": ep_return, "length": length,
               "camera_d": pose[0], "camera_az": pose[1], "camera_el": pose[2], "updates": agent.updates,
               "steps_per_s": length * self.action_repeat / max(1e-9, time.time() - t0), "wall_s": c.wall_s}
        self._check_metrics(agent, train_stats, sensory_stats)
        row.update({k: v / n_train for k, v in train_stats.items()})
        row.update(sensory_stats)
        self.train_log.write(row)
        self.logger.log_scalars("train", c.env_steps, row)
        if c.episodes % cfg.log_every_episodes == 0:
            eta = max(0, cfg.total_env_steps - c.env_steps) / max(1e-9, row["steps_per_s"])
            self._log(f"| train | step {c.env_steps:>8,} | ep {c.episodes:>4} | R {ep_return:8.1f} | "
                      f"{self._camera_text(pose)} | upd {agent.updates:>6} | "
                      f"{row['steps_per_s']:6.1f} env steps/s | ETA {eta / 60:6.1f} min")

    def _check_metrics(self, agent, *reported: dict) -> None:
        """Every metric an agent reports has a train.csv column (none is dropped without a word)."""
        undeclared = sorted(set().union(*reported) - set(self.train_columns))
        if undeclared:
            raise RuntimeError(f"{type(agent).__name__} reported metrics {undeclared} that train.csv has no column for; "
                               f"declare them in its `metrics` tuple")

    def _evaluate(self, start_wall: float) -> None:
        """`eval_episodes` deterministic episodes on a separate env, the camera as cfg.eval_camera says."""
        cfg, c = self.cfg, self.counters
        result = evaluate(self.agent, self.eval_env, evaluation_seeds(cfg, c.evals), cfg.eval_camera,
                          self._video_frame if cfg.save_video else None)
        row = {**result.row(c.env_steps), "wall_s": time.time() - start_wall}
        self.eval_log.write(row)
        self.logger.log_scalars("eval", c.env_steps, row)
        self._write_camera_path(result.path, c.env_steps)
        # eval_states.npz: the latest evaluation's first episode, to re-render from other poses.
        atomic_savez(self.rundir / RunDir.EVAL_STATES, state=np.asarray(result.states),
                     action=np.asarray(result.actions, np.float32), camera_pose=np.asarray(result.path, np.float64),
                     step=np.asarray(c.env_steps))
        c.evals += 1
        c.next_eval = (c.env_steps // cfg.eval_every_env_steps + 1) * cfg.eval_every_env_steps
        if result.frames:
            self._write_video(result.frames, c.env_steps)
        pose = np.array([row["camera_d"], row["camera_az"], row["camera_el"]])
        self._log(f"| eval  | step {c.env_steps:>8,} | R {row['return']:8.1f} +- {row['return_std']:.1f} | "
                  f"{self._camera_text(pose)} | {len(result.returns)} episodes")

    def _camera_text(self, pose: np.ndarray) -> str:
        """The log's camera field: the mean pose, or the fixed MJCF view(s), which have no pose."""
        if np.all(np.isfinite(pose)):
            return f"cam ({pose[0]:.2f}, {pose[1]:.1f}, {pose[2]:.1f})"
        return f"cam {self.env.view_label}"

    def _write_camera_path(self, path: list, step: int) -> None:
        """camera_path.csv: the latest evaluation's first-episode camera path (for Fig. 6-style plots)."""
        rows = [{"eval_step": step, "t": t, "camera_d": f"{p[0]:.6g}", "camera_az": f"{p[1]:.6g}", "camera_el": f"{p[2]:.6g}"}
                for t, p in enumerate(path)]
        atomic_write_csv(self.rundir / RunDir.CAMERA_PATH, ["eval_step", "t", "camera_d", "camera_az", "camera_el"], rows)

    def _video_frame(self, obs: dict) -> np.ndarray:
        agent_view = obs["pixels"][:3]
        third = self.eval_env.render_view(camera=self.eval_env.task.fixed_camera, size=agent_view.shape[-1])
        return np.concatenate([agent_view, third], axis=-1).transpose(1, 2, 0)

    def _write_video(self, frames: list[np.ndarray], step: int) -> None:
        import imageio.v2 as imageio

        out = self.rundir / RunDir.VIDEOS
        out.mkdir(exist_ok=True)
        big = [np.kron(f, np.ones((3, 3, 1), np.uint8)) for f in frames]  # 3x upscale for viewing
        imageio.mimsave(out / f"eval_{step:09d}.gif", big, duration=0.04)
        self.logger.log_video("eval", step, frames)

    def last_eval(self) -> dict[str, Any]:
        path = self.rundir / RunDir.EVAL
        rows = read_csv(path) if path.exists() else []
        return rows[-1] if rows else {}

    def close(self) -> None:
        for name in ("train_log", "eval_log", "logger"):
            log = getattr(self, name, None)
            if log is not None:
                log.close()
        for env in (getattr(self, "env", None), getattr(self, "eval_env", None)):
            if env is not None:
                env.close()
        self._lock.close()  # the run's lock, last


def train(cfg: RunConfig, run_dir: str | Path, make_agent, quiet: bool = False, env_variant: str = "active") -> dict:
    """Train (or resume) one run of any method in `run_dir`; returns the last evaluation row.

    make_agent: the method's builder, AgentContext -> Agent (harness/agent.py). RunBusyError when
    another process trains the directory, ConfigMismatchError when it holds another config."""
    return Trainer(cfg, run_dir, make_agent, env_variant=env_variant, quiet=quiet).run()

"""The cheaper Fig. 1 policy: a state-based SAC teacher, distilled into a pixel student by DAgger.

The paper trains one pixel policy per viewpoint with RL for 1M steps. That is GPU work, so Fig. 1
here trains a state-based SAC teacher (harness.sac.SAC) once (on the 17-d Walker2d observation;
shared by all viewpoints and seeds, cached), then, per viewpoint, a pixel student (frame-stacked
64x64 images of that viewpoint only) by DAgger: roll out a teacher/student mixture, label every visited frame
with the teacher's action, fit the student by regression, repeat. The student sees nothing but
pixels, so its test return reflects how much of the state the viewpoint reveals.

Every stage checkpoints into its directory with atomic writes (tmp file + os.replace), so a
killed run resumes from the last finished chunk.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from harness.config import SacConfig
from harness.checkpoint import atomic_torch_save
from harness.rundir import atomic_savez, atomic_write_json
from harness.sac import SAC
from harness.trainer import resolve_device
from reproduce.fig1.walker import ACTION_DIM, STATE_DIM, Viewpoint, WalkerCam

Log = Callable[[str], None]

TEACHER_FORMAT = 2
"""Version of the stored teacher files: 2 is harness.sac.SAC; 1 (fig1's own SAC, no version) is refused."""


# ============================================================================ teacher: SAC
@dataclass(frozen=True)
class TeacherConfig:
    """State-based SAC teacher on Walker2d-v5 (one per profile, shared by every viewpoint)."""

    total_steps: int = 100_000
    """Environment steps (one update per step after ``start_steps``)."""
    start_steps: int = 5_000
    """Uniform-random actions before learning starts."""
    batch_size: int = 128
    """Replay minibatch."""
    hidden: int = 128
    """Width of the two hidden layers of actor and critics."""
    lr: float = 3e-4
    """Adam rate of actor, critics and temperature."""
    gamma: float = 0.99
    """Discount."""
    tau: float = 0.005
    """Polyak rate of the target critics."""
    checkpoint_every: int = 10_000
    """Steps between resumable checkpoints (networks, optimisers, replay, counters)."""
    eval_episodes: int = 5
    """Deterministic episodes that measure the finished teacher."""
    seed: int = 0
    """Teacher seed (the same teacher serves every student seed)."""

    def sac_config(self) -> SacConfig:
        """The harness.sac.SAC settings of this teacher: temperature starts at 1, target entropy -|A|."""
        # log_std in [-5, 2] as fig1's former SAC had it, reached by tanh rescaling (harness.sac) instead of clamping.
        return SacConfig(hidden=self.hidden, layers=2, batch=self.batch_size, actor_lr=self.lr, critic_lr=self.lr,
                         alpha_lr=self.lr, init_alpha=1.0, target_entropy=None, tau=self.tau, gamma=self.gamma,
                         log_std_min=-5.0, log_std_max=2.0)


class Teacher(SAC):
    """harness.sac.SAC on the 17-d Walker2d state."""

    def __init__(self, cfg: TeacherConfig, device: str | torch.device = "cpu") -> None:
        super().__init__(STATE_DIM, ACTION_DIM, cfg.sac_config(), device=device)

    def act(self, states: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """tanh(mean) (a sample when not deterministic) for a batch or a single state."""
        obs = torch.as_tensor(np.asarray(states, np.float32), device=self.device)
        return super().act(obs, deterministic).cpu().numpy()


def evaluate_state_policy(teacher: Teacher, episodes: int, seed: int, max_steps: int = 1000) -> list[float]:
    """Returns of deterministic episodes of the teacher (no rendering)."""
    rets = []
    with WalkerCam(None, max_episode_steps=max_steps) as env:
        for ep in range(episodes):
            obs, _, _ = env.reset(seed=seed + ep)
            total, done = 0.0, False
            while not done:
                obs, _, _, r, term, trunc = env.step(teacher.act(obs))
                total += r
                done = term or trunc
            rets.append(total)
    return rets


def check_stored(path: Path, stored: dict, cfg: TeacherConfig) -> None:
    """Refuse a stored teacher (teacher.json or checkpoint.pt) of an older format or another config."""
    if stored.get("format") != TEACHER_FORMAT:
        raise ValueError(f"{path} holds a teacher in format {stored.get('format', 1)} (fig1's former SAC); this "
                         f"version reads format {TEACHER_FORMAT}: delete {path.parent} to train the teacher again")
    if stored.get("config") != asdict(cfg):
        raise ValueError(f"{path.parent}: a teacher with another config is stored there; use another --out")


def train_teacher(cfg: TeacherConfig, run_dir: Path, log: Log = print) -> Teacher:
    """Train (or resume, or load when finished) the SAC teacher in ``run_dir``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    final, ckpt, meta_path = run_dir / "teacher.pt", run_dir / "checkpoint.pt", run_dir / "teacher.json"
    dev = resolve_device("auto")
    torch.manual_seed(cfg.seed)  # before any network is built: torch's default seed is random per process
    teacher = Teacher(cfg, dev)
    if final.exists() and meta_path.exists():
        check_stored(meta_path, json.loads(meta_path.read_text()), cfg)
        teacher.actor.load_state_dict(torch.load(final, map_location=dev))
        return teacher
    rng = np.random.default_rng(cfg.seed)
    n = cfg.total_steps
    replay = {"obs": np.zeros((n, STATE_DIM), np.float32), "action": np.zeros((n, ACTION_DIM), np.float32),
              "reward": np.zeros(n, np.float32), "next_obs": np.zeros((n, STATE_DIM), np.float32),
              "not_done": np.zeros(n, np.float32)}
    step, episodes, ep_ret, recent = 0, 0, 0.0, []
    if ckpt.exists():
        c = torch.load(ckpt, map_location=dev, weights_only=False)
        check_stored(ckpt, c, cfg)
        teacher.restore(c["sac"])
        step, episodes, recent = c["step"], c["episodes"], c["recent"]
        for key, arr in c["replay"].items():
            replay[key][:step] = arr
        rng.bit_generator.state = c["np_rng"]
        torch.set_rng_state(c["torch_rng"])
        if c["cuda_rng"] is not None and dev.type == "cuda":
            torch.cuda.set_rng_state(c["cuda_rng"], dev)
        log(f"teacher: resumed at step {step}")
    t0 = time.perf_counter()
    env = WalkerCam(None)
    # A resumed run starts a fresh episode; the replay already holds the old transitions.
    obs, _, _ = env.reset(seed=cfg.seed + 10_000 + episodes)
    while step < n:
        if step < cfg.start_steps:
            a = rng.uniform(-1, 1, ACTION_DIM).astype(np.float32)
        else:
            a = teacher.act(obs, deterministic=False)
        obs2, _, _, r, term, trunc = env.step(a)
        for key, value in (("obs", obs), ("action", a), ("reward", r), ("next_obs", obs2), ("not_done", 1.0 - term)):
            replay[key][step] = value
        ep_ret += r
        obs = obs2
        step += 1
        if term or trunc:
            episodes += 1
            recent = (recent + [ep_ret])[-10:]
            ep_ret = 0.0
            obs, _, _ = env.reset(seed=cfg.seed + 10_000 + episodes)
        if step >= cfg.start_steps:
            idx = rng.integers(0, step, cfg.batch_size)
            teacher.update({key: torch.as_tensor(arr[idx], device=dev) for key, arr in replay.items()})
        if step % cfg.checkpoint_every == 0 or step == n:
            mean_ret = float(np.mean(recent)) if recent else float("nan")
            log(f"teacher: step {step}/{n}, episodes {episodes}, return (last 10) {mean_ret:.0f}, "
                f"{time.perf_counter() - t0:.0f} s")
            if step < n:
                atomic_torch_save(ckpt, {
                    "format": TEACHER_FORMAT, "config": asdict(cfg), "sac": teacher.checkpoint(), "step": step,
                    "episodes": episodes, "recent": recent, "np_rng": rng.bit_generator.state,
                    "torch_rng": torch.get_rng_state(),
                    "cuda_rng": torch.cuda.get_rng_state(dev) if dev.type == "cuda" else None,
                    "replay": {key: arr[:step] for key, arr in replay.items()},
                })
    env.close()
    rets = evaluate_state_policy(teacher, cfg.eval_episodes, seed=cfg.seed + 999)
    atomic_torch_save(final, teacher.actor.state_dict())
    atomic_write_json(meta_path, {"format": TEACHER_FORMAT, "config": asdict(cfg), "eval_returns": rets,
                                  "train_wall_s": time.perf_counter() - t0})
    ckpt.unlink(missing_ok=True)  # the replay is no longer needed
    log(f"teacher: done, deterministic return {np.mean(rets):.0f} +- {np.std(rets):.0f} over {len(rets)} episodes")
    return teacher


# ============================================================================ student: DAgger
@dataclass(frozen=True)
class StudentConfig:
    """Pixel student distilled from the teacher by DAgger at one viewpoint."""

    iterations: int = 4
    """DAgger rounds (collect, relabel, refit). Round 0 follows the teacher."""
    steps_per_iteration: int = 2000
    """Environment steps collected per round."""
    grad_steps_per_iteration: int = 400
    """Regression steps on the aggregated data set after each round."""
    batch_size: int = 64
    """Frames per regression step."""
    lr: float = 3e-4
    """Adam rate."""
    frame_stack: int = 3
    """Frames stacked as the student's input (velocities are invisible in one frame)."""
    beta_decay: float = 0.5
    """Probability that the teacher acts in round i is beta_decay ** i."""
    augment_pad: int = 4
    """Random-shift augmentation (pixels of edge padding) during regression; 0 turns it off."""
    max_episode_steps: int = 1000
    """Episode cap during collection and test."""


class StudentNet(nn.Module):
    """(B, 3*k, 64, 64) uint8 frames -> tanh action. DQN-shaped trunk: cheap enough for CPUs."""

    def __init__(self, frame_stack: int, size: int = 64) -> None:
        super().__init__()
        c = 3 * frame_stack
        self.conv = nn.Sequential(nn.Conv2d(c, 16, 8, 4), nn.ReLU(), nn.Conv2d(16, 32, 4, 2), nn.ReLU(),
                                  nn.Conv2d(32, 32, 3, 1), nn.ReLU())
        with torch.no_grad():
            n_flat = self.conv(torch.zeros(1, c, size, size)).numel()
        self.head = nn.Sequential(nn.Linear(n_flat, 256), nn.LayerNorm(256), nn.ReLU(), nn.Linear(256, 256),
                                  nn.ReLU(), nn.Linear(256, ACTION_DIM), nn.Tanh())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.conv(x.float() / 255.0 - 0.5).flatten(1))

    @torch.no_grad()
    def act(self, stack: np.ndarray) -> np.ndarray:
        p = next(self.parameters())
        return self(torch.as_tensor(stack, device=p.device)[None])[0].cpu().numpy()


def _random_shift(x: torch.Tensor, pad: int, gen: torch.Generator) -> torch.Tensor:
    """DrQ-style shift: pad by replicating edges, crop back at a random offset per sample."""
    b, _, h, w = x.shape
    xp = F.pad(x, (pad, pad, pad, pad), mode="replicate")
    ox = torch.randint(0, 2 * pad + 1, (b,), generator=gen)
    oy = torch.randint(0, 2 * pad + 1, (b,), generator=gen)
    rows = (oy[:, None] + torch.arange(h)[None]).to(x.device)
    cols = (ox[:, None] + torch.arange(w)[None]).to(x.device)
    bi = torch.arange(b, device=x.device)[:, None, None, None]
    ci = torch.arange(x.shape[1], device=x.device)[None, :, None, None]
    return xp[bi, ci, rows[:, None, :, None], cols[:, None, None, :]]


class FrameStacker:
    """Keeps the last k frames of the current episode (the first frame repeated at reset)."""

    def __init__(self, k: int) -> None:
        self.k, self.frames = k, []

    def reset(self, frame: np.ndarray) -> np.ndarray:
        self.frames = [frame] * self.k
        return np.concatenate(self.frames, 0)

    def push(self, frame: np.ndarray) -> np.ndarray:
        self.frames = self.frames[1:] + [frame]
        return np.concatenate(self.frames, 0)


def _stack_index(episode_start: np.ndarray, k: int) -> np.ndarray:
    """For each stored frame, the indices of its k-frame stack (clamped at the episode start)."""
    n = len(episode_start)
    idx = np.arange(n)[:, None] + np.arange(-k + 1, 1)[None]
    return np.maximum(idx, episode_start[:, None])


def train_student(cfg: StudentConfig, teacher: Teacher, viewpoint: Viewpoint, run_dir: Path, seed: int, *,
                  fast_render: bool = True, log: Log = print) -> StudentNet:
    """DAgger for one (viewpoint, seed); resumes after the last finished round."""
    run_dir.mkdir(parents=True, exist_ok=True)
    dev = resolve_device("auto")
    torch.manual_seed(seed * 7919)  # before the student is built: torch's default seed is random per process
    student = StudentNet(cfg.frame_stack).to(dev)
    opt = torch.optim.Adam(student.parameters(), lr=cfg.lr)
    state_path, ckpt, data_path = run_dir / "dagger.json", run_dir / "student.pt", run_dir / "dagger_data.npz"
    frames: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    starts: list[int] = []
    done_rounds = 0
    if state_path.exists():
        done_rounds = json.loads(state_path.read_text())["rounds_done"]
        c = torch.load(ckpt, map_location=dev, weights_only=False)
        student.load_state_dict(c["student"])
        opt.load_state_dict(c["opt"])
        if done_rounds >= cfg.iterations:
            return student
        with np.load(data_path) as z:
            frames, labels, starts = list(z["frames"]), list(z["labels"]), list(z["starts"])
        log(f"  {viewpoint.name} seed {seed}: resuming DAgger after round {done_rounds}")
    torch.manual_seed(seed * 7919 + done_rounds)
    rng = np.random.default_rng([seed, done_rounds])
    gen = torch.Generator().manual_seed(seed * 31 + done_rounds)
    with WalkerCam(viewpoint, fast_render=fast_render, max_episode_steps=cfg.max_episode_steps) as env:
        for it in range(done_rounds, cfg.iterations):
            t0 = time.perf_counter()
            beta = cfg.beta_decay ** it
            stacker = FrameStacker(cfg.frame_stack)
            obs, _, img = env.reset(seed=seed * 100_000 + it * 1000)
            stack, ep, ep_ret, rets, first = stacker.reset(img), 0, 0.0, [], len(frames)
            for t in range(cfg.steps_per_iteration):
                a_teacher = teacher.act(obs)
                frames.append(img)
                labels.append(a_teacher.astype(np.float32))
                starts.append(first)
                a = a_teacher if rng.random() < beta else student.act(stack)
                obs, _, img, r, term, trunc = env.step(a)
                ep_ret += r
                stack = stacker.push(img)
                if term or trunc:
                    rets.append(ep_ret)
                    ep += 1
                    obs, _, img = env.reset(seed=seed * 100_000 + it * 1000 + ep)
                    stack, ep_ret, first = stacker.reset(img), 0.0, len(frames)
            # Regression on everything collected so far (the DAgger aggregate).
            F_t = torch.as_tensor(np.stack(frames), device=dev)
            L_t = torch.as_tensor(np.stack(labels), device=dev)
            idx_all = torch.as_tensor(_stack_index(np.asarray(starts), cfg.frame_stack), device=dev)
            losses = []
            for g in range(cfg.grad_steps_per_iteration):
                b = torch.randint(len(F_t), (min(cfg.batch_size, len(F_t)),), generator=gen).to(dev)
                x = F_t[idx_all[b]].flatten(1, 2)  # (B, k*3, H, W)
                if cfg.augment_pad > 0:
                    x = _random_shift(x.float(), cfg.augment_pad, gen)
                loss = F.mse_loss(student(x), L_t[b])
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                losses.append(loss.item())
            tail = losses[-max(1, len(losses) // 10):]
            log(f"  {viewpoint.name} seed {seed}: DAgger round {it + 1}/{cfg.iterations} (beta {beta:.2f}), "
                f"{len(frames)} frames, episode return {np.mean(rets) if rets else float('nan'):.0f}, "
                f"BC loss {np.mean(tail):.4f}, {time.perf_counter() - t0:.0f} s")
            atomic_savez(data_path, frames=np.stack(frames), labels=np.stack(labels), starts=np.asarray(starts))
            atomic_torch_save(ckpt, {"student": student.state_dict(), "opt": opt.state_dict()})
            atomic_write_json(state_path, {"rounds_done": it + 1})
    return student


def rollout_student(student: StudentNet, viewpoint: Viewpoint, *, episodes: int, min_samples: int,
                    max_episodes: int, seed: int, frame_stack: int, max_episode_steps: int,
                    fast_render: bool = True) -> dict[str, np.ndarray]:
    """Test episodes of the pixel student alone.

    Runs ``episodes`` episodes, then more (up to ``max_episodes``) until at least ``min_samples``
    (image, true state) pairs exist, so that MINE has data even when the student falls early.
    Returns images (N, 3, H, W) uint8, states (N, 18: qpos + qvel), proprio (N, 17: the same
    without rootx, i.e. the policy observation), returns (E,) and lengths (E,).
    """
    imgs, states, proprio, rets, lens = [], [], [], [], []
    with WalkerCam(viewpoint, fast_render=fast_render, max_episode_steps=max_episode_steps) as env:
        ep = 0
        while ep < episodes or (len(imgs) < min_samples and ep < max_episodes):
            stacker = FrameStacker(frame_stack)
            obs, st, img = env.reset(seed=10**7 + seed * 1000 + ep)
            stack, total, n, done = stacker.reset(img), 0.0, 0, False
            while not done:
                imgs.append(img)
                states.append(st)
                proprio.append(obs)
                obs, st, img, r, term, trunc = env.step(student.act(stack))
                stack = stacker.push(img)
                total, n, done = total + r, n + 1, term or trunc
            rets.append(total)
            lens.append(n)
            ep += 1
    return {"images": np.stack(imgs), "states": np.stack(states), "proprio": np.stack(proprio),
            "returns": np.asarray(rets, np.float64),
            "lengths": np.asarray(lens, np.int64)}

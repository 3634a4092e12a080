"""Sequence replay of uint8 frames: world-model sequences (every model-based method) and n-step
transitions of stacked frames (the DrQ family, DrQ-v2, SUGARL: sample_transitions).

Rows are stored in arrival order: row t holds o_t, the motor action a_{t-1} and reward r_{t-1}
that led to it, is_first, the sensory action in effect when o_t was rendered and the camera
state. Sequences are sampled uniformly and may cross episode starts (the RSSM resets there).
Frames stay uint8 until a batch is moved to the model's device.

Persistence: `flush(dir)` appends the rows added since the last flush as one atomic .npz chunk,
so a checkpoint only writes what is new; `load(dir, rows)` rebuilds the replay up to a
checkpoint's row count and deletes chunks written after it (a run killed between a flush and
its checkpoint). Chunks are deflated (np.savez_compressed; lossless, so resume stays
bit-identical; sizes in docs/experiments.md, scripts/bench_replay.py); np.load reads the
uncompressed chunks of older run directories the same way.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
import torch

from harness.rundir import atomic_savez

@dataclass
class Batch:
    """A time-major batch of sequences from the replay, on the model's device."""

    pixels: torch.Tensor  # (T, B, C, H, W) uint8
    action: torch.Tensor  # (T, B, A) motor action that led to this obs (zeros where is_first)
    reward: torch.Tensor  # (T, B) reward that arrived with this obs
    is_first: torch.Tensor  # (T, B) 1.0 at episode starts
    condition: torch.Tensor  # (T, B, 3) sensory action in effect, or (T, B, 3) camera state
    reward_mask: torch.Tensor | None = None
    """(T, B) 1.0 where `reward` is a real transition's reward, 0.0 at true episode starts. It is kept
    apart from is_first because the replay forces is_first at the start of every sampled window (the
    RSSM restarts there) while that row's reward is still real. None: 1 - is_first (hand-built batches)."""

    def reward_weights(self) -> torch.Tensor:
        """The reward loss's per-row weights (see reward_mask)."""
        return (1.0 - self.is_first.float()) if self.reward_mask is None else self.reward_mask.float()


@dataclass
class Transitions:
    """A batch of n-step transitions of stacked frames (SequenceReplay.sample_transitions)."""

    frames: np.ndarray
    """(history + nstep, B, C, H, W) uint8 window rows, frames before an episode start replaced by its first."""
    rows: np.ndarray
    """(history + nstep, B) the replay rows of the window (for per-row columns: camera, condition)."""
    history: int
    """Frames per state."""
    action: np.ndarray
    """(B, A) a_t."""
    reward: np.ndarray
    """(B,) R_t = sum_{i<n} gamma^i r_{t+i}."""
    discount: np.ndarray
    """(B,) gamma^n: the weight of the bootstrap value of s_{t+n}."""
    weight: np.ndarray
    """(B,) 1 for a transition inside one episode, 0 for a window that crosses an episode start."""

    def stack(self, k: int) -> np.ndarray:
        """s_{t+k}: (B, history * C, H, W), its frames oldest first on the channel axis."""
        return np.concatenate(list(self.frames[k: k + self.history]), axis=1)

    def row(self, k: int) -> np.ndarray:
        """(B,) the replay row of s_{t+k}'s newest frame."""
        return self.rows[k + self.history - 1]


_CHUNK = re.compile(r"chunk_(\d{10})_(\d{10})\.npz$")


class ReplayMemoryError(MemoryError):
    """The replay will not fit in this machine's available memory."""


def chunk_files(directory: str | Path) -> list[tuple[int, int, Path]]:
    """(first row, end row, path) of each replay chunk in `directory`, in row order."""
    out = []
    for path in sorted(Path(directory).glob("chunk_*.npz")):
        m = _CHUNK.search(path.name)
        out.append((int(m.group(1)), int(m.group(2)), path))
    return out


def _format_gib(n: float) -> str:
    return f"{n / 2**30:.2f} GiB"


class SequenceReplay:
    """A ring buffer of agent steps with uniform sequence sampling."""

    compress_chunks = True
    """flush() deflates its chunks (False: np.savez's uncompressed chunks, as run directories before had)."""

    def __init__(self, capacity: int, pixel_shape: tuple[int, ...], action_dim: int, *, verbose: bool = True,
                 memory_fraction: float = 0.8):
        need = capacity * self.bytes_per_row(pixel_shape, action_dim)
        available = psutil.virtual_memory().available
        if verbose:
            print(f"[replay] {capacity:,} steps x {pixel_shape} uint8: projected {_format_gib(need)} "
                  f"(available {_format_gib(available)})", flush=True)
        if need > memory_fraction * available:
            raise ReplayMemoryError(
                f"replay of {capacity:,} steps needs {_format_gib(need)} but only {_format_gib(available)} is available; "
                f"lower replay_capacity (e.g. replay_capacity={int(memory_fraction * available // (need / capacity)):,})")
        self.capacity = capacity
        self.pixels = np.zeros((capacity, *pixel_shape), np.uint8)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros((capacity,), np.float32)
        self.is_first = np.zeros((capacity,), np.float32)
        self.condition = np.zeros((capacity, 3), np.float32)
        self.camera = np.zeros((capacity, 3), np.float32)
        self.total = 0  # rows ever added
        self.flushed = 0  # rows already written to disk

    @staticmethod
    def bytes_per_row(pixel_shape: tuple[int, ...], action_dim: int) -> int:
        """Memory one stored agent step takes."""
        return int(np.prod(pixel_shape)) + 4 * (action_dim + 2 + 3 + 3)

    @property
    def size(self) -> int:
        return min(self.total, self.capacity)

    def add(self, pixels: np.ndarray, action: np.ndarray, reward: float, is_first: bool, condition: np.ndarray,
            camera: np.ndarray) -> None:
        """Append one agent step (see the module docstring for what each field holds)."""
        i = self.total % self.capacity
        self.pixels[i] = pixels
        self.action[i] = action
        self.reward[i] = reward
        self.is_first[i] = float(is_first)
        self.condition[i] = condition
        self.camera[i] = camera
        self.total += 1

    def sample_indices(self, batch: int, length: int, rng: np.random.Generator) -> np.ndarray:
        """(length, batch) row indices of `batch` windows of consecutive rows, drawn uniformly."""
        if self.size < length:
            raise ValueError(f"replay holds {self.size} steps, fewer than the sequence length {length}")
        # Valid starts are those whose window does not run over the write position.
        oldest = self.total - self.size
        starts = oldest + rng.integers(0, self.size - length + 1, size=batch)
        return (starts[None, :] + np.arange(length)[:, None]) % self.capacity  # (T, B)

    def sample(self, batch: int, length: int, rng: np.random.Generator, device: torch.device | str = "cpu") -> Batch:
        """`batch` sequences of `length` consecutive rows, time-major, as tensors on `device`."""
        idx = self.sample_indices(batch, length, rng)
        true_first = self.is_first[idx]
        first = true_first.copy()
        first[0] = 1.0  # every sequence starts from a fresh state; its reward stays a real target
        return Batch(
            pixels=torch.as_tensor(self.pixels[idx]).to(device),
            action=torch.as_tensor(self.action[idx]).to(device),
            reward=torch.as_tensor(self.reward[idx]).to(device),
            is_first=torch.as_tensor(first).to(device),
            condition=torch.as_tensor(self.condition[idx]).to(device),
            reward_mask=torch.as_tensor(1.0 - true_first).to(device),
        )

    def sample_transitions(self, batch: int, history: int, rng: np.random.Generator, nstep: int = 1,
                           gamma: float = 1.0) -> Transitions:
        """`batch` n-step transitions (s_t, a_t, R_t, s_{t+n}) of model-free agents, from uniformly drawn
        windows of history + nstep consecutive rows (sample_indices).

        Row j of a window holds o, the action that led to it and the reward that came with it, so
        with H = history: s_t is rows 0..H-1 (o_t in row H-1), a_t is row H's action, the return is
        R_t = sum_{i<n} gamma^i r[H + i], and s_{t+k} is rows k..k+H-1 (Transitions.stack(k)).
        Frames before an episode start show that episode's first frame. A window that reaches into
        another episode between a_t and s_{t+n} (an episode start in rows H..H+n-1) is no
        transition: weight 0 (DrQ-v2 samples only windows inside one episode,
        replay_buffer.py:150). Time limits are not terminals: the discount is gamma^n everywhere.
        """
        L = history + nstep
        idx = self.sample_indices(batch, L, rng)
        frames = self.pixels[idx]  # (L, B, C, H, W)
        first = self.is_first[idx]
        for i in range(1, L):  # frames before an episode's first frame show that first frame
            starts = first[i] > 0
            if starts.any():
                frames[:i, starts] = frames[i, starts][None]
        reward = np.zeros(batch, np.float32)
        for i in range(nstep):
            reward += np.float32(gamma**i) * self.reward[idx[history + i]]
        weight = np.prod(1.0 - first[history:], axis=0).astype(np.float32)
        return Transitions(frames, idx, history, self.action[idx[history]], reward,
                           np.full(batch, gamma**nstep, np.float32), weight)

    def last(self, n: int) -> dict[str, np.ndarray]:
        """The newest n rows in order (for diagnostics and tests)."""
        idx = np.arange(self.total - n, self.total) % self.capacity
        return {k: getattr(self, k)[idx].copy() for k in ("pixels", "action", "reward", "is_first", "condition", "camera")}

    def flush(self, directory: str | Path) -> None:
        """Write rows added since the last flush as one chunk file (atomically)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        start = max(self.flushed, self.total - self.capacity)
        if start >= self.total:
            return
        rows = self.last(self.total - start)
        path = directory / f"chunk_{start:010d}_{self.total:010d}.npz"
        atomic_savez(path, compress=self.compress_chunks, **rows)
        self.flushed = self.total

    def load(self, directory: str | Path, rows: int) -> None:
        """Rebuild the replay from chunks up to `rows` added rows; delete later chunks."""
        directory = Path(directory)
        chunks = []
        for start, end, path in chunk_files(directory):
            if end > rows:
                path.unlink()  # written after the checkpoint we resume from
            else:
                chunks.append((start, end, path))
        for path in directory.glob("*.tmp"):
            path.unlink()
        covered = 0
        for start, end, path in chunks:
            if end <= rows - self.capacity:
                covered = end
                continue  # entirely overwritten by newer rows
            with np.load(path) as data:
                block = {k: data[k] for k in data.files}
            skip = max(0, rows - self.capacity - start)
            for j in range(skip, end - start):
                t = start + j
                i = t % self.capacity
                for key, arr in block.items():
                    getattr(self, key)[i] = arr[j]
            covered = end
        if covered != rows:
            raise RuntimeError(f"replay chunks in {directory} cover {covered} rows, the checkpoint expects {rows}")
        self.total = self.flushed = rows

"""`reproduce views`: a PNG grid of every task seen from a few camera poses (cf. appendix Fig. 1-2).

Rows are tasks, columns are (d, az, el) poses around each task's start pose; every panel is
titled with its pose. The frames are exactly what the agent would see at that pose (same
renderer, same look-at rule), taken after the reset of seed 0 and `--settle` zero-action steps.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from harness.envs.camera import RENDER_QUALITIES


def grid_poses(start, bounds) -> list[tuple[str, tuple[float, float, float]]]:
    """Labelled poses for one task: the start pose, then one change of one coordinate each."""
    d, az, el = start
    dmax = bounds[0][1]
    poses = [("start", (d, az, el)), ("closer", (d / 2, az, el)), ("farther", (min(2 * d, dmax), az, el)),
             ("az 0", (d, 0.0, el)), ("az 180", (d, 180.0, el)), ("el -10", (d, az, -10.0)),
             ("el -80", (d, az, -80.0)), ("el +30", (d, az, 30.0))]
    if dmax > 10:  # quadruped's long distance range: also show the far end
        poses.append(("d max", (dmax, az, el)))
    return poses


def render_grid(tasks=None, size: int = 64, quality: str = "paper", settle: int = 0, seed: int = 0):
    """{task: [(label, pose, (3, size, size) uint8 frame), ...]} for every task in `tasks`."""
    from harness.envs import TASKS, make_env

    out = {}
    for name in tasks or list(TASKS):
        env = make_env(name, "active", seed=seed, render_quality=quality, image_size=size)
        try:
            env.reset(seed=seed)
            zero = np.zeros(env.action_space.shape, np.float32)
            for _ in range(settle):
                env.step(zero)
            out[name] = [(label, pose, env.render_view(pose=pose, size=size))
                         for label, pose in grid_poses(env.task.start_pose, env.task.bounds)]
        finally:
            env.close()
    return out


def save_grid(frames: dict, path: str | Path) -> Path:
    """Draw the grid with matplotlib (Agg) and save it as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = max(len(v) for v in frames.values())
    fig, axes = plt.subplots(len(frames), ncol, figsize=(1.55 * ncol, 1.75 * len(frames)), squeeze=False)
    for row, (name, panels) in enumerate(frames.items()):
        for col in range(ncol):
            ax = axes[row][col]
            ax.set_xticks([])
            ax.set_yticks([])
            if col >= len(panels):
                ax.axis("off")
                continue
            label, pose, img = panels[col]
            ax.imshow(img.transpose(1, 2, 0), interpolation="nearest")
            ax.set_title(f"{label}\n({pose[0]:g}, {pose[1]:g}, {pose[2]:g})", fontsize=7)
            if col == 0:
                ax.set_ylabel(name, fontsize=7)
    fig.suptitle("Camera poses (d, azimuth, elevation); look-at per task in docs/envs.md", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """CLI entry point of `reproduce views`."""
    from harness.envs import TASKS

    p = argparse.ArgumentParser(prog="reproduce views", description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="*", default=None, help=f"default: all of {', '.join(TASKS)}")
    p.add_argument("--size", type=int, default=64, help="frame size in pixels (the agent sees 64)")
    p.add_argument("--quality", choices=RENDER_QUALITIES, default="paper")
    p.add_argument("--settle", type=int, default=0, help="zero-action agent steps before rendering")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="paper_figures/views.png")
    args = p.parse_args(argv)
    frames = render_grid(args.tasks, args.size, args.quality, args.settle, args.seed)
    print(f"wrote {save_grid(frames, args.out)}")
    return 0

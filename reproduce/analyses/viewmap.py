"""`reproduce viewmap RUN_DIR`: a trained MOSER run's intrinsic rewards over a grid of fixed camera poses.

The states of the run's latest evaluation episode (eval_states.npz, qpos + qvel after reset and
after each step) are re-rendered from fixed poses: distance x elevation at the run's azimuth and
azimuth x elevation at its distance. Each pose's frames are filtered by the run's world model as
MoserAgent does (is_first and a zero action on the first frame, then the stored motor action
a_{t-1}), and scored per frame with moser.intrinsic's AMIM, NFP and FRM and the run's weighted
r^s. Optionally a MINE estimate of I(image; state) per pose. Writes results/viewmap/<run>.csv,
<run>.json (what was computed, and how) and one heat-map figure per grid. See docs/viewpoints.md.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

GRIDS = ("d_el", "az_el")
TERMS = ("amim", "nfp", "frm", "r_s")
COLUMNS = ["grid", "d", "az", "el", "frames"] + [c for t in TERMS for c in (t, f"{t}_std")]
MINE_COLUMNS = ["mine_nats", "mine_se"]
DEFAULT_DISTANCES = (0.5, 1.0, 2.0, 3.0, 5.0, 8.0)
DEFAULT_ELEVATIONS = (-90.0, -60.0, -30.0, 0.0)
DEFAULT_AZIMUTHS = (0.0, 45.0, 90.0, 135.0, 180.0)
DEFAULT_MINE_STEPS = 300
CHUNK = 128
"""Frames per encoder / decoder batch."""
IMAGE_SIZE = 64
"""The frame size of every run (the trainer builds its envs and world model at the default 64)."""
CONDITION_USED = {"action": "zeros (camera held still)", "pose": "normalised pose", "none": "none"}
"""The decoder condition a camera held at a fixed pose gets, per model.condition."""


class ViewmapError(ValueError):
    """A run directory or an option the viewmap cannot use; the message says why and what to do."""


@dataclass(frozen=True)
class RunData:
    """What the viewmap reads from a run directory."""

    run_dir: Path
    name: str
    cfg: Any  # moser.config.MoserConfig
    wm_state: dict
    states: np.ndarray  # (T+1, nq+nv)
    actions: np.ndarray  # (T, motor+3)
    camera_pose: np.ndarray  # (T, 3): the pose after each step of the episode
    eval_step: int
    episode_seed: int | None = None
    """The env seed of that evaluation episode (None if it could not be recovered)."""
    sensory_replay: dict | None = None
    """The checkpoint's sensory replay state (reproduce/analyses/sensory_replay.py), if it has one."""


# ----------------------------------------------------------------------------- the run directory
def run_name(run_dir: str | Path) -> str:
    """'runs/moser/walker_walk/small/default/seed0' -> 'moser_walker_walk_small_default_seed0'; the
    same for a MOSER run laid out <method>/<task>/<profile>/<variant>/seed<k> under any other root (the
    evidence lanes' /root/moser-evidence), so two runs' maps never share a file; any other directory
    keeps its own name."""
    from harness.rundir import RunDir

    parts = Path(run_dir).resolve().parts
    if "runs" in parts:
        i = len(parts) - 1 - parts[::-1].index("runs")
        if i < len(parts) - 1:
            return "_".join(parts[i + 1:])
    key = RunDir(Path(run_dir).resolve()).layout()
    if key is not None and key.method == "moser":
        return "_".join([key.method, key.task, key.profile, key.variant or "default", f"seed{key.seed}"])
    return parts[-1]


def read_config(run_dir: str | Path):
    """The run's MoserConfig; ViewmapError for a missing directory, a non-run or a non-MOSER run."""
    from harness.config import ConfigError, from_dict
    from harness.rundir import RunDir, RunFileError
    from moser.config import MoserConfig

    rd = RunDir(run_dir)
    if not rd.path.is_dir():
        raise ViewmapError(f"{run_dir} is not a directory; give a run directory made by `reproduce train`")
    path = rd / RunDir.CONFIG
    try:
        data = rd.config()
    except RunFileError as err:
        raise ViewmapError(f"{err}; `reproduce train --run-dir DIR` makes one" if not path.exists() else str(err)) from None
    if "model" not in data or "intrinsic" not in data:
        raise ViewmapError(f"{run_dir} is not a MOSER run: its config has no model/intrinsic groups (a baseline "
                           "without a view-conditional world model and intrinsic rewards); the viewmap needs a "
                           "`reproduce train --method moser` run")
    try:
        return from_dict(data, MoserConfig)
    except ConfigError as err:
        raise ViewmapError(f"{path} does not parse as a MOSER config: {err}") from None


def load_run(run_dir: str | Path) -> RunData:
    """Config, world-model weights and the evaluation states of a MOSER run directory."""
    from harness.checkpoint import CheckpointError, load_agent_state
    from harness.rundir import RunDir

    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    states_path = run_dir / RunDir.EVAL_STATES
    try:
        agent, counters = load_agent_state(run_dir)
    except CheckpointError as err:
        raise ViewmapError(str(err)) from None
    if not states_path.exists():
        raise ViewmapError(
            f"{run_dir} has no eval_states.npz. The trainer writes it at each evaluation (runs trained before it "
            "existed lack it): continue training with the run's `reproduce train` command (for a finished run, "
            "raise total_env_steps, e.g. `total_env_steps=<more>`), so that its next evaluation writes it")
    if "wm" not in agent:
        raise ViewmapError(f"{run_dir / RunDir.CHECKPOINT} holds no world model (state['agent']['wm']); is it a MOSER "
                           "checkpoint?")
    with np.load(states_path, allow_pickle=False) as npz:
        missing = [k for k in ("state", "action", "camera_pose", "step") if k not in npz.files]
        if missing:
            raise ViewmapError(f"{states_path} lacks {missing}; rerun the run's training so an evaluation rewrites it")
        states, actions = np.asarray(npz["state"], np.float64), np.asarray(npz["action"], np.float32)
        camera_pose, step = np.asarray(npz["camera_pose"], np.float64), int(npz["step"])
    if (states.ndim != 2 or actions.ndim != 2 or len(states) != len(actions) + 1
            or camera_pose.shape != (len(actions), 3)):
        raise ViewmapError(f"{states_path}: expected state (T+1, nq+nv), action (T, A), camera_pose (T, 3); got "
                           f"{states.shape}, {actions.shape}, {camera_pose.shape}")
    seed = eval_episode_seed(run_dir, cfg, step, counters.get("evals"))
    sensory = agent.get("sensory") or {}
    return RunData(run_dir, run_name(run_dir), cfg, agent["wm"], states, actions, camera_pose, step, seed,
                   sensory.get("replay"))


def eval_episode_seed(run_dir: Path, cfg, step: int, evals: int | None) -> int | None:
    """The env seed the trainer gave the first episode of the evaluation at env step `step`.

    The evaluation's index is its row in eval.csv (one row per evaluation, the step-0 one first),
    or else the checkpoint's evaluation count minus one. The seed matters beyond qpos/qvel: a reset
    also draws model-level settings (reacher's target position, Jaco's target rotation).
    """
    from harness.rundir import RunDir, RunFileError
    from harness.trainer import episode_seed

    index = None
    try:
        rows = RunDir(run_dir).rows(RunDir.EVAL, numbers=("step",))
    except RunFileError as err:
        raise ViewmapError(str(err)) from None
    if rows is not None and "step" in rows.columns:
        steps = [int(s) for s in rows["step"].dropna()]
        if step in steps:
            index = steps.index(step)
    if index is None and evals:
        index = int(evals) - 1
    return None if index is None else episode_seed(cfg.seed, index * cfg.eval_episodes, evaluation=True)


def load_world_model(run: RunData, device: str = "cpu"):
    """The run's trained world model, in eval mode."""
    import torch

    from harness.envs import get_task
    from moser.world_model import WorldModel

    motor_dim = get_task(run.cfg.task).motor_dim
    if run.actions.shape[1] != motor_dim + 3:
        raise ViewmapError(f"eval_states actions have {run.actions.shape[1]} columns; {run.cfg.task} has "
                           f"{motor_dim} motor + 3 sensory")
    wm = WorldModel(run.cfg.model, motor_dim)
    wm.load_state_dict(run.wm_state)
    return wm.to(torch.device(device)).eval()


# ----------------------------------------------------------------------------- the grid
def centre_pose(run: RunData, centre: str = "mean") -> tuple[float, float, float]:
    """The run's learned pose: the mean of its evaluation episode's poses, or the final one."""
    if centre == "mean":
        return tuple(float(x) for x in run.camera_pose.mean(0))
    if centre == "final":
        return tuple(float(x) for x in run.camera_pose[-1])
    raise ViewmapError(f"--centre must be 'mean' or 'final'; got {centre!r}")


def make_grid(bounds, centre: tuple[float, float, float], distances, elevations, azimuths,
              task: str = "the task") -> list[tuple[str, tuple[float, float, float]]]:
    """[(grid, (d, az, el))]: d x el at the centre's azimuth, then az x el at its distance.

    Every pose must lie inside `bounds` (the task's camera box); the first one outside is refused.
    """
    from harness.envs.tasks import check_pose

    for name, values in (("distances", distances), ("elevations", elevations), ("azimuths", azimuths)):
        if len(values) == 0:
            raise ViewmapError(f"--{name} is empty")
        if len(set(values)) != len(values):
            raise ViewmapError(f"--{name} repeats a value: {list(values)}")
    d0, az0, _ = centre
    poses = [("d_el", (float(d), az0, float(el))) for d in distances for el in elevations]
    poses += [("az_el", (d0, float(az), float(el))) for az in azimuths for el in elevations]
    for grid, pose in poses:
        try:
            check_pose(pose, bounds, f"{grid} pose (d, az, el)")
        except ValueError as err:
            raise ViewmapError(f"{err}; {task}'s camera bounds are d {tuple(bounds[0])}, az {tuple(bounds[1])}, "
                               f"el {tuple(bounds[2])}") from None
    return poses


# ----------------------------------------------------------------------------- frames and filtering
def set_state(env, state: np.ndarray) -> None:
    """Put qpos + qvel into the simulator and recompute positions (so the tracked look-at moves)."""
    physics = env.physics
    nq, nv = physics.model.nq, physics.model.nv
    if state.shape != (nq + nv,):
        raise ViewmapError(f"a stored state has {state.shape[0]} numbers; {env.task.name} has nq + nv = {nq + nv}")
    physics.data.qpos[:] = state[:nq]
    physics.data.qvel[:] = state[nq:]
    physics.forward()


def render_frames(env, states: np.ndarray, pose, size: int = 64) -> np.ndarray:
    """(N, 3, size, size) uint8: each state rendered from the fixed pose (env.render_view)."""
    frames = np.empty((len(states), 3, size, size), np.uint8)
    for i, s in enumerate(states):
        set_state(env, s)
        frames[i] = env.render_view(pose=tuple(pose), size=size)
    return frames


def reset_like_episode(env, run: RunData) -> bool:
    """Reset `env` with the evaluation episode's seed; True if its reset state is the stored one.

    A match shows that whatever the reset drew beside qpos/qvel (reacher's target, Jaco's target
    rotation) is the episode's too. A mismatch is reported, not fatal: the map is still computed.
    """
    _, info = env.reset(seed=run.episode_seed) if run.episode_seed is not None else env.reset()
    ok = bool(np.allclose(info["state"], run.states[0], rtol=0, atol=1e-9))
    if not ok:
        print(f"reproduce viewmap: warning: the env's reset state (episode seed {run.episode_seed}) differs from "
              "eval_states' first state, so the episode's seed was not recovered; settings a reset draws beside "
              "qpos/qvel (reacher's target, Jaco's target rotation) may differ from the episode's", file=sys.stderr)
    return ok


def filter_actions(actions: np.ndarray, motor_dim: int, n: int) -> np.ndarray:
    """The motor action each of the first n frames is filtered with: 0 for the reset frame, then a_{t-1}."""
    out = np.zeros((n, motor_dim), np.float32)
    out[1:] = actions[: n - 1, :motor_dim]
    return out


def view_condition(condition: str, pose, bounds, start_pose, n: int):
    """(n, 3) decoder condition for a camera held at `pose`, or None (model.condition='none').

    'action': the view change applied, which is 0 for a camera that never moves (the agent also
    starts every episode with 0); 'pose': the pose min-max normalised with the run's bounds,
    clipped to [0, 1] (as obs['camera']).
    """
    import torch

    from harness.envs.camera import SensoryCamera

    if condition == "none":
        return None
    if condition == "action":
        return torch.zeros(n, 3)
    if condition == "pose":
        cam = SensoryCamera(start_pose, bounds)
        return torch.as_tensor(cam.normalise(pose)).expand(n, 3).clone()
    raise ViewmapError(f"unknown model.condition {condition!r}")


def filter_sequence(wm, pixels, motor_actions, generator=None, samples: int = 1) -> dict:
    """Filter one pose's frames as MoserAgent._filter does, one obs_step per frame.

    pixels (N, C, H, W) uint8, motor_actions (N, A) (row t is a_{t-1}; row 0 is ignored: the first
    frame is is_first with a zero action). Encodes in batches, then obs_step frame by frame with
    posterior samples from `generator`; `samples` > 1 filters that many independent sample paths
    side by side (a batch of `samples`; with 1 it is exactly the agent's batch-1 filter).
    Returns post_logits, prior_logits (N, M, S, K) and feat (N, M, F), M = samples.
    """
    import torch

    with torch.no_grad():
        device = next(wm.parameters()).device
        pix = torch.as_tensor(pixels, device=device)
        embed = torch.cat([wm.encoder(pix[i:i + CHUNK]) for i in range(0, len(pix), CHUNK)])
        act = torch.as_tensor(np.asarray(motor_actions, np.float32), device=device)
        m = int(samples)
        state = wm.rssm.initial(m, device)
        posts, priors, feats = [], [], []
        for t in range(len(pix)):
            first = torch.full((m,), 1.0 if t == 0 else 0.0, device=device)
            a = (torch.zeros_like(act[t]) if t == 0 else act[t]).expand(m, -1)
            post, prior = wm.rssm.obs_step(state, a, embed[t].expand(m, -1), first, generator=generator)
            state = post
            posts.append(post["logits"])
            priors.append(prior["logits"])
            feats.append(wm.rssm.feat(post))
        return {"post_logits": torch.stack(posts), "prior_logits": torch.stack(priors), "feat": torch.stack(feats)}


def score_frames(wm, seq: dict, condition, pixels, icfg) -> dict:
    """Per-frame AMIM, NFP, FRM and r^s (numpy (N,) each) of a filtered sequence.

    Each frame is scored as a block of its M sample paths (M = 1: the agent's one sample), so each
    value is the mean over the samples. AMIM and FRM are moser.intrinsic's amim_reward /
    frm_reward on each frame. NFP per frame is world_model.image_log_prob (the function nfp_reward
    averages), decoded in batches; a check on every batch's first frames makes sure nfp_reward
    still is that average. r^s = amim * AMIM + nfp * NFP + frm * FRM with the run's weights, per
    frame (a term with weight 0 is still reported but adds nothing).
    """
    import torch

    from moser.intrinsic import amim_reward, frm_reward, nfp_reward

    with torch.no_grad():
        post, prior, feat = seq["post_logits"], seq["prior_logits"], seq["feat"]
        n, m = feat.shape[:2]
        pix = torch.as_tensor(pixels, device=feat.device)
        amim = torch.stack([amim_reward(post[i], prior[i], icfg.amim_form) for i in range(n)])
        frm = torch.stack([frm_reward(wm, feat[i]) for i in range(n)])
        nfp, chunk = [], max(1, CHUNK // m)
        for i in range(0, n, chunk):
            f = feat[i:i + chunk]
            p = pix[i:i + chunk].unsqueeze(1).expand(-1, m, *pix.shape[1:])
            c = None if condition is None else condition[i:i + chunk].to(feat.device).unsqueeze(1).expand(-1, m, -1)
            values = wm.image_log_prob(f, c, p)  # (chunk, M)
            k = min(4, len(values))
            ref = nfp_reward(wm, f[:k], None if c is None else c[:k], p[:k])
            if not torch.allclose(values[:k].mean(), ref, rtol=1e-4, atol=1e-2):
                raise RuntimeError("moser.intrinsic.nfp_reward is no longer the frame mean of image_log_prob; "
                                   "update reproduce/analyses/viewmap.py's per-frame NFP")
            nfp.append(values.mean(1))
        out = {"amim": amim, "nfp": torch.cat(nfp), "frm": frm}
        out = {k: v.double().cpu().numpy() for k, v in out.items()}
    out["r_s"] = icfg.amim * out["amim"] + icfg.nfp * out["nfp"] + icfg.frm * out["frm"]
    return out


def mine_config(steps: int, seed: int, device: str):
    """MineConfig defaults, but `steps` gradient steps (evaluated every min(100, steps))."""
    from harness.mine import MineConfig

    return MineConfig(steps=steps, eval_every=min(100, steps), seed=seed, device=device)


# ----------------------------------------------------------------------------- the map
def compute_viewmap(run: RunData, distances=DEFAULT_DISTANCES, elevations=DEFAULT_ELEVATIONS,
                    azimuths=DEFAULT_AZIMUTHS, steps: int | None = None, centre: str = "mean", mine: bool = False,
                    mine_steps: int = DEFAULT_MINE_STEPS, seed: int = 0, device: str = "cpu", samples: int = 1, wm=None,
                    progress: Callable[[str], None] | None = print,
                    thumbs: dict | None = None) -> tuple[list[dict], dict]:
    """One row per pose (COLUMNS, plus MINE_COLUMNS with `mine`) and the metadata of the map.

    `wm` replaces the run's world model (tests use a hand-made one). A `thumbs` dict receives
    {(grid, d, az, el): the (3, H, W) uint8 frame of the middle state} for the frames figure.
    """
    import torch

    from harness.envs import get_task, make_env

    cfg = run.cfg
    task = get_task(cfg.task)
    n_states = len(run.states)
    n = n_states if steps is None else int(steps)
    if not 1 <= n <= n_states:
        raise ViewmapError(f"--steps must be in [1, {n_states}] (the episode has {n_states} states: reset + "
                           f"{n_states - 1} steps); got {steps}")
    if samples < 1:
        raise ViewmapError(f"--samples must be >= 1; got {samples}")
    if mine and n < 20:
        raise ViewmapError(f"--mine needs at least 20 frames per pose (MINE's minimum); --steps is {n}")
    centre_p = centre_pose(run, centre)
    poses = make_grid(task.bounds, centre_p, distances, elevations, azimuths, cfg.task)
    if wm is None:
        wm = load_world_model(run, device)
    wm_device = str(next(wm.parameters()).device)
    image_size = IMAGE_SIZE
    env = make_env(cfg.task, "active", seed=cfg.seed + 10_000, render_quality=cfg.render_quality,
                   image_size=image_size, sensor_every=cfg.sensor_every, sensor_scale=cfg.sensor_scale,
                   out_of_bounds=cfg.out_of_bounds, camera_pose=cfg.camera.pose, d_min=cfg.camera.d_min)
    states = run.states[:n]
    motor = filter_actions(run.actions, task.motor_dim, n)
    rows: list[dict] = []
    t0 = time.time()
    try:
        reset_matches = reset_like_episode(env, run)
        for i, (grid, pose) in enumerate(poses):
            frames = render_frames(env, states, pose, image_size)
            if thumbs is not None:
                thumbs[(grid, *map(float, pose))] = frames[len(frames) // 2]
            gen = torch.Generator(device=wm_device).manual_seed(int(seed))  # the same draws at every pose
            seq = filter_sequence(wm, frames, motor, gen, samples)
            cond = view_condition(cfg.model.condition, pose, env.task.bounds, env.task.start_pose, n)
            terms = score_frames(wm, seq, cond, frames, cfg.intrinsic)
            row: dict[str, Any] = {"grid": grid, "d": pose[0], "az": pose[1], "el": pose[2], "frames": n}
            for key in TERMS:
                row[key] = float(np.mean(terms[key]))
                row[f"{key}_std"] = float(np.std(terms[key]))
            if mine:
                from harness.mine import estimate_mi

                res = estimate_mi(frames, states, config=mine_config(mine_steps, seed, device))
                row["mine_nats"], row["mine_se"] = float(res.mi), float(res.mi_std)
            rows.append(row)
            if progress is not None:
                extra = f" | MINE {row['mine_nats']:.3f} nats" if mine else ""
                progress(f"[viewmap] {i + 1:>3}/{len(poses)} {grid} d {pose[0]:.3g} az {pose[1]:.4g} "
                         f"el {pose[2]:.4g}: AMIM {row['amim']:.4g} NFP {row['nfp']:.6g} FRM {row['frm']:.4g} "
                         f"r_s {row['r_s']:.6g}{extra} ({time.time() - t0:.0f} s)")
    finally:
        env.close()
    meta = {
        "run_dir": str(run.run_dir), "run": run.name, "task": cfg.task, "eval_step": run.eval_step,
        "frames": n, "episode_states": n_states, "centre": centre, "centre_pose": list(centre_p),
        "distances": list(map(float, distances)), "elevations": list(map(float, elevations)),
        "azimuths": list(map(float, azimuths)), "bounds": [list(b) for b in task.bounds],
        "condition": cfg.model.condition, "condition_used": CONDITION_USED[cfg.model.condition],
        "amim_form": cfg.intrinsic.amim_form,
        "weights": {"amim": cfg.intrinsic.amim, "nfp": cfg.intrinsic.nfp, "frm": cfg.intrinsic.frm},
        "intrinsic_source": cfg.intrinsic.source, "render_quality": cfg.render_quality, "image_size": image_size,
        "episode_seed": run.episode_seed, "reset_matches_episode": reset_matches,
        "seed": int(seed), "samples": int(samples), "device": wm_device, "start_pose": list(env.task.start_pose),
        "mine": dataclasses.asdict(mine_config(mine_steps, seed, device)) if mine else None,
        "columns": COLUMNS + (MINE_COLUMNS if mine else []), "wall_s": time.time() - t0,
        "spearman_vs_mine": rank_agreement(rows) if mine else None,
        "sensory_replay": replay_structure(run),
    }
    return rows, meta


def replay_structure(run: RunData) -> dict | None:
    """reproduce.analyses.sensory_replay.reward_structure of the run's sensory replay (None without one)."""
    from harness.envs import get_task
    from reproduce.analyses.sensory_replay import reward_structure

    if run.sensory_replay is None:
        return None
    k = run.cfg.sensor_every or get_task(run.cfg.task).sensor_every
    return reward_structure(run.sensory_replay, math.ceil(get_task(run.cfg.task).episode_steps / k))


def rank_agreement(rows: list[dict]) -> dict[str, float] | None:
    """Spearman's rho, over the poses, between each term and MINE's I(image; state).

    Ranks are averaged over ties; a pose that appears in both grids counts once. rho = 1: the
    term orders the poses as MINE does; -1: in reverse. None with fewer than 3 distinct poses.
    """
    from scipy.stats import spearmanr

    unique = list({(r["d"], r["az"], r["el"]): r for r in rows}.values())
    if len(unique) < 3:
        return None
    mine = [r["mine_nats"] for r in unique]
    rho = {}
    for t in TERMS:
        values = [r[t] for r in unique]
        constant = len(set(values)) == 1 or len(set(mine)) == 1  # rho undefined (nan, without scipy's warning)
        rho[t] = float("nan") if constant else float(spearmanr(values, mine).statistic)
    return rho


def write_outputs(rows: list[dict], meta: dict, out_dir: str | Path) -> tuple[Path, Path]:
    """<out>/<run>.csv (one row per pose) and <out>/<run>.json (the metadata)."""
    from harness.rundir import atomic_write_bytes, atomic_write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    columns = meta["columns"]
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.8g}" if isinstance(v, float) else v) for k, v in row.items()})
    csv_path, json_path = out_dir / f"{meta['run']}.csv", out_dir / f"{meta['run']}.json"
    atomic_write_bytes(csv_path, buf.getvalue().encode())
    atomic_write_json(json_path, meta)
    return csv_path, json_path


# ----------------------------------------------------------------------------- CLI
LIST_OPTIONS = ("--distances", "--elevations", "--azimuths")


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip() != "")
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"values must be finite, got {text!r}")
    return values


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce viewmap", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="a MOSER run directory (config.json, checkpoint.pt, eval_states.npz)")
    p.add_argument("--distances", type=_floats, default=DEFAULT_DISTANCES,
                   help="distances of the d x el grid (default 0.5,1,2,3,5,8)")
    p.add_argument("--elevations", type=_floats, default=DEFAULT_ELEVATIONS,
                   help="elevations (degrees) of both grids (default -90,-60,-30,0)")
    p.add_argument("--azimuths", type=_floats, default=DEFAULT_AZIMUTHS,
                   help="azimuths (degrees) of the az x el grid (default 0,45,90,135,180)")
    p.add_argument("--steps", type=int, default=None,
                   help="the episode's first N states (default all: reset + T steps)")
    p.add_argument("--centre", choices=("mean", "final"), default="mean",
                   help="the run's azimuth / distance: mean of its evaluation poses (default) or the final pose")
    p.add_argument("--mine", action="store_true", help="add a MINE estimate of I(image; state) per pose (slow)")
    p.add_argument("--mine-steps", type=int, default=DEFAULT_MINE_STEPS,
                   help=f"MINE gradient steps per pose (default {DEFAULT_MINE_STEPS}; MineConfig's other defaults)")
    p.add_argument("--seed", type=int, default=0, help="seed of the posterior samples (and of MINE)")
    p.add_argument("--samples", type=int, default=1,
                   help="posterior sample paths per pose, averaged (default 1: the agent's single sample)")
    p.add_argument("--device", default="cpu", help="torch device of the world model and MINE (default cpu)")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: the run's threads, or torch's)")
    p.add_argument("--out", default="results/viewmap", help="folder of <run>.csv and <run>.json")
    p.add_argument("--figures", default="paper_figures", help="folder of viewmap_<run>_<grid>.png")
    p.add_argument("--no-figures", action="store_true", help="write the CSV only")
    return p


def _join_negative_lists(argv: list[str]) -> list[str]:
    """'--elevations -90,-60' -> '--elevations=-90,-60' (argparse reads '-90,-60' as an option)."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in LIST_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") and len(argv[i + 1]) > 1 \
                and (argv[i + 1][1].isdigit() or argv[i + 1][1] == "."):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(_join_negative_lists(list(sys.argv[1:] if argv is None else argv)))
    if args.mine_steps < 1:
        print("reproduce viewmap: --mine-steps must be >= 1", file=sys.stderr)
        return 2
    try:
        # Cheap checks first: the run directory and the grid, before torch loads a checkpoint.
        cfg = read_config(args.run_dir)
        from harness.envs.tasks import get_task

        bounds = get_task(cfg.task).bounds
        probe = ((bounds[0][0] + bounds[0][1]) / 2, (bounds[1][0] + bounds[1][1]) / 2, 0.0)
        make_grid(bounds, probe, args.distances, args.elevations, args.azimuths, cfg.task)
        from reproduce.results.collect import check_writable

        check_writable(args.out, "--out")  # before minutes of grid work, not after
        if not args.no_figures:
            check_writable(args.figures, "--figures")
        import torch

        threads = args.threads or cfg.threads
        if threads:
            torch.set_num_threads(threads)
        run = load_run(args.run_dir)
        if cfg.intrinsic.source == "env":
            print("reproduce viewmap: note: this run's sensory reward was the env reward (intrinsic.source=env); "
                  "r_s is the intrinsic combination it did not train on", file=sys.stderr)
        thumbs: dict = {}
        rows, meta = compute_viewmap(run, args.distances, args.elevations, args.azimuths, args.steps, args.centre,
                                     args.mine, args.mine_steps, args.seed, args.device, args.samples, thumbs=thumbs)
    except (ViewmapError, ValueError) as err:
        print(f"reproduce viewmap: {err}", file=sys.stderr)
        return 2
    csv_path, json_path = write_outputs(rows, meta, args.out)
    print(f"[viewmap] {len(rows)} poses x {meta['frames']} frames in {meta['wall_s']:.0f} s -> {csv_path} "
          f"({json_path.name})")
    if meta["sensory_replay"]:
        from reproduce.analyses.sensory_replay import describe

        print(f"[viewmap] {describe(meta['sensory_replay'])}")
    if meta["spearman_vs_mine"]:
        print("[viewmap] Spearman rho with MINE's I(image; state) over the poses: "
              + ", ".join(f"{t} {rho:+.2f}" for t, rho in meta["spearman_vs_mine"].items()))
    if not args.no_figures:
        from reproduce.figures.viewmap import plot_frames, plot_viewmap

        for path in [*plot_viewmap(csv_path, meta, run.camera_pose, args.figures),
                     plot_frames(thumbs, meta, args.figures)]:
            print(f"[viewmap] figure {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

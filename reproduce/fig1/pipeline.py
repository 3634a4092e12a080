"""Fig. 1 (appendix D.1): test return against I(image; state) for six Walker2d viewpoints.

    reproduce fig1 --profile smoke            # whole pipeline, < 2 min on a CPU
    reproduce fig1 --profile small            # shows the trend, ~30-40 min on 2 CPU cores
    reproduce fig1 --profile paper --seeds 4  # GPU; see docs/fig1.md for what it trains
    reproduce fig1 --stage plot               # figure from results/fig1.csv only

Per (viewpoint, seed) run: a pixel student is distilled from a cached state-based SAC teacher
by DAgger from that viewpoint's 64x64 images (reproduce/fig1/policy.py), tested alone, and the
(image, true state) pairs of its test episodes go to MINE (harness.mine, conv statistics network).
Each run lives in <out>/fig1/<profile>/runs/<viewpoint>_seed<k>/, resumes from its last finished
stage, and is skipped once its result.json exists, so a sweep runner can shard the list that
``plan`` returns. <out>/fig1.csv (tidy, every profile) is rebuilt from the result files, and the
figure is drawn from that CSV alone (no torch import on that path).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

from reproduce.fig1.walker import VIEWPOINTS, VIEWPOINTS_BY_NAME

Log = Callable[[str], None]

CSV_FIELDS = [
    "profile", "viewpoint", "distance", "azimuth", "elevation", "trackbodyid", "seed",
    "return", "return_std", "n_episodes", "mean_episode_length", "mi", "mi_std", "mi_train", "mi_unit", "mi_state",
    "n_samples", "mine_best_step", "teacher_return", "student_frames",
    "wall_s", "wall_dagger_s", "wall_rollout_s", "wall_mine_s", "device",
]


def _log(msg: str) -> None:
    print(msg, flush=True)


# ----------------------------------------------------------------------------- profiles
@dataclass(frozen=True)
class Fig1Profile:
    """Everything one Fig. 1 sweep needs; the presets below are data."""

    name: str
    """Preset name; part of the run-directory path."""
    teacher: Any
    """TeacherConfig of the state-based SAC teacher (shared by every viewpoint and seed)."""
    student: Any
    """StudentConfig of the DAgger pixel student."""
    mine: Any
    """MineConfig of the conv MINE fit (its seed is replaced by the run's seed)."""
    test_episodes: int
    """Test episodes of the student alone; their mean return is the figure's y value."""
    mi_min_samples: int
    """More student episodes are rolled (up to ``mi_max_episodes``) until MINE has this many pairs."""
    mi_max_episodes: int
    """Cap on test episodes when topping up MINE's data."""
    fast_render: bool
    """Shadows and reflections off (~8x cheaper on CPU); the paper preset keeps the default look."""
    mi_state: str = "proprio"
    """S of I(O; S): 'proprio' = the 17-d proprioceptive state (qpos without rootx, qvel);
    'states' = qpos + qvel (18-d). rootx shows only through the floor's checker phase, which
    says nothing about control, yet MINE can match images to states by it."""
    seeds: int = 1
    """Default number of seeds (``--seeds`` overrides)."""
    description: str = ""
    """One line for ``--help`` and the docs."""

    def __post_init__(self) -> None:
        if self.mi_state not in ("proprio", "states"):
            raise ValueError(f"mi_state must be 'proprio' or 'states', got {self.mi_state!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _profiles() -> dict[str, Fig1Profile]:
    from harness.mine import MineConfig
    from reproduce.fig1.policy import StudentConfig, TeacherConfig

    return {
        "smoke": Fig1Profile(
            name="smoke",
            teacher=TeacherConfig(total_steps=600, start_steps=300, batch_size=64, hidden=64, checkpoint_every=300,
                                  eval_episodes=1),
            student=StudentConfig(iterations=2, steps_per_iteration=60, grad_steps_per_iteration=10, batch_size=16,
                                  max_episode_steps=100),
            mine=MineConfig(steps=40, batch_size=32, lr=3e-4, eval_every=20, bootstrap=50, eval_permutations=4,
                            t_bound=5.0),
            test_episodes=1, mi_min_samples=100, mi_max_episodes=5, fast_render=True,
            description="every stage end to end in about a minute on a CPU; nothing is expected to learn"),
        "small": Fig1Profile(
            name="small",
            teacher=TeacherConfig(),
            student=StudentConfig(),
            mine=MineConfig(steps=1500, batch_size=128, lr=3e-4, eval_every=100, weight_decay=1e-4, t_bound=5.0),
            test_episodes=5, mi_min_samples=8000, mi_max_episodes=60, fast_render=True,
            description="100k-step SAC teacher, 8k-frame DAgger students, 1.5k MINE steps: shows the trend on a CPU"),
        "paper": Fig1Profile(
            name="paper",
            teacher=TeacherConfig(total_steps=1_000_000, start_steps=10_000, batch_size=256, hidden=256,
                                  checkpoint_every=50_000, eval_episodes=10),
            student=StudentConfig(iterations=20, steps_per_iteration=10_000, grad_steps_per_iteration=5_000,
                                  batch_size=256),
            mine=MineConfig(steps=20_000, batch_size=256, lr=2e-4, eval_every=500, weight_decay=1e-4, t_bound=5.0),
            test_episodes=20, mi_min_samples=20_000, mi_max_episodes=40, fast_render=False,
            description="1M-step teacher, 200k-frame DAgger students, 20 test trajectories of up to 1000 steps (GPU)"),
    }


PROFILE_NAMES = ("smoke", "small", "paper")


def get_profile(name: str) -> Fig1Profile:
    """The named preset; ValueError for an unknown name."""
    profiles = _profiles()
    if name not in profiles:
        raise ValueError(f"unknown fig1 profile {name!r}; choose one of {', '.join(profiles)}")
    return profiles[name]


# ----------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Fig1Run:
    """One (viewpoint, seed) run: the unit a sweep shards, resumes and skips."""

    profile: str
    """Preset name."""
    viewpoint: str
    """Name in reproduce.fig1.walker.VIEWPOINTS."""
    seed: int
    """Seed of the student, its episodes and MINE."""

    def run_dir(self, out: Path) -> Path:
        return Path(out) / "fig1" / self.profile / "runs" / f"{self.viewpoint}_seed{self.seed}"


def plan(profile: str, seeds: int, viewpoints: list[str] | None = None) -> list[Fig1Run]:
    """Every run of a sweep, viewpoint-major."""
    names = viewpoints or [v.name for v in VIEWPOINTS]
    for n in names:
        if n not in VIEWPOINTS_BY_NAME:
            raise ValueError(f"unknown viewpoint {n!r}; known: {', '.join(VIEWPOINTS_BY_NAME)}")
    return [Fig1Run(profile, n, s) for n in names for s in range(seeds)]


def teacher_dir(out: Path, profile: str) -> Path:
    return Path(out) / "fig1" / profile / "teacher"


def ensure_teacher(prof: Fig1Profile, out: Path, log: Log = _log):
    """Train the profile's teacher once (file lock: parallel shards wait for one trainer)."""
    from reproduce.fig1.policy import train_teacher

    d = teacher_dir(out, prof.name)
    d.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # no flock (Windows): shards must not start the teacher concurrently
        return train_teacher(prof.teacher, d, log=log)
    with open(d / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            return train_teacher(prof.teacher, d, log=log)
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _timings(run_dir: Path) -> dict[str, float]:
    p = run_dir / "timings.json"
    return json.loads(p.read_text()) if p.exists() else {}


def _add_timing(run_dir: Path, key: str, seconds: float) -> None:
    from harness.rundir import atomic_write_json

    t = _timings(run_dir)
    t[key] = t.get(key, 0.0) + seconds
    atomic_write_json(run_dir / "timings.json", t)


def run_one(run: Fig1Run, out: Path, *, keep_data: bool = False, log: Log = _log) -> dict[str, Any]:
    """Do (or resume, or skip) one run; returns its CSV row."""
    rd = run.run_dir(out)
    res_path = rd / "result.json"
    prof = get_profile(run.profile)
    vp = VIEWPOINTS_BY_NAME[run.viewpoint]
    config = {"run": asdict(run), "viewpoint": asdict(vp), "profile": json.loads(json.dumps(prof.to_dict()))}
    from harness.rundir import RunDir

    unit = RunDir(rd, done_file="result.json").create()
    cfg_path = unit / RunDir.CONFIG
    saved = unit.config(missing_ok=True)  # RunFileError (a ValueError naming the file) when unreadable
    if saved is not None and saved != config:
        raise ValueError(f"{rd} holds a run with another config (the preset or viewpoint changed); "
                         f"delete that folder or pass another --out")
    if unit.is_done():
        log(f"fig1 {run.viewpoint} seed {run.seed}: done, skipped")
        return json.loads(res_path.read_text())

    import numpy as np

    from harness.mine import estimate_mi
    from harness.rundir import atomic_write_json
    from reproduce.fig1.policy import rollout_student, train_student

    if not cfg_path.exists():
        atomic_write_json(cfg_path, config)
    teacher = ensure_teacher(prof, out, log)
    teacher_meta = json.loads((teacher_dir(out, prof.name) / "teacher.json").read_text())

    t0 = time.perf_counter()
    log(f"fig1 {run.viewpoint} seed {run.seed}: DAgger student ({prof.student.iterations} rounds)")
    student = train_student(prof.student, teacher, vp, rd, run.seed, fast_render=prof.fast_render, log=log)
    _add_timing(rd, "dagger", time.perf_counter() - t0)  # a resumed run adds only what it redid

    roll_path = rd / "rollouts.npz"
    if roll_path.exists():
        with np.load(roll_path) as z:
            roll = {k: z[k] for k in z.files}
    else:
        t0 = time.perf_counter()
        log(f"fig1 {run.viewpoint} seed {run.seed}: test episodes")
        student.eval()
        roll = rollout_student(student, vp, episodes=prof.test_episodes, min_samples=prof.mi_min_samples,
                               max_episodes=prof.mi_max_episodes, seed=run.seed,
                               frame_stack=prof.student.frame_stack,
                               max_episode_steps=prof.student.max_episode_steps, fast_render=prof.fast_render)
        tmp = rd / "rollouts.tmp.npz"
        np.savez(tmp, **roll)
        os.replace(tmp, roll_path)
        _add_timing(rd, "rollout", time.perf_counter() - t0)
    rets = roll["returns"]
    log(f"fig1 {run.viewpoint} seed {run.seed}: return {rets.mean():.1f} +- {rets.std():.1f} over {len(rets)} "
        f"episodes; MINE on {len(roll['images'])} (image, state) pairs")

    t0 = time.perf_counter()
    mres = estimate_mi(roll["images"], roll[prof.mi_state], config=dataclasses.replace(prof.mine, seed=run.seed),
                       progress=log if prof.mine.steps >= 500 else None)
    _add_timing(rd, "mine", time.perf_counter() - t0)
    tm = _timings(rd)
    row = {
        "profile": run.profile, "viewpoint": vp.name, "distance": vp.distance, "azimuth": vp.azimuth,
        "elevation": vp.elevation, "trackbodyid": vp.trackbodyid, "seed": run.seed,
        "return": float(rets.mean()), "return_std": float(rets.std()), "n_episodes": int(len(rets)),
        "mean_episode_length": float(roll["lengths"].mean()), "mi": mres.mi, "mi_std": mres.mi_std,
        "mi_train": mres.mi_train, "mi_unit": "nats", "mi_state": prof.mi_state,
        "n_samples": int(len(roll["images"])),
        "mine_best_step": mres.best_step, "teacher_return": float(np.mean(teacher_meta["eval_returns"])),
        "student_frames": prof.student.iterations * prof.student.steps_per_iteration,
        "wall_s": round(sum(tm.values()), 2), "wall_dagger_s": round(tm.get("dagger", 0.0), 2),
        "wall_rollout_s": round(tm.get("rollout", 0.0), 2), "wall_mine_s": round(tm.get("mine", 0.0), 2),
        "device": mres.device,
    }
    atomic_write_json(rd / "mine_history.json", mres.history)
    atomic_write_json(res_path, row)
    if not keep_data:  # the big arrays; result.json, student.pt and the histories stay
        for name in ("dagger_data.npz", "rollouts.npz"):
            (rd / name).unlink(missing_ok=True)
    log(f"fig1 {run.viewpoint} seed {run.seed}: I(O;S) = {mres.mi:.3f} +- {mres.mi_std:.3f} nats, "
        f"return {row['return']:.1f}, {row['wall_s']:.0f} s")
    return row


# ----------------------------------------------------------------------------- results
def collect(out: Path) -> list[dict[str, Any]]:
    """Rewrite <out>/fig1.csv atomically from every <out>/fig1/*/runs/*/result.json.

    Rows already in the CSV whose run directory is gone (e.g. a CSV copied without its runs) are
    kept; a run's result.json replaces its old row, so a rerun never duplicates one.
    """
    path = Path(out) / "fig1.csv"
    key = lambda r: (str(r["profile"]), str(r["viewpoint"]), int(r["seed"]))  # noqa: E731
    merged: dict[tuple[str, str, int], dict[str, Any]] = {}
    if path.exists():
        with path.open(newline="") as f:
            merged = {key(r): r for r in csv.DictReader(f)}
    for p in sorted(Path(out).glob("fig1/*/runs/*/result.json")):
        r = json.loads(p.read_text())
        merged[key(r)] = r
    order = {v.name: i for i, v in enumerate(VIEWPOINTS)}
    rows = sorted(merged.values(), key=lambda r: (r["profile"], order.get(r["viewpoint"], 99), int(r["seed"])))
    if not rows:  # nothing to collect: write nothing (an empty file would read as a result)
        return rows
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
    return rows


def _spearman(a: list[float], b: list[float]) -> float:
    import numpy as np

    if len(a) < 3:
        return float("nan")
    from scipy.stats import rankdata

    ra, rb = rankdata(a), rankdata(b)  # ties share their average rank
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def spearman_ci(mi_by_view: list[list[float]], return_by_view: list[list[float]], reps: int = 2000,
                seed: int = 0) -> tuple[float, float, float]:
    """Spearman's rho between mean MI and mean return over viewpoints, with a 95% bootstrap CI.

    One list per viewpoint holds its seeds' values (MI and return of seed j pair up). Each
    resample draws, per viewpoint, its seeds with replacement (a stratified bootstrap over
    seeds, as rliable's), recomputes both means and rho; the CI is the 2.5 and 97.5 percentiles.
    With a single seed per viewpoint there is nothing to resample: the CI is (nan, nan).
    """
    import numpy as np

    rho = _spearman([float(np.mean(m)) for m in mi_by_view], [float(np.mean(r)) for r in return_by_view])
    if max(len(m) for m in mi_by_view) < 2:
        return rho, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(reps):
        mi_means, ret_means = [], []
        for mi, ret in zip(mi_by_view, return_by_view):
            idx = rng.integers(0, len(mi), len(mi))
            mi_means.append(float(np.mean(np.asarray(mi)[idx])))
            ret_means.append(float(np.mean(np.asarray(ret)[idx])))
        draws.append(_spearman(mi_means, ret_means))
    low, high = np.nanpercentile(draws, [2.5, 97.5])
    return rho, float(low), float(high)


def plot(csv_path: Path, fig_dir: Path, profile: str, views_png: Path | None = None) -> Path:
    """Draw fig1.png/.pdf from the CSV only: return vs MI, one point per viewpoint.

    Points are means over seeds with error bars of one std over seeds; with a single seed the
    bars are the std over test episodes (return) and MINE's bootstrap std (MI).
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use(os.environ["MPLBACKEND"])
    import matplotlib.pyplot as plt

    from reproduce.figures.common import stable_metadata
    import numpy as np

    with open(csv_path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["profile"] == profile]
    if not rows:
        raise ValueError(f"{csv_path} has no rows of profile {profile!r}")
    names = [v.name for v in VIEWPOINTS if any(r["viewpoint"] == v.name for r in rows)]
    names += sorted({r["viewpoint"] for r in rows} - set(names))
    stats, per_view = [], []
    for n in names:
        rs = [r for r in rows if r["viewpoint"] == n]
        ret, mi = np.array([float(r["return"]) for r in rs]), np.array([float(r["mi"]) for r in rs])
        if len(rs) > 1:
            ret_e, mi_e, band = ret.std(), mi.std(), "std over seeds"
        else:
            ret_e, mi_e, band = float(rs[0]["return_std"]), float(rs[0]["mi_std"]), \
                "std over test episodes (return), bootstrap std (MI)"
        stats.append((n, mi.mean(), mi_e, ret.mean(), ret_e, len(rs)))
        per_view.append((list(mi), list(ret)))
    show_views = views_png is not None and Path(views_png).exists()
    fig = plt.figure(figsize=(10.5, 4.4) if show_views else (6, 4.5))
    if show_views:  # the strip of six frames, shown as a 2 x 3 grid like the paper's left panel
        gs = fig.add_gridspec(2, 5, width_ratios=[1, 1, 1, 0.15, 3.6])
        img = plt.imread(str(views_png))
        w = img.shape[1] // len(VIEWPOINTS)
        for i, v in enumerate(VIEWPOINTS):
            axv = fig.add_subplot(gs[i // 3, i % 3])
            axv.imshow(img[:, i * w:(i + 1) * w])
            axv.set_xticks([])
            axv.set_yticks([])
            axv.set_title(f"{i + 1}: {v.name}", fontsize=7, pad=2)
            axv.set_xlabel(f"d={v.distance:g} az={v.azimuth:g} el={v.elevation:g}", fontsize=6, labelpad=2)
        ax = fig.add_subplot(gs[:, 4])
    else:
        ax = fig.add_subplot(111)
    cmap = plt.get_cmap("tab10")
    for i, (n, m, me, r, re_, k) in enumerate(stats):
        idx = names.index(n)
        num = [v.name for v in VIEWPOINTS].index(n) + 1 if n in VIEWPOINTS_BY_NAME else idx + 1
        ax.errorbar(m, r, xerr=me, yerr=re_, fmt="o", color=cmap(idx % 10), capsize=3, label=f"{num}: {n}")
        ax.annotate(str(num), (m, r), textcoords="offset points", xytext=(5, 5), fontsize=8)
    rho, low, high = spearman_ci([m for m, _ in per_view], [r for _, r in per_view])
    n_seeds = max(s[5] for s in stats)
    ci = f"\n95% bootstrap CI over seeds [{low:.2f}, {high:.2f}]" if np.isfinite(low) else ""
    ax.set_xlabel("I(O; S) estimated by MINE (nats)")
    ax.set_ylabel("test return")
    ax.set_title(f"Walker2d, profile {profile}, {n_seeds} seed(s); Spearman {rho:.2f}{ci}", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.text(0.99, 0.01, "bars: " + ("std over seeds" if n_seeds > 1 else band), ha="right", fontsize=7,
             color="0.4")
    fig.tight_layout()
    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    png = fig_dir / "fig1.png"
    for path in (png, fig_dir / "fig1.pdf"):
        tmp = path.with_name("tmp_" + path.name)
        fig.savefig(tmp, dpi=150, format=path.suffix[1:], metadata=stable_metadata(path))
        os.replace(tmp, path)
    plt.close(fig)
    summary = {"profile": profile, "seeds": n_seeds, "viewpoints": names, "spearman": rho, "ci95": [low, high],
               "ci": "stratified bootstrap over seeds, 2000 resamples, numpy default_rng(0)"}
    tmp = fig_dir / "tmp_fig1_spearman.json"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(tmp, fig_dir / "fig1_spearman.json")
    return png


def save_views(out: Path, profile: str, fast_render: bool) -> Path:
    """Render the six viewpoints of one pose to <out>/fig1/<profile>/views.png (once)."""
    path = Path(out) / "fig1" / profile / "views.png"
    if not path.exists():
        import imageio.v3 as iio

        from reproduce.fig1.walker import viewpoint_strip

        strip = viewpoint_strip(fast_render=fast_render)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name("tmp_views.png")
        iio.imwrite(tmp, strip)
        os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------- CLI
def main(argv: list[str] | None = None) -> int:
    """`reproduce fig1 [--profile smoke|small|paper] [--seeds N] [--out results/] ...`."""
    p = argparse.ArgumentParser(prog="reproduce fig1", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--profile", "--preset", dest="profile", default="smoke", choices=PROFILE_NAMES)
    p.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: the preset's)")
    p.add_argument("--viewpoints", default=None,
                   help=f"comma list, default all: {','.join(v.name for v in VIEWPOINTS)}")
    p.add_argument("--out", default="results", help="results folder (runs, fig1.csv)")
    p.add_argument("--figures", default="paper_figures", help="folder for fig1.png and fig1.pdf")
    p.add_argument("--stage", default="all", choices=("all", "teacher", "runs", "plot"),
                   help="teacher: only the cached teacher; runs: no figure; plot: figure from the CSV only")
    p.add_argument("--keep-data", action="store_true", help="keep DAgger frames and test rollouts (.npz)")
    p.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads (0 = torch's default). 1 by default: the software renderer "
                        "runs its own threads, and 2 torch threads made smoke 7x slower on a busy 2-core box")
    a = p.parse_args(argv)
    out = Path(a.out)
    t_all = time.perf_counter()
    if a.stage != "plot":  # the plot stage reads the CSV only: no torch, no mujoco
        try:
            prof = get_profile(a.profile)
            seeds = a.seeds if a.seeds is not None else prof.seeds
            if seeds < 1:
                raise ValueError("--seeds must be >= 1")
            runs = plan(a.profile, seeds, a.viewpoints.split(",") if a.viewpoints else None)
        except ValueError as e:
            print(f"reproduce fig1: error: {e}", file=sys.stderr)
            return 2
        if a.threads > 0:
            import torch

            torch.set_num_threads(a.threads)
        _log(f"fig1: profile {a.profile}, {len(runs)} runs ({len(set(r.viewpoint for r in runs))} viewpoints x "
             f"{seeds} seeds) into {out / 'fig1' / a.profile}")
        try:
            ensure_teacher(prof, out)
            if a.stage == "teacher":
                return 0
            save_views(out, a.profile, prof.fast_render)
            for i, r in enumerate(runs):
                _log(f"fig1: run {i + 1}/{len(runs)}: {r.viewpoint} seed {r.seed}")
                run_one(r, out, keep_data=a.keep_data)
        except ValueError as e:
            print(f"reproduce fig1: error: {e}", file=sys.stderr)
            return 2
    if a.stage == "plot":
        if not (out / "fig1.csv").exists():
            print(f"reproduce fig1: error: no {out / 'fig1.csv'}; run the sweep first", file=sys.stderr)
            return 2
        with (out / "fig1.csv").open(newline="") as f:
            rows = list(csv.DictReader(f))
    else:
        rows = collect(out)
        _log(f"fig1: {len(rows)} finished runs in {out / 'fig1.csv'}")
    if a.stage in ("all", "plot"):
        if not any(r["profile"] == a.profile for r in rows):
            print(f"reproduce fig1: error: no finished {a.profile} runs under {out}", file=sys.stderr)
            return 2
        png = plot(out / "fig1.csv", Path(a.figures), a.profile, out / "fig1" / a.profile / "views.png")
        _log(f"fig1: wrote {png} and {png.with_suffix('.pdf')} ({time.perf_counter() - t_all:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

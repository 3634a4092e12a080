"""`reproduce camera-course RUN...`: where a run's camera went over training, bin by bin, beside
what the run scored (docs/moser.md, "The camera question").

Per run and per bin of env steps (10k by default), from train.csv alone: the training-mean camera
distance d (and azimuth, elevation), and the share of sensory blocks that left the box
(`sensor_out_of_bounds`, MOSER's and MB-free's column) and the mean sensory reward r^s
(`sensor_reward`: below 0, a terminal camera reset is worth more than staying in the box); from eval.csv: the evaluation return at the
bin's end, the final return, and the mean of the evaluations from `--late` on (60k: the late
return the issues compare). A fixed-camera run shows its pose and '-' for the box. The table prints
as Markdown; `--csv PATH` also writes its rows (one per run and bin).
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

COLUMNS = ["run", "method", "task", "variant", "seed", "bin_end", "camera_d", "camera_az", "camera_el",
           "out_of_box", "sensor_reward", "eval_return", "final_step", "final_return", "late_mean"]


class CourseError(ValueError):
    """A path that is not a run directory with train.csv and eval.csv rows."""


@dataclass(frozen=True)
class Bin:
    """One bin of a run's training: env steps (end - width, end]."""

    end: int
    camera: tuple[float, float, float]
    """Mean (d, azimuth, elevation) over the bin's train.csv rows (one row per episode)."""
    out_of_box: float | None
    """Mean share of sensory blocks that left the box; None where the run has no sensory policy."""
    sensor_reward: float | None
    """Mean r^s over the bin's episodes (each row is its episode's block mean); None without a sensory reward."""
    eval_return: float | None
    """The evaluation return at env step `end`; None where the run has none there."""


@dataclass(frozen=True)
class Course:
    """A run's camera course and its returns."""

    run: Path
    name: str
    bins: list[Bin]
    final_step: int
    final_return: float
    late_mean: float | None
    """Mean evaluation return at env steps >= late; None before the run reaches it."""


def _float(row: dict, key: str) -> float | None:
    value = row.get(key, "")
    try:
        out = float(value)
    except (TypeError, ValueError):
        return None
    return out if math.isfinite(out) else None


def _mean(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return sum(kept) / len(kept) if kept else None


def course(run_dir: str | Path, width: int = 10_000, late: int = 60_000) -> Course:
    """The camera course of one run directory (see the module docstring); CourseError where the
    directory is not a run or has no rows yet."""
    from harness.rundir import RunDir, read_csv

    run = RunDir(Path(run_dir))
    if not (run / RunDir.TRAIN).exists() or not (run / RunDir.EVAL).exists():
        raise CourseError(f"{run_dir} is not a run directory with train.csv and eval.csv; "
                          "give one made by `reproduce train`")
    train, evals = read_csv(run / RunDir.TRAIN), read_csv(run / RunDir.EVAL)
    if not train or not evals:
        raise CourseError(f"{run_dir} has no training or evaluation rows yet; wait for its first episode and evaluation")
    if width <= 0:
        raise CourseError(f"--bin must be a positive number of env steps, got {width}")
    by_step = {int(float(r["step"])): _float(r, "return") for r in evals if _float(r, "step") is not None}
    last = max(int(float(r["step"])) for r in train)
    bins = []
    for end in range(width, last + width, width):
        rows = [r for r in train if end - width < float(r["step"]) <= end]
        if not rows:
            continue
        camera = tuple(_mean([_float(r, k) for r in rows]) for k in ("camera_d", "camera_az", "camera_el"))
        box = _mean([_float(r, "sensor_out_of_bounds") for r in rows])
        bins.append(Bin(end, camera, box, _mean([_float(r, "sensor_reward") for r in rows]), by_step.get(end)))
    final_step = max(by_step)
    late_returns = [v for s, v in by_step.items() if s >= late and v is not None]
    key = run.layout()
    name = f"{key.method} {key.task} {key.variant or 'default'} seed {key.seed}" if key else str(run_dir)
    return Course(Path(run_dir), name, bins, final_step, by_step[final_step],
                  sum(late_returns) / len(late_returns) if late_returns and final_step >= late else None)


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(courses: list[Course], late: int) -> str:
    """One row per run: d, out-of-box share and mean r^s per bin, evaluations per bin, final and late returns."""
    lines = [f"| run | training-mean camera d per bin | share of blocks out of the box | mean r^s per bin "
             f"| evaluation at each bin's end | final (step) | mean of evaluations >= {late // 1000}k |",
             "|---|---|---|---|---|---|---|"]
    for c in courses:
        d = ", ".join(_fmt(b.camera[0]) for b in c.bins)
        box = ", ".join("-" if b.out_of_box is None else f"{100 * b.out_of_box:.0f}%" for b in c.bins)
        rs = ", ".join(_fmt(b.sensor_reward) for b in c.bins)
        ev = ", ".join(_fmt(b.eval_return, 0) for b in c.bins)
        lines.append(f"| {c.name} | {d} | {box} | {rs} | {ev} | {c.final_return:.1f} ({c.final_step // 1000}k) "
                     f"| {_fmt(c.late_mean, 1)} |")
    return "\n".join(lines)


def rows(courses: list[Course]) -> list[dict]:
    """The CSV rows: one per run and bin."""
    out = []
    for c in courses:
        parts = c.name.split()
        meta = dict(zip(("method", "task", "variant"), parts[:3])) if len(parts) == 5 else {}
        for b in c.bins:
            out.append({"run": str(c.run), **meta, "seed": parts[-1] if meta else "", "bin_end": b.end,
                        "camera_d": b.camera[0], "camera_az": b.camera[1], "camera_el": b.camera[2],
                        "out_of_box": "" if b.out_of_box is None else b.out_of_box,
                        "sensor_reward": "" if b.sensor_reward is None else b.sensor_reward,
                        "eval_return": "" if b.eval_return is None else b.eval_return, "final_step": c.final_step,
                        "final_return": c.final_return, "late_mean": "" if c.late_mean is None else c.late_mean})
    return out


def main(argv: list[str] | None = None) -> int:
    """`reproduce camera-course RUN... [--bin N] [--late STEP] [--csv PATH]`."""
    p = argparse.ArgumentParser(prog="reproduce camera-course", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+", help="run directories made by `reproduce train`")
    p.add_argument("--bin", type=int, default=10_000, help="bin width in env steps (default 10000)")
    p.add_argument("--late", type=int, default=60_000, help="late return: mean of evaluations from this env step on")
    p.add_argument("--csv", default=None, help="also write the rows (one per run and bin) to this CSV")
    args = p.parse_args(argv)
    try:
        courses = [course(d, args.bin, args.late) for d in args.run_dirs]
    except CourseError as err:
        print(f"reproduce camera-course: error: {err}", file=sys.stderr)
        return 2
    print(markdown(courses, args.late))
    if args.csv:
        from harness.rundir import atomic_write_csv

        atomic_write_csv(args.csv, COLUMNS, rows(courses))
        print(f"wrote {args.csv}")
    return 0

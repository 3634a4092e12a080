"""Benchmark: the dry run's projections set against real runs (not a test).

At smoke it trains each given method on walker_walk for real (`reproduce train --preset smoke`,
one torch thread, one process at a time) and measures its wall time, its peak resident memory
(os.wait4) and what it left on disk. At `small` it reads finished or unfinished run directories
(the evidence runs): wall_s of train.csv, the last "[checkpoint] ... peak memory" of log.txt, and
the replay chunks written compressed and checkpoint.pt on disk (the dry run counts it twice, for
checkpoint.prev.pt). Each is set
against reproduce/sweep/projection.py's figure for the same run at the env steps and replay rows
it has, and must lie within FACTOR of it (either way). Saves results/bench/projection_check.json.

    python scripts/check_projection.py [--smoke moser drq] [--small RUN_DIR ...]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path

from harness.envs.tasks import get_task
from harness.replay import chunk_files
from harness.rundir import RunDir
from reproduce.registry import RunSpec
from reproduce.sweep.jobs import train_job
from reproduce.sweep.projection import Measured, fmt_bytes, job_cost, replay_disk, run_disk, run_memory

FACTOR = {"hours": 3.0, "memory": 1.5, "replay disk": 1.5, "checkpoint disk": 1.25}
"""Measured over projected must lie in [1/f, f]. Hours vary most: the benchmark's machine and load
are not the run's, and the projection leaves out start-up."""


def _row(profile: str, run: str, quantity: str, projected: float | None, measured: float | None) -> dict:
    ratio = None if not projected or measured is None else measured / projected
    # None: nothing to compare (a run that predates the peak-memory log line, no compressed chunk yet)
    ok = None if ratio is None else 1 / FACTOR[quantity] <= ratio <= FACTOR[quantity]
    return {"profile": profile, "run": run, "quantity": quantity, "projected": projected, "measured": measured,
            "ratio": ratio, "factor": FACTOR[quantity], "within": ok}


def _compressed_replay(run: Path) -> tuple[int, int]:
    """(bytes, rows) of the replay chunks written compressed: earlier run directories hold
    uncompressed ones too, which the projection (compressed chunks) does not describe."""
    size = rows = 0
    for start, end, chunk in chunk_files(run / RunDir.REPLAY):
        with zipfile.ZipFile(chunk) as z:
            if all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist()):
                size, rows = size + chunk.stat().st_size, rows + end - start
    return size, rows


def check(profile: str, run: Path, job, steps: int, rows: int, wall_s: float, peak: float | None, measured: Measured) -> list[dict]:
    """The rows of one run: its projections at `steps` env steps and `rows` replay rows against what it measured."""
    cost = job_cost(job, steps, measured)
    at_rows = replace(job, replay_rows=rows)
    replay, compressed_rows = _compressed_replay(run)
    # checkpoint.pt alone: checkpoint.prev.pt may predate the first update (no optimiser state yet)
    ckpt = (run / RunDir.CHECKPOINT).stat().st_size if (run / RunDir.CHECKPOINT).exists() else 0
    parts = run_disk(at_rows, measured.replay_per_step, measured.footprint, measured.logs_per_step)
    compressed = replace(job, replay_rows=compressed_rows)
    name = str(run)
    return [_row(profile, name, "hours", cost.value("cpu_hours"), wall_s / 3600),
            _row(profile, name, "memory", run_memory(at_rows, measured.footprint), peak),
            _row(profile, name, "replay disk", replay_disk(compressed, measured.replay_per_step, measured.footprint) if replay else None, replay or None),
            _row(profile, name, "checkpoint disk", parts["checkpoints"] and parts["checkpoints"] / 2, ckpt or None)]


def smoke(method: str, root: Path, measured: Measured) -> list[dict]:
    """Train one smoke run of `method` for real and check it."""
    spec = RunSpec(method, "walker_walk", 0, "smoke")
    job = train_job(spec, str(root))
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "reproduce", "train", "--method", method, "--task", "walker_walk",
                             "--preset", "smoke", "--run-dir", job.run_dir, "threads=1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"check_projection: the smoke run of {method} failed:\n{proc.stderr.read().decode()[-1500:]}")
    return check("smoke", Path(job.run_dir), job, job.budget, job.replay_rows, wall, usage.ru_maxrss * 1024, measured)


def small(run_dir: str, measured: Measured) -> list[dict]:
    """Check one existing run directory of profile `small` at the point it has reached."""
    run, rd = Path(run_dir), RunDir(run_dir)
    key = rd.layout()
    if key is None:
        raise SystemExit(f"check_projection: {run} is not laid out as <method>/<task>/<profile>/<variant>/seed<k>")
    steps = rd.last_step()
    # the run as if its budget were what it has trained: its seed steps and evaluations so far
    job = train_job(RunSpec(key.method, key.task, key.seed, key.profile, (f"total_env_steps={steps}",)))
    train = rd.rows(RunDir.TRAIN, ("step", "wall_s"))
    if train is None or train.empty:
        raise SystemExit(f"check_projection: {run / RunDir.TRAIN} has no rows yet")
    wall = float(train["wall_s"].iloc[-1])
    log = run / RunDir.LOG  # the sweep's copy of the run's output (`reproduce train` prints it instead)
    peaks = re.findall(r"\[checkpoint\] env step ([\d,]+) \| peak memory ([\d.]+) GB", log.read_text() if log.exists() else "")
    peak = float(peaks[-1][1]) * 1e9 if peaks else None
    at = int(peaks[-1][0].replace(",", "")) if peaks else steps
    return check(key.profile, run, job, steps, get_task(key.task).replay_rows(at), wall, peak, measured)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--smoke", nargs="*", default=["moser", "dreamerv2", "drq", "mb_multiview", "sugarl"])
    p.add_argument("--small", nargs="*", default=[], metavar="RUN_DIR")
    p.add_argument("--bench", default="results/bench")
    p.add_argument("--out", default="results/bench/projection_check.json")
    args = p.parse_args()
    measured = Measured.load(args.bench)
    rows = [row for run in args.small for row in small(run, measured)]  # first: a bad directory fails at once
    with tempfile.TemporaryDirectory() as tmp:
        for method in args.smoke:
            rows += smoke(method, Path(tmp) / "runs", measured)
            print(f"[check] smoke {method} trained and measured", flush=True)
    verdict = {True: "yes", False: "NO", None: "not recorded"}
    for r in rows:
        fmt = (lambda v: "-" if v is None else f"{v:.3f} h") if r["quantity"] == "hours" else fmt_bytes
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}"
        print(f"{r['profile']:<6} {r['quantity']:<16} projected {fmt(r['projected']):>10} measured {fmt(r['measured']):>10} "
              f"ratio {ratio:>5} (within {r['factor']}x: {verdict[r['within']]})  {r['run']}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"factor": FACTOR, "time": time.strftime("%Y-%m-%d %H:%M"),
                               "load_avg": os.getloadavg(), "rows": rows}, indent=2) + "\n")
    compared = [r for r in rows if r["within"] is not None]
    print(f"{sum(r['within'] for r in compared)} of {len(compared)} compared within their factor "
          f"({len(rows) - len(compared)} not recorded); wrote {out}")


if __name__ == "__main__":
    main()

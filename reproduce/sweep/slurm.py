"""SLURM backend of the sweep: the local pool's jobs as submitit job arrays, requeued on timeout.

    reproduce fig3 --profile paper --backend slurm --partition gpu --time 1440 --gpus 1 --cpus 4 --mem 32

Every job not yet DONE becomes one task of a job array (``executor.batch()``), in submitit's folder
<runs root>/slurm/<experiment>/ (its submission scripts, pickles and logs stay there); each task
links its stdout/stderr there as <run_dir>/slurm-<job id>.out/.err. SLURM signals USR2
``signal_delay_s`` before the time limit; submitit then calls ``RunTask.checkpoint``, which
returns the task itself: the trainer's checkpoint on disk is the whole state, so the requeued job
reruns the same run directory and resumes from its last checkpoint (episode boundaries, at most
one evaluation interval of work is redone). A run is requeued at most `max_requeues` times.

Dependencies (Fig. 7's runs on MOSER's camera) are submitted in waves: this process submits the
runs whose dependencies are DONE, waits for that array, then submits the next wave. A failed run
is resubmitted once, in the next wave. So the submitting process stays alive while the sweep runs
(start it under tmux, screen or nohup); if it is stopped, the same command again skips finished
runs and adopts the jobs it submitted that are still queued or running (<folder>/submitted.json).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import submitit

from harness.rundir import RunDir
from reproduce.sweep.jobs import BUSY, Job, Progress, SweepReport, dependency_verdict, execute, job_dir


class RunTask(submitit.helpers.Checkpointable):
    """One sweep job as a SLURM task; on timeout or preemption it is requeued as itself."""

    def __init__(self, job: Job, cwd: str, threads: int):
        self.job, self.cwd, self.threads = job, cwd, threads

    def __call__(self) -> int:
        os.chdir(self.cwd)  # run directories and camera.from_run are relative to the submitting directory
        self._link_logs()
        # A requeued task may start while its previous instance still exits: wait for its lock.
        code = execute(self.job, self.threads, wait_s=300.0)
        if code == BUSY:
            raise RuntimeError(f"{self.job.run_dir} is being trained by another process; this task left it alone")
        if code != 0:
            raise RuntimeError(f"{self.job.run_dir} failed: {job_dir(self.job).failure()}")
        return code

    def checkpoint(self) -> submitit.helpers.DelayedSubmission:
        """The requeued submission: this same task; the trainer resumes from <run_dir>/checkpoint.pt."""
        print(f"[sweep] {self.job.name}: time limit or preemption; requeued, it resumes from its last checkpoint",
              flush=True)
        return submitit.helpers.DelayedSubmission(self)

    def _link_logs(self) -> None:
        env = submitit.JobEnvironment()
        rd = Path(self.job.run_dir)
        rd.mkdir(parents=True, exist_ok=True)
        for src, ext in ((env.paths.stdout, "out"), (env.paths.stderr, "err")):
            link = rd / f"slurm-{env.job_id}.{ext}"
            if not link.is_symlink():
                link.symlink_to(Path(src).resolve())


@dataclass(frozen=True)
class SlurmOptions:
    """Resources of every task of a sweep (submitit's AutoExecutor parameters)."""

    partition: str | None = None
    time_min: int = 60 * 24
    gpus: int = 0
    cpus: int = 2
    mem_gb: float | None = None
    array_parallelism: int = 64
    max_requeues: int = 10
    signal_delay_s: int = 90
    poll_s: float = 10.0


def executor(folder: Path, opts: SlurmOptions, name: str) -> submitit.AutoExecutor:
    """A submitit executor on the SLURM cluster with the sweep's resources."""
    if shutil.which("sbatch") is None:
        raise RuntimeError("--backend slurm needs SLURM's sbatch on PATH (no SLURM cluster found); use --backend local")
    ex = submitit.AutoExecutor(folder=str(folder), cluster="slurm", slurm_max_num_timeout=opts.max_requeues)
    params = dict(timeout_min=opts.time_min, cpus_per_task=opts.cpus, name=name, tasks_per_node=1, nodes=1,
                  slurm_array_parallelism=opts.array_parallelism, slurm_signal_delay_s=opts.signal_delay_s)
    if opts.gpus:
        params["gpus_per_node"] = opts.gpus
    if opts.mem_gb is not None:
        params["mem_gb"] = opts.mem_gb
    if opts.partition:
        params["slurm_partition"] = opts.partition
    ex.update_parameters(**params)
    return ex


def queued_ids() -> set[str]:
    """Job ids in SLURM's queue (pending, running, requeued), one per array task ('123_4')."""
    out = subprocess.run(["squeue", "-h", "-r", "-o", "%i"], capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        raise RuntimeError(f"squeue failed: {out.stderr.strip()}")
    return set(out.stdout.split())


def _load_submitted(folder: Path) -> dict[str, str]:
    try:
        return json.loads((folder / "submitted.json").read_text())
    except (OSError, ValueError):
        return {}


def _save_submitted(folder: Path, submitted: dict[str, str]) -> None:
    from harness.rundir import atomic_write_json

    atomic_write_json(folder / "submitted.json", submitted)


def _watch(wave: dict[str, tuple[Job, str]], bar: Progress, poll_s: float) -> None:
    """Wait until every job of the wave has left the queue (a requeued job stays in it)."""
    absent: dict[str, int] = {}
    while True:
        queue = queued_ids()
        for rd, (job, job_id) in wave.items():
            gone = job_id not in queue and not job_dir(job).lock_held()
            absent[rd] = absent.get(rd, 0) + 1 if gone else 0
        if all(n >= 2 for n in absent.values()):  # two polls: squeue can lag a requeue
            return
        bar.update(force=True)
        time.sleep(poll_s)


def run_slurm(jobs: list[Job], folder: str | Path, opts: SlurmOptions, name: str = "moser", threads: int = 0,
              retries: int = 1, progress: bool = True) -> SweepReport:
    """Run the jobs not yet done as SLURM job arrays, in waves of runs whose dependencies are DONE."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ex = executor(folder, opts, name)
    by_dir = {j.run_dir: j for j in jobs}
    report = SweepReport()
    todo = []
    for job in jobs:
        if job_dir(job).is_done():
            report.done.append(job.run_dir)
        else:
            todo.append(job)
    submitted, attempts, failed = _load_submitted(folder), {}, set()
    cwd, threads = os.getcwd(), threads or opts.cpus
    bar = Progress(jobs, enabled=progress)
    try:
        while todo:
            pending = {j.run_dir for j in todo}
            ready, waiting = [], []
            for job in todo:
                verdict = dependency_verdict(job, by_dir, failed, pending - {job.run_dir})
                if verdict is None:
                    ready.append(job)
                elif verdict == "wait":
                    waiting.append(job)
                else:
                    failed.add(job.run_dir)
                    report.skipped.append((job.run_dir, verdict))
                    bar.write(f"[sweep] skipped {job.name}: {verdict}")
            if not ready:
                for job in waiting:  # only possible with a dependency cycle
                    report.skipped.append((job.run_dir, "its dependencies never became ready"))
                break
            queue = queued_ids()
            wave: dict[str, tuple[Job, str]] = {}
            adopt = [j for j in ready if submitted.get(j.run_dir) in queue and attempts.get(j.run_dir, 0) == 0]
            for job in adopt:
                wave[job.run_dir] = (job, submitted[job.run_dir])
                bar.write(f"[sweep] {job.name}: job {submitted[job.run_dir]} from an earlier submission is still queued")
            new = [j for j in ready if j.run_dir not in wave]
            if new:
                with ex.batch():
                    handles = [ex.submit(RunTask(job, cwd, threads)) for job in new]
                for job, handle in zip(new, handles):
                    wave[job.run_dir] = (job, handle.job_id)
                    submitted[job.run_dir] = handle.job_id
                _save_submitted(folder, submitted)
                bar.write(f"[sweep] submitted {len(new)} runs as job array {handles[0].job_id.split('_')[0]} "
                          f"(logs: {folder}, linked as <run_dir>/slurm-<job id>.out)")
            for job in ready:
                attempts[job.run_dir] = attempts.get(job.run_dir, 0) + 1
            _watch(wave, bar, opts.poll_s)
            todo = waiting
            for rd, (job, job_id) in wave.items():
                if job_dir(job).is_done():
                    report.done.append(rd)
                elif attempts[rd] <= retries:
                    bar.write(f"[sweep] {job.name} (job {job_id}) did not finish (log: {job_dir(job).log()}); resubmitting once")
                    todo.append(job)
                else:
                    failed.add(rd)
                    report.failed.append((rd, job_dir(job).log()))
                    bar.write(f"[sweep] {job.name} (job {job_id}) FAILED; log: {job_dir(job).log()}")
    finally:
        bar.close()
    return report

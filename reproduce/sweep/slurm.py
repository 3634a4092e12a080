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


def _execute_in_child(job: Job, threads: int) -> None:
    """One run of a group task, in its own process: the requeue signal is the parent's business
    (the run resumes from its checkpoint when SLURM restarts the job)."""
    import signal
    import sys

    signal.signal(signal.SIGUSR2, signal.SIG_IGN)
    if threads:
        os.environ["OMP_NUM_THREADS"] = str(threads)
    sys.exit(execute(job, threads, wait_s=300.0))


class RunGroupTask(submitit.helpers.Checkpointable):
    """`--runs-per-job N`: N sweep jobs in one SLURM task, each in its own process on the task's
    GPU and CPUs, each with its own run directory, lock, log link and resume; a time-out requeues
    the group, and every run of it resumes from its own checkpoint (finished ones are skipped)."""

    def __init__(self, jobs: list[Job], cwd: str, threads: int):
        self.jobs, self.cwd, self.threads = list(jobs), cwd, threads

    def __call__(self) -> int:
        import multiprocessing as mp

        os.chdir(self.cwd)
        for job in self.jobs:
            RunTask(job, self.cwd, self.threads)._link_logs()
        ctx = mp.get_context("spawn")  # EGL contexts do not survive fork (reproduce/sweep/jobs.py)
        # daemonic: when submitit exits after requeuing, the runs stop with it (SLURM restarts the group)
        procs = [ctx.Process(target=_execute_in_child, args=(job, self.threads), name=job.name, daemon=True)
                 for job in self.jobs]
        for proc in procs:
            proc.start()
        for proc in procs:
            proc.join()
        bad = [f"{job.run_dir} ({'busy' if proc.exitcode == BUSY else job_dir(job).failure() or f'exit {proc.exitcode}'})"
               for job, proc in zip(self.jobs, procs) if proc.exitcode != 0]
        if bad:
            raise RuntimeError(f"runs of this task did not finish: {'; '.join(bad)}")
        return 0

    def checkpoint(self) -> submitit.helpers.DelayedSubmission:
        """The requeued submission: this same group; each run resumes from its own checkpoint."""
        print(f"[sweep] {', '.join(j.name for j in self.jobs)}: time limit or preemption; requeued, they resume "
              "from their last checkpoints", flush=True)
        return submitit.helpers.DelayedSubmission(self)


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
    runs_per_job: int = 1
    """Runs trained at once in one task (one process each, sharing its GPUs and CPUs)."""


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


# Every state of a job that has not ended. squeue's default (pending, running, completing) leaves out
# REQUEUED and REQUEUE_HOLD, the states a job passes through between a time-limit requeue and its
# restart: a job seen absent there was taken for ended and its runs resubmitted beside it.
LIVE_STATES = "PD,R,CG,CF,S,ST,SI,SO,RQ,RH,RF,RS,RD,SE"


def queued_ids() -> set[str]:
    """Job ids in SLURM's queue in any state short of ended (pending, running, requeued, held), one
    per array task ('123_4')."""
    out = subprocess.run(["squeue", "-h", "-r", "-t", LIVE_STATES, "-o", "%i"], capture_output=True, text=True,
                         timeout=60)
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
                n = opts.runs_per_job
                groups = [new[i:i + n] for i in range(0, len(new), n)]
                per_run = max(1, threads // n) if n > 1 else threads  # the task's CPUs shared by its runs
                with ex.batch():
                    handles = [ex.submit(RunGroupTask(group, cwd, per_run) if n > 1 else RunTask(group[0], cwd, threads))
                               for group in groups]
                for group, handle in zip(groups, handles):
                    for job in group:
                        wave[job.run_dir] = (job, handle.job_id)
                        submitted[job.run_dir] = handle.job_id
                _save_submitted(folder, submitted)
                bar.write(f"[sweep] submitted {len(new)} runs as job array {handles[0].job_id.split('_')[0]} "
                          f"({len(groups)} tasks of up to {n} runs; logs: {folder}, linked as <run_dir>/slurm-<job id>.out)")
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

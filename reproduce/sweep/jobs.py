"""The sweep runner: jobs, their state on disk, and the local bounded process pool.

A job is one resumable unit of work with a run directory: a callable 'module:function' target
with keyword arguments, the file that marks it finished, and the run directories it depends on.
A RunSpec of reproduce/experiments.py is one kind (``train_job``: the method's one trainer); an
experiment's own hooks make others (Fig. 1's teacher and runs: reproduce/fig1/hooks.py). Both backends
(this module's local pool, reproduce/sweep/slurm.py) take the same list of jobs and call ``execute``.

Why a pool of our own: submitit's LocalExecutor starts every job at once, and EGL contexts do
not survive fork, so every worker is a fresh 'spawn' process that builds its envs itself and
exits after one job. A worker holds an flock on <run_dir>/.sweep.lock while it trains, so two
sweeps never train one run at once (that would duplicate CSV rows), and `reproduce status` can
tell a running run from a stopped one. Importing this module imports neither torch nor dm_control.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import multiprocessing.connection
import os
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness.config import check_env_variant, from_dict, to_dict, with_overrides
from harness.envs.tasks import get_task
from harness.rundir import LOCK, RunDir, RunState, resolve_camera
from reproduce.registry import FROM_RUN, RunSpec, get_method, load, method_config, run_config, run_method

BUSY = 75  # worker exit code (EX_TEMPFAIL): another process holds the run's lock
DEFAULT_ROOT = "runs"  # RunSpec.run_dir()'s default root, used in RunSpec.depends and camera.from_run


@dataclass(frozen=True)
class Job:
    """One resumable unit of a sweep: ``load(target)(**kwargs, threads=T)`` trains `run_dir`."""

    run_dir: str
    target: str
    """'module:function'; called with the kwargs plus threads=<torch threads per worker, 0 = default>."""
    kwargs: tuple[tuple[str, Any], ...] = ()
    depends: tuple[str, ...] = ()
    """Run directories that must be finished (their done_file present) before this job starts."""
    budget: int = 0
    """Env steps the job trains (0: not counted in env steps, e.g. Fig. 1's runs)."""
    method: str = ""
    """Method and profile: the key of the benchmarks a dry run projects hours from."""
    profile: str = ""
    done_file: str = RunDir.DONE
    label: str = ""
    """Short name for messages."""
    replay_rows: int = 0
    """Replay rows the run holds at its end (the dry run's memory and disk; 0: not a trainer run)."""
    eval_env_steps: int = 0
    """Env steps of its evaluation episodes over the whole budget (the dry run's hours)."""
    seed_env_steps: int = 0
    """Its first env steps, collected without updates (the dry run's hours)."""

    @property
    def name(self) -> str:
        return self.label or self.run_dir


# ----------------------------------------------------------------------------- job kinds
def _reroot(path: str, root: str) -> str:
    """A RunSpec path under the default root ('runs/...') moved under `root`."""
    if root == DEFAULT_ROOT or not path.startswith(DEFAULT_ROOT + "/"):
        return path
    return root.rstrip("/") + path[len(DEFAULT_ROOT):]


def trained_env_steps(cfg) -> int:
    """The env steps a run of config `cfg` (a config or its saved dict) really trains: its budget in
    whole episodes of its task, what status, the dry run and the ETA count."""
    from harness.envs.tasks import UnknownTaskError, get_task

    total, task = (cfg.get("total_env_steps", 0), cfg.get("task")) if isinstance(cfg, dict) else (cfg.total_env_steps, cfg.task)
    try:
        return get_task(task).trained_env_steps(total) if total else 0
    except UnknownTaskError:
        return int(total)


def train_job(run: RunSpec, root: str = DEFAULT_ROOT) -> Job:
    """The job of one RunSpec: reproduce.registry.run_method on its method's config, in run.run_dir(root).
    The config is the one its plan built (RunSpec.config; built here for a RunSpec made by hand), and
    it travels with the job to the worker as JSON."""
    overrides = tuple(FROM_RUN + _reroot(o[len(FROM_RUN):], root) if o.startswith(FROM_RUN) else o for o in run.overrides)
    # camera.from_run is resolved when the run starts (its source may not be finished yet); the
    # budget does not depend on it.
    cfg = run_config(run)
    budget = trained_env_steps(cfg)
    kwargs = dict(method=run.method, task=run.task, seed=run.seed, profile=run.profile, overrides=overrides,
                  run_dir=run.run_dir(root), config=json.dumps(to_dict(cfg), sort_keys=True))
    label = f"{run.method}/{run.task}/{run.variant or 'default'}/seed{run.seed}"
    return Job(run.run_dir(root), "reproduce.sweep.jobs:train_run", tuple(kwargs.items()),
               tuple(_reroot(d, root) for d in run.depends), budget, run.method, run.profile, RunDir.DONE, label,
               get_task(cfg.task).replay_capacity(cfg), evaluation_env_steps(cfg, budget), cfg.seed_env_steps)


def evaluation_env_steps(cfg, budget: int) -> int:
    """Env steps the evaluations of a run of `cfg` that trains `budget` env steps take, as
    harness/trainer.py schedules them: one at step 0, then at the first episode end at or past each
    next eval_every_env_steps mark, and one at the end; each of eval_episodes whole episodes."""
    task = get_task(cfg.task)
    episode, every = task.episode_steps * task.action_repeat, cfg.eval_every_env_steps
    evals, step = 1, 0
    while step < budget:
        mark = (step // every + 1) * every  # the trainer's next_eval after an evaluation at `step`
        step = min(budget, -(-mark // episode) * episode)
        evals += 1
    return evals * cfg.eval_episodes * episode


def train_run(method: str, task: str, seed: int, profile: str, overrides: tuple[str, ...], run_dir: str,
              threads: int = 0, config: str = "") -> None:
    """Worker target of a RunSpec job: train (or resume) the run on the config its job carries
    (`config`, JSON), with camera.from_run resolved now and the worker's threads; a job without one
    (queued before configs travelled with their jobs) builds it from the method's presets."""
    extra = [f"threads={threads}"] if threads else []  # a resumable change (harness.config.RESUMABLE_CHANGES)
    if not config:
        cfg = method_config(method, profile, [*overrides, *extra], task=task, seed=seed)
    else:
        spec = get_method(method)
        at_start = [o for o in overrides if o.startswith(FROM_RUN)] + extra
        cfg = resolve_camera(with_overrides(from_dict(json.loads(config), load(spec.config)), at_start))
        check_env_variant(cfg, spec.env_variant)
    run_method(method, cfg, run_dir)


# ----------------------------------------------------------------------------- state on disk
def _budget(job: Job) -> int:
    try:  # the saved config wins: total_env_steps may be raised on resume
        return trained_env_steps(RunDir(job.run_dir).saved_config() or {}) or job.budget
    except (OSError, ValueError, AttributeError, RuntimeError):
        return job.budget


def job_dir(job: Job) -> RunDir:
    """The job's run directory, with its done marker."""
    return RunDir(job.run_dir, job.done_file)


def run_state(job: Job) -> RunState:
    """The job's state from its run directory only (no scheduler is asked): RunDir.state."""
    return job_dir(job).state(_budget(job), counts_evaluations=bool(job.budget))


# ----------------------------------------------------------------------------- one job
def execute(job: Job, threads: int = 0, wait_s: float = 0.0) -> int:
    """Run one job in this process: 0 when its run is finished, BUSY when another process trains
    it, 1 when it failed (FAILED in the run directory says why; the traceback goes to stdout)."""
    from reproduce.plugins import load_plugins

    load_plugins()  # a spawned worker or a SLURM task is a fresh process: a plugin's method, task or job target
    rd = job_dir(job).create()
    with rd.lock(wait_s) as locked:  # the trainer takes it too (re-entrant in this process)
        if not locked:
            print(f"[sweep] {job.name}: another process holds {rd / LOCK}; not started", flush=True)
            return BUSY
        if rd.is_done():
            return 0
        rd.clear_failed()  # from an earlier attempt; this one decides anew
        print(f"[sweep] {time.strftime('%Y-%m-%d %H:%M:%S')} start {job.name} (pid {os.getpid()}, "
              f"threads {threads or 'default'})", flush=True)
        try:
            load(job.target)(**dict(job.kwargs), threads=threads)
        except Exception as err:  # noqa: BLE001 - any error fails this run only; SystemExit (SLURM requeue) passes
            traceback.print_exc()
            sys.stdout.flush()
            if rd.failure() is None:
                rd.mark_failed(f"{type(err).__name__}: {err}")
            return 1
        if not rd.is_done():
            rd.mark_failed(f"the job returned but {rd / job.done_file} is missing")
            return 1
    print(f"[sweep] {time.strftime('%Y-%m-%d %H:%M:%S')} finished {job.name}", flush=True)
    return 0


def _die_with_parent() -> None:
    # A worker must not outlive a killed sweep: an orphan would keep training while the rerun
    # sees the run as busy. PR_SET_PDEATHSIG (Linux) kills it with its parent.
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


def _worker_main(job: Job, threads: int) -> None:
    """Entry of a spawned worker: log to <run_dir>/log.txt (append), set threads, run the job."""
    _die_with_parent()
    if threads:  # before torch is imported: its OpenMP pool reads these
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = str(threads)
    rd = Path(job.run_dir)
    rd.mkdir(parents=True, exist_ok=True)
    fd = os.open(rd / RunDir.LOG, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)  # C-level output (EGL, torch) lands there too
    os.close(fd)
    sys.stdout.reconfigure(line_buffering=True)
    sys.stderr.reconfigure(line_buffering=True)
    sys.exit(execute(job, threads))


# ----------------------------------------------------------------------------- local pool
@dataclass
class SweepReport:
    """What a sweep did: run dirs done, failed (with their log), skipped (with why), busy."""

    done: list[str] = field(default_factory=list)
    failed: list[tuple[str, str | None]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    busy: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not (self.failed or self.skipped or self.busy)

    def summary(self) -> str:
        """Plain-text summary, one line per problem."""
        lines = [f"{len(self.done)} done, {len(self.failed)} failed, {len(self.skipped)} skipped, "
                 f"{len(self.busy)} busy elsewhere"]
        lines += [f"  failed: {d} (log: {log})" for d, log in self.failed]
        lines += [f"  skipped: {d}: {why}" for d, why in self.skipped]
        lines += [f"  busy: {d} (another process trains it; `reproduce status` shows it)" for d in self.busy]
        return "\n".join(lines)


class Progress:
    """A tqdm bar over the sweep's env steps, its description counting runs done."""

    def __init__(self, jobs: list[Job], enabled: bool = True, every_s: float = 2.0):
        from tqdm import tqdm

        self.jobs, self.every_s, self._last = jobs, every_s, 0.0
        total = sum(j.budget for j in jobs)
        # A bar on a terminal; in a log file (a SLURM submitter's nohup.out) one line per finished run instead.
        self.lines = enabled and not sys.stderr.isatty()
        self.bar = tqdm(total=total or None, unit=" env steps", unit_scale=True, file=sys.stderr,
                        disable=not enabled or self.lines, mininterval=1.0, dynamic_ncols=True)
        self._done = {j.run_dir for j in jobs if job_dir(j).is_done()}
        self.update(force=True)

    def update(self, force: bool = False) -> None:
        """Re-read the run directories (at most every `every_s` seconds)."""
        if not force and time.time() - self._last < self.every_s:
            return
        self._last = time.time()
        finished = {j.run_dir for j in self.jobs if job_dir(j).is_done()}
        if self.lines:
            for run in sorted(finished - self._done):
                print(f"[sweep] finished {run} ({len(finished)}/{len(self.jobs)} runs done)", file=sys.stderr, flush=True)
        self._done, done = finished, len(finished)
        steps = sum(j.budget if job_dir(j).is_done() else min(job_dir(j).last_step(), j.budget)
                    for j in self.jobs if j.budget)
        self.bar.set_description(f"runs {done}/{len(self.jobs)} done", refresh=False)
        self.bar.update(steps - self.bar.n)  # respects mininterval

    def write(self, text: str) -> None:
        self.bar.write(text, file=sys.stdout)

    def close(self) -> None:
        self.update(force=True)
        self.bar.refresh()
        self.bar.close()


def dependency_verdict(job: Job, by_dir: dict[str, Job], failed: set[str], pending: set[str]) -> str | None:
    """None when the job may start, 'wait' while a dependency is still to run, else why it is skipped."""
    for dep in job.depends:
        if RunDir(dep, by_dir[dep].done_file if dep in by_dir else RunDir.DONE).is_done():
            continue
        if dep in failed:
            return f"its dependency {dep} did not finish in this sweep (failed, skipped or busy elsewhere)"
        if dep in pending:
            return "wait"
        return f"it depends on {dep}, which is neither finished nor part of this sweep"
    return None


def run_local(jobs: list[Job], workers: int = 1, threads: int = 0, retries: int = 1, progress: bool = True,
              poll_s: float = 0.5) -> SweepReport:
    """Run the jobs not yet done in at most `workers` spawned processes, dependencies first.

    A failed job is retried `retries` times in this call, then reported with its log. A job whose
    dependency failed is skipped. Killing this process kills its workers (PR_SET_PDEATHSIG);
    rerunning the same sweep resumes every run from its checkpoint.
    """
    ctx = mp.get_context("spawn")
    by_dir = {j.run_dir: j for j in jobs}
    report = SweepReport()
    todo: list[Job] = []
    for job in jobs:
        if job_dir(job).is_done():
            report.done.append(job.run_dir)
        else:
            todo.append(job)
    running: dict[str, tuple[Any, Job]] = {}
    attempts: dict[str, int] = {}
    failed: set[str] = set()
    bar = Progress(jobs, enabled=progress)
    try:
        while todo or running:
            pending = {j.run_dir for j in todo} | set(running)
            for job in list(todo):
                if len(running) >= max(1, workers):
                    break
                verdict = dependency_verdict(job, by_dir, failed, pending - {job.run_dir})
                if verdict == "wait":
                    continue
                todo.remove(job)
                if verdict is not None:
                    failed.add(job.run_dir)
                    report.skipped.append((job.run_dir, verdict))
                    bar.write(f"[sweep] skipped {job.name}: {verdict}")
                    continue
                attempts[job.run_dir] = attempts.get(job.run_dir, 0) + 1
                proc = ctx.Process(target=_worker_main, args=(job, threads), name=f"sweep:{job.name}")
                proc.start()
                running[job.run_dir] = (proc, job)
                bar.write(f"[sweep] started {job.name} (log: {job_dir(job) / RunDir.LOG})")
            if not running and todo:  # every job left waits on another one left: a dependency cycle
                for job in todo:
                    report.skipped.append((job.run_dir, "its dependencies wait on each other"))
                todo.clear()
            if running:
                mp.connection.wait([p.sentinel for p, _ in running.values()], timeout=poll_s)
            for rd, (proc, job) in list(running.items()):
                if proc.exitcode is None:
                    continue
                proc.join()
                del running[rd]
                if proc.exitcode == 0 and job_dir(job).is_done():
                    report.done.append(rd)
                    bar.write(f"[sweep] done {job.name}")
                elif proc.exitcode == BUSY:
                    failed.add(rd)  # its dependents cannot start in this sweep
                    report.busy.append(rd)
                    bar.write(f"[sweep] {job.name} is being trained by another process; left to it")
                else:
                    if job_dir(job).failure() is None:  # a crash (signal, OOM kill) writes nothing itself
                        job_dir(job).mark_failed(f"worker exited with code {proc.exitcode}")
                    if attempts[rd] <= retries:
                        bar.write(f"[sweep] {job.name} failed (exit {proc.exitcode}, log: {job_dir(job).log()}); retrying once")
                        todo.insert(0, job)
                    else:
                        failed.add(rd)
                        report.failed.append((rd, job_dir(job).log()))
                        bar.write(f"[sweep] {job.name} FAILED (exit {proc.exitcode}); log: {job_dir(job).log()}")
            bar.update()
    finally:
        for proc, _ in running.values():  # an interrupted sweep (Ctrl-C, an error) stops its workers
            proc.kill()
            proc.join()
        bar.close()
    return report

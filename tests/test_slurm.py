"""The SLURM backend on a real single-node SLURM (slurmctld + slurmd + munged started here, as root).

A tiny sweep (two smoke runs as one job array) goes through `reproduce fig3 --backend slurm`; one
task gets the time-out signal submitit's own test hook sends (`scancel --signal USR2`, what SLURM
sends `signal_delay_s` before a time limit), is requeued, and resumes from its checkpoint. The
daemons are stopped at the end. Needs root and Debian's slurm-wlm and munge (installed with apt
when missing); skipped with the reason otherwise.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slurm, pytest.mark.timeout(900)]

SWEEP = ["fig3", "--profile", "smoke", "--tasks", "walker_walk", "--methods", "moser", "mf_multiview"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ensure_packages() -> None:
    if shutil.which("slurmctld") and shutil.which("munged"):
        return
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        pytest.skip("SLURM is not installed and cannot be (needs root and apt-get: apt-get install slurm-wlm munge)")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "update", "-q"], ["apt-get", "install", "-y", "-q", "slurm-wlm", "munge"]):
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        if done.returncode != 0:
            pytest.skip(f"apt-get could not install slurm-wlm and munge: {done.stderr[-500:]}")


class LocalSlurm:
    """A one-node SLURM in a private folder (its own slurm.conf via SLURM_CONF, free ports)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.conf = folder / "slurm.conf"
        self.started_munged = False

    def start(self) -> None:
        """munged (unless running), then slurmctld and slurmd; waits until the node is idle."""
        f = self.folder
        for d in ("state", "spool"):
            (f / d).mkdir(parents=True, exist_ok=True)
        if subprocess.run(["pgrep", "-x", "munged"], capture_output=True).returncode != 0:
            for d in ("/run/munge", "/var/lib/munge", "/var/log/munge"):
                os.makedirs(d, exist_ok=True)
                shutil.chown(d, "munge", "munge")
            if not Path("/etc/munge/munge.key").exists():
                subprocess.run(["runuser", "-u", "munge", "--", "mungekey", "-c"], check=True)
            subprocess.run(["runuser", "-u", "munge", "--", "munged"], check=True)
            self.started_munged = True
        host = socket.gethostname().split(".")[0]
        mem_mb = int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20 * 0.8)
        self.conf.write_text("\n".join([
            "ClusterName=moser-test", f"SlurmctldHost={host}", "AuthType=auth/munge", "CredType=cred/munge",
            "ProctrackType=proctrack/linuxproc", "TaskPlugin=task/none", "SlurmUser=root", "SlurmdUser=root",
            "SelectType=select/cons_tres", "SelectTypeParameters=CR_Core_Memory", "MpiDefault=none",
            "JobAcctGatherType=jobacct_gather/none", "AccountingStorageType=accounting_storage/none",
            "ReturnToService=2", "SchedulerType=sched/backfill", "MinJobAge=30",
            "SchedulerParameters=sched_interval=2,bf_interval=2",  # a freed job starts in seconds, not a minute
            f"SlurmctldPort={_free_port()}", f"SlurmdPort={_free_port()}",
            f"StateSaveLocation={f / 'state'}", f"SlurmdSpoolDir={f / 'spool'}",
            f"SlurmctldPidFile={f / 'slurmctld.pid'}", f"SlurmdPidFile={f / 'slurmd.pid'}",
            f"SlurmctldLogFile={f / 'slurmctld.log'}", f"SlurmdLogFile={f / 'slurmd.log'}",
            f"NodeName={host} CPUs={os.cpu_count()} RealMemory={mem_mb} State=UNKNOWN",
            "PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP", ""]))
        os.environ["SLURM_CONF"] = str(self.conf)  # sbatch, squeue, scontrol and the jobs read it
        subprocess.run(["slurmctld", "-f", str(self.conf)], check=True)
        subprocess.run(["slurmd", "-f", str(self.conf)], check=True)
        deadline = time.time() + 60
        while time.time() < deadline:
            out = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True).stdout.split()
            if out and out[0] == "idle":
                return
            time.sleep(0.5)
        raise AssertionError("the SLURM node did not become idle:\n" + self.logs())

    def logs(self) -> str:
        return "\n".join(p.read_text()[-3000:] for p in self.folder.glob("*.log"))

    def stop(self) -> None:
        """Stop slurmd and slurmctld (and munged if started here), by their pid files."""
        pids = [self.folder / "slurmd.pid", self.folder / "slurmctld.pid"]
        if self.started_munged:
            pids.append(Path("/run/munge/munged.pid"))
        for pid_file in pids:
            try:
                os.kill(int(pid_file.read_text().split()[0]), signal.SIGTERM)
            except (OSError, ValueError):
                pass
        os.environ.pop("SLURM_CONF", None)


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    if sys.platform != "linux" or os.geteuid() != 0:
        pytest.skip("a private SLURM needs Linux and root (slurmd runs jobs as their user)")
    _ensure_packages()
    pytest.importorskip("submitit", reason="pip install 'moser-repro[slurm]'")
    cluster = LocalSlurm(tmp_path_factory.mktemp("slurm"))
    cluster.start()
    yield cluster
    cluster.stop()


def _job_state(job_id: str) -> str:
    return subprocess.run(["squeue", "-h", "-j", job_id, "-o", "%T"], capture_output=True, text=True).stdout


def _first_checkpoint_log(sweep: subprocess.Popen, run: Path, deadline: float, slurm: LocalSlurm) -> list[Path]:
    """Wait for the first mid-run checkpoint of `run` in its SLURM log; returns the log's path(s)."""
    while True:
        logs = list(run.glob("slurm-*.out"))
        if logs and "[checkpoint] env step 1,000" in logs[0].read_text():
            return logs
        assert sweep.poll() is None and time.time() < deadline, (sweep.stdout.read() if sweep.poll() is not None
                                                                 else "") + slurm.logs()
        time.sleep(0.5)


def _time_out_and_restart(job_id: str) -> None:
    """What submitit's SlurmJob._interrupt(timeout=True) sends, the signal of a coming time limit; then
    shorten the hold SLURM puts on a requeued job (about two minutes of BeginTime, measured on 22.05) so
    the test waits only for the resumed runs. Not to `now`: slurmd refuses a batch job launched within
    the second its old instance was killed in ("Job credential revoked"), and the requeued job FAILS."""
    subprocess.run(["scancel", job_id, "--signal", "USR2"], check=True)
    deadline = time.time() + 120
    while "PENDING" not in _job_state(job_id) and time.time() < deadline:
        time.sleep(0.5)
    subprocess.run(["scontrol", "update", f"JobId={job_id}", "StartTime=now+2"], check=True)


def _eval_steps(path: Path) -> list[int]:
    with open(path, newline="") as fh:
        return [int(float(r["step"])) for r in csv.DictReader(fh)]


@pytest.mark.slow  # 65 s of CI; the --runs-per-job 2 requeue below keeps SLURM's requeue and resume there
def test_slurm_sweep_requeues_a_timed_out_run_and_it_resumes(slurm: LocalSlurm, tmp_path: Path):
    cmd = [sys.executable, "-m", "reproduce", *SWEEP, "--backend", "slurm", "--cpus", "1", "--mem", "3",
           "--time", "20", "--poll-s", "2", "--no-progress"]
    t0 = time.time()
    sweep = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    moser = tmp_path / "runs/moser/walker_walk/smoke/default/seed0"
    try:
        deadline = time.time() + 300
        logs = _first_checkpoint_log(sweep, moser, deadline, slurm)
        job_id = logs[0].name.removeprefix("slurm-").removesuffix(".out")
        _time_out_and_restart(job_id)
        out, _ = sweep.communicate(timeout=600)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    wall = time.time() - t0
    assert sweep.returncode == 0, out + slurm.logs()
    assert "2 done, 0 failed" in out, out
    assert "resubmitting" not in out, out + slurm.logs()
    log = logs[0].read_text()
    assert "requeued, it resumes from its last checkpoint" in log, log[-3000:]
    assert "[resume]" in log and "from env step 1,000" in log, log[-3000:]
    err = (moser / f"slurm-{job_id}.err").read_text()
    assert f"Requeued job {job_id}" in err, err[-2000:]
    for run in (moser, tmp_path / "runs/mf_multiview/walker_walk/smoke/default/seed0"):
        assert (run / "DONE").exists() and _eval_steps(run / "eval.csv") == [0, 1000, 2000]
    assert (tmp_path / "runs/slurm/fig3/submitted.json").exists()  # submitit's folder is kept
    results = tmp_path / "results/fig3.csv"
    if results.exists():  # reproduce.results.collect is there: one row per (run, step), none missing
        with open(results, newline="") as fh:
            keys = Counter((r["method"], r["seed"], int(float(r["step"]))) for r in csv.DictReader(fh))
        assert set(keys) == {(m, "0", s) for m in ("moser", "mf_multiview") for s in (0, 1000, 2000)}
        assert set(keys.values()) == {1}
    print(f"SLURM sweep with one requeue: {wall:.0f} s")


def test_two_runs_in_one_job_are_requeued_together_and_both_resume(slurm: LocalSlurm, tmp_path: Path):
    """--runs-per-job 2: both runs of the sweep train in one SLURM task, one process each; the
    time-limit signal mid-run requeues the task and each run resumes from its own checkpoint."""
    cmd = [sys.executable, "-m", "reproduce", *SWEEP, "--backend", "slurm", "--cpus", "2", "--mem", "5",
           "--time", "20", "--poll-s", "2", "--no-progress", "--runs-per-job", "2"]
    sweep = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    moser = tmp_path / "runs/moser/walker_walk/smoke/default/seed0"
    multiview = tmp_path / "runs/mf_multiview/walker_walk/smoke/default/seed0"
    try:
        deadline = time.time() + 400
        logs = _first_checkpoint_log(sweep, moser, deadline, slurm)  # in the task's one log
        job_id = logs[0].name.removeprefix("slurm-").removesuffix(".out")
        assert (multiview / logs[0].name).is_symlink()  # the same task: its log is linked into both runs
        _time_out_and_restart(job_id)
        out, _ = sweep.communicate(timeout=600)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 0, out + slurm.logs()
    assert "2 done, 0 failed" in out and "1 tasks of up to 2 runs" in out, out
    # the requeued job itself resumed them, not a second submission
    assert "resubmitting" not in out, out + slurm.logs()
    log = logs[0].read_text()
    assert "requeued, they resume from their last checkpoints" in log, log[-3000:] + out
    assert f"[resume] {Path('runs/moser/walker_walk/smoke/default/seed0')} from env step 1,000" in log, log[-3000:] + out
    assert f"[resume] {Path('runs/mf_multiview/walker_walk/smoke/default/seed0')} from env step" in log, log[-3000:] + out
    for run in (moser, multiview):
        assert (run / "DONE").exists() and _eval_steps(run / "eval.csv") == [0, 1000, 2000]


_FAKE_SQUEUE = r'''#!{python}
"""squeue as SLURM 22.05 documents it: -t picks the states shown; without it, pending, running and
completing only. Each call reads the next state of job 41 from {states} (the last one repeats)."""
import json, sys
from pathlib import Path
path = Path({states!r})
states = json.loads(path.read_text())
state = states.pop(0) if len(states) > 1 else states[0]
path.write_text(json.dumps(states))
Path({calls!r}).open("a").write(state + "\n")
argv = sys.argv[1:]
shown = argv[argv.index("-t") + 1].upper().split(",") if "-t" in argv else ["PD", "R", "CG"]
if "ALL" in shown or state in shown:
    print("41")
'''


def test_a_job_between_requeue_and_restart_is_still_waited_for(tmp_path: Path, monkeypatch):
    """The sweep's wait at its call site, against an squeue that filters states as SLURM's does: a job
    in REQUEUED then REQUEUE_HOLD for several polls is still in the queue; only once it has ended
    (COMPLETED, which squeue leaves out) does the wait return. squeue's default states miss both
    requeue states, and the wave was taken for ended and resubmitted beside its own requeue."""
    pytest.importorskip("submitit", reason="pip install 'moser-repro[slurm]'")
    from reproduce.sweep.jobs import Job, Progress
    from reproduce.sweep.slurm import _watch

    states, calls = tmp_path / "states.json", tmp_path / "calls.txt"
    sequence = ["R", "RQ", "RQ", "RQ", "RH", "RH", "PD", "R", "CD"]
    states.write_text(json.dumps(sequence))
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "squeue"
    fake.write_text(_FAKE_SQUEUE.format(python=sys.executable, states=str(states), calls=str(calls)))
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    job = Job(run_dir=str(tmp_path / "runs/moser/walker_walk/smoke/default/seed0"), target="m:f")
    _watch({job.run_dir: (job, "41")}, Progress([job], enabled=False), poll_s=0.0)
    seen = calls.read_text().split()
    # Every state was polled, and the wait ended on the two polls after the job left the queue.
    assert seen == sequence + ["CD"], seen

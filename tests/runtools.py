"""Helpers the training tests share: the real `reproduce train` entry point in a subprocess, CSV
rows without timing columns, and a kill -9 once a given line has been printed."""
from __future__ import annotations

import csv
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

TIMING = {"wall_s", "steps_per_s"}  # the only columns allowed to differ between identical runs


def rows(path: Path) -> list[dict[str, str]]:
    """A run CSV's rows, timing columns dropped."""
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(fh)]


def train_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "reproduce", "train", *args]


def run_train(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """`reproduce train ARGS` to the end; fails the calling test with stderr on a non-zero exit."""
    done = subprocess.run(train_cmd(*args), capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return done


def kill_after(marker: str, *args: str, delay: float = 1.0, timeout: float = 300) -> str:
    """Start `reproduce train ARGS`, kill -9 it `delay` s after it prints a line containing
    `marker`; returns what it printed."""
    proc = subprocess.Popen(train_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True).start()
    deadline = time.time() + timeout
    while not any(marker in line for line in lines):
        if proc.poll() is not None or time.time() > deadline:
            proc.kill()
            raise AssertionError(f"run ended before printing {marker!r}:\n" + "".join(lines)[-3000:])
        time.sleep(0.02)
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return "".join(lines)


def check_kill_and_resume(args: list[str], run: Path, reference: Path, checkpoint_step: str) -> None:
    """Kill -9 a run just after its checkpoint at `checkpoint_step` (e.g. '1,000'), rerun the
    same command, and check that it resumed from there and wrote exactly the reference's rows."""
    kill_after(f"[checkpoint] env step {checkpoint_step}", *args, "--run-dir", str(run))
    assert not (run / "DONE").exists()
    resumed = run_train(*args, "--run-dir", str(run))
    assert "[resume]" in resumed.stdout and f"from env step {checkpoint_step}" in resumed.stdout, resumed.stdout[-2000:]
    # None lost, none duplicated, identical values (CPU).
    for name in ("train.csv", "eval.csv"):
        assert rows(run / name) == rows(reference / name), name
    again = run_train(*args, "--run-dir", str(run))  # a finished run does nothing
    assert "[done]" in again.stdout and rows(run / "eval.csv") == rows(reference / "eval.csv")


class lock_held_elsewhere:
    """Hold a run directory's lock from another process for the `with` block, as a sweep worker
    or a second `reproduce train` would (this process's own holds are re-entrant, so a test must
    not take the lock itself to play "another process")."""

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)

    def __enter__(self) -> Path:
        code = ("import sys; from harness.rundir import RunDir\n"
                f"with RunDir({str(self.run_dir)!r}).lock() as held:\n"
                "    print('held' if held else 'busy', flush=True); sys.stdin.readline()\n")
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "held"
        return self.run_dir

    def __exit__(self, *exc) -> None:
        self.proc.communicate("\n", timeout=30)

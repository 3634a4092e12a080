"""The one error boundary of `reproduce` (reproduce/cli.py): every error is one line and exit 2, a
closed pipe ends quietly, --debug shows the traceback; nothing the user has is changed."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from reproduce import cli


def _run(*args: str, stdin_pipe_head: bool = False) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != cli.DEBUG_ENV} | {"MUJOCO_GL": "egl"}
    cmd = [sys.executable, "-m", "reproduce", *args]
    if stdin_pipe_head:  # `reproduce ... | head -1`: the reader closes the pipe after one line
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        proc.stdout.readline()
        proc.stdout.close()
        err = proc.stderr.read().decode()
        proc.wait(timeout=120)
        return subprocess.CompletedProcess(cmd, proc.returncode, "", err)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def _tree_hash(root: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.is_file():
            h.update(str(path.relative_to(root)).encode() + path.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize("args", [["list"], ["list", "methods"], ["train", "--preset", "smoke", "--print-config"],
                                  ["fig3", "--profile", "paper", "--dry-run"]])
def test_a_closed_pipe_ends_quietly(args):
    done = _run(*args, stdin_pipe_head=True)
    assert done.returncode == 0 and "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr, done.stderr


def test_an_error_is_one_line_and_debug_shows_the_traceback(tmp_path: Path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "fig3.csv").write_text("experiment,method\nfig3,moser\n")  # a results CSV without its columns
    before = _tree_hash(results)
    done = _run("plot", "fig3", "--from", str(results / "fig3.csv"), "--out", str(tmp_path / "fig"))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and lines[0].startswith("reproduce plot"), done.stderr
    assert "Traceback" not in done.stderr and _tree_hash(results) == before
    debug = _run("plot", "fig3", "--from", str(results / "fig3.csv"), "--out", str(tmp_path / "fig"), "--debug")
    assert debug.returncode != 0


def test_unexpected_errors_name_their_type_and_the_debug_flag(monkeypatch, capsys):
    def boom(argv):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(cli, "_dispatch", boom)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    assert cli.main(["claims"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "reproduce claims: error: division by zero (ZeroDivisionError; rerun with --debug for the traceback)"
    monkeypatch.setenv(cli.DEBUG_ENV, "1")
    with pytest.raises(ZeroDivisionError):
        cli.main(["claims"])


def test_domain_errors_keep_their_message(monkeypatch, capsys):
    from harness.config import ConfigError

    def bad(argv):
        raise ConfigError("unknown preset 'huge'; valid: paper, small, smoke")

    monkeypatch.setattr(cli, "_dispatch", bad)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    assert cli.main(["train", "--preset", "huge"]) == 2
    assert capsys.readouterr().err.strip() == "reproduce train: error: unknown preset 'huge'; valid: paper, small, smoke"
    assert cli.one_line(KeyError("no such key")) == "no such key"  # without KeyError's quotes
    assert cli.one_line(ValueError("two\nlines")) == "two lines"


@pytest.mark.parametrize("command", ["rescore", "camera-course", "viewmap"])
def test_run_analyses_refuse_a_missing_run_in_one_line_named_by_their_command(command, tmp_path: Path):
    done = _run(command, str(tmp_path / "no-such-run"))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith(f"reproduce {command}: ") and "no-such-run" in lines[0], lines[0]

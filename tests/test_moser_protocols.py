"""MOSER as its authors ran it (docs/moser.md): the evaluation protocols at their call sites (the
trainer's evaluation and `reproduce rescore`), and old run directories resuming under the defaults
they were saved with."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from moser.config import PAPER_LITERAL, make_config
from reproduce.analyses.rescore import main as rescore_main
from runtools import rows, run_train

RUN = ["--task", "walker_walk", "--preset", "smoke", "--seed", "1", "total_env_steps=1000"]
START = (3.0, 90.0, -45.0)  # walker_walk's start pose (harness/envs/tasks.py PAPER_START)


@pytest.fixture(scope="module")
def learned_and_start(tmp_path_factory) -> tuple[Path, Path]:
    """The same smoke run twice, evaluated with the learned camera and with the camera at the start pose."""
    root = tmp_path_factory.mktemp("protocols")
    run_train(*RUN, "--run-dir", str(root / "learned"))
    run_train(*RUN, "eval_camera=start", "--run-dir", str(root / "start"))
    return root / "learned", root / "start"


def test_the_protocol_changes_the_evaluation_only(learned_and_start):
    learned, start = learned_and_start
    assert rows(learned / "train.csv") == rows(start / "train.csv")  # evaluation draws from its own streams
    for row in rows(start / "eval.csv"):
        for axis, value in zip(("d", "az", "el"), START):
            assert float(row[f"camera_{axis}"]) == pytest.approx(value) and float(row[f"final_camera_{axis}"]) == pytest.approx(value)
    moved = [abs(float(r["final_camera_d"]) - START[0]) for r in rows(learned / "eval.csv")]
    assert max(moved) > 0.1  # the learned camera does move, so the start rows above test something


def test_rescore_gives_the_runs_own_rows_under_each_protocol(learned_and_start, capsys):
    """'learned' on the final checkpoint repeats the run's last evaluation; 'start' repeats what a run
    evaluated at the start pose wrote, from a checkpoint that never saw that protocol."""
    learned, start = learned_and_start
    assert rescore_main([str(learned), "--method", "moser"]) == 0
    assert "the run's own evaluation" in capsys.readouterr().out
    got = {r["protocol"]: r for r in rows(learned / "rescore.csv")}
    assert set(got) == {"learned", "start"}
    for protocol, source in (("learned", learned), ("start", start)):
        last = rows(source / "eval.csv")[-1]
        for key in ("step", "return", "final_camera_d", "final_camera_az", "camera_d"):
            assert float(got[protocol][key]) == pytest.approx(float(last[key]), rel=1e-5), (protocol, key)
    assert float(got["start"]["run_return"]) == pytest.approx(float(rows(learned / "eval.csv")[-1]["return"]), rel=1e-5)
    assert rescore_main([str(learned), "--method", "moser", "--protocol", "start"]) == 0
    assert [r["protocol"] for r in rows(learned / "rescore.csv")] == ["learned", "start"]  # a rerun replaces its rows


def test_rescore_refuses_what_is_not_a_run(tmp_path, capsys):
    assert rescore_main([str(tmp_path), "--method", "moser"]) == 2
    assert "not a run directory" in capsys.readouterr().err
    (tmp_path / "config.json").write_text("{}")
    assert rescore_main([str(tmp_path)]) == 2
    assert "--method" in capsys.readouterr().err


def test_a_run_saved_under_the_old_defaults_resumes_under_them(tmp_path):
    """A run saved before learning math 3 holds the paper-literal values; the same command, rerun
    with today's defaults, resumes it under its own, and says so."""
    run = tmp_path / "old"
    run_train(*RUN, *PAPER_LITERAL, "--run-dir", str(run))
    saved = json.loads((run / "config.json").read_text())
    for key in ("eval_camera", "logger"):  # what a pre-change config.json lacks
        saved.pop(key, None)
    (run / "config.json").write_text(json.dumps(saved))
    (run / "DONE").unlink()
    resumed = run_train(*RUN[:-1], "total_env_steps=2000", "--run-dir", str(run))
    assert "[resume] this run keeps the defaults it was saved with" in resumed.stdout
    assert "intrinsic.amim_form='posterior_entropy'" in resumed.stdout
    config = json.loads((run / "config.json").read_text())
    assert config["intrinsic"]["amim_form"] == "posterior_entropy" and config["sensory"]["log_std_min"] == -5.0
    assert config["sensory"]["terminal_on_reset"] is False
    assert [int(r["step"]) for r in rows(run / "eval.csv")] == [0, 1000, 2000]
    # An explicit choice is not a default: asking a new-default run for paper-literal is refused.
    fresh = tmp_path / "new"
    run_train(*RUN, "--run-dir", str(fresh))
    from harness.trainer import ConfigMismatchError, check_run_config

    with pytest.raises(ConfigMismatchError, match="amim_form"):
        check_run_config(fresh, make_config("smoke", [*PAPER_LITERAL, "total_env_steps=2000"], task="walker_walk", seed=1))


def test_the_defaults_are_the_releases_and_paper_literal_is_eq4():
    cfg, literal = make_config("small"), make_config("small", list(PAPER_LITERAL))
    assert (cfg.intrinsic.amim_form, cfg.sensory.log_std_min, cfg.sensory.log_std_max, cfg.sensory.terminal_on_reset) == (
        "info_gain", -2.0, 5.0, True)
    assert (literal.intrinsic.amim_form, literal.sensory.log_std_min, literal.sensory.log_std_max,
            literal.sensory.terminal_on_reset) == ("posterior_entropy", -5.0, 2.0, False)
    assert cfg.eval_camera == "learned"

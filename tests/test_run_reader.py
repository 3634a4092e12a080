"""One reader of run directories, and one config per run.

- A run directory written through harness.rundir (RunDir, CsvLog, the atomic writers) is found by
  `scan` and read back through RunDir (rows, config, environment, layout, final camera) by
  collection, `reproduce claims`' loading, `reproduce status` and camera.from_run, with the
  values written.
- Each sweep run's config is built once, from planning to the worker that trains it (collection's
  second look at the plan and `reproduce paper`'s experiments that share runs included), and the
  worker trains the config it would have built itself.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd
import pytest

from harness.config import to_dict
from harness.rundir import CsvLog, RunDir, atomic_write_json, scan
from reproduce.registry import RunSpec, method_config

EVAL_ROWS = [
    {"step": 0, "return": 1.5, "return_std": 0.5, "episodes": 2, "camera_d": 3.0, "camera_az": 90.0, "camera_el": -45.0,
     "final_camera_d": 3.0, "final_camera_az": 90.0, "final_camera_el": -45.0},
    {"step": 2000, "return": 7.25, "return_std": 1.0, "episodes": 2, "camera_d": 2.5, "camera_az": 93.5, "camera_el": -50.0,
     "final_camera_d": 1.75, "final_camera_az": 93.5, "final_camera_el": -52.25},
]


def _write_run(root: Path, method: str = "moser", task: str = "walker_walk", variant: str = "") -> RunDir:
    """A finished smoke run written as the trainer writes one (config.json, env.json, the CSVs, DONE)."""
    spec = RunSpec(method, task, 0, "smoke", variant=variant)
    rd = RunDir(spec.run_dir(str(root))).create()
    atomic_write_json(rd / RunDir.CONFIG, to_dict(method_config(method, "smoke", task=task, seed=0)))
    atomic_write_json(rd / RunDir.ENV, {"learning_math": 3, "learning_math_history": [2, 3]})
    for name, rows in ((RunDir.EVAL, EVAL_ROWS), (RunDir.TRAIN, [{"step": 1000, "return": 2.0, "wall_s": 9.5}])):
        log = CsvLog(rd / name, list(rows[0]))
        for row in rows:
            log.write(row)
        log.close()
    rd.mark_done(2000)
    return rd


def test_a_run_written_through_rundir_is_read_back_through_it(tmp_path: Path, monkeypatch, capsys):
    """A finished run written through harness.rundir, beside a folder not laid out as a run: scan finds
    the run alone, and collection, claims, status and camera.from_run read it through RunDir (the spies
    count it) with the values written."""
    from reproduce.analyses.rules import load_runs
    from reproduce.commands.experiment import status_main
    from reproduce.results.collect import collect

    root = tmp_path / "runs"
    rd = _write_run(root)
    (root / "moser/walker_walk/smoke/default/seedling").mkdir(parents=True)  # not laid out as a run: not found
    (root / "moser/walker_walk/smoke/default/seedling/config.json").write_text("{}")
    read: Counter = Counter()
    rows, layout = RunDir.rows, RunDir.layout

    def spy_rows(self, name, *args, **kwargs):
        read[Path(name).stem] += 1
        return rows(self, name, *args, **kwargs)

    def spy_layout(self):
        read["layout"] += 1
        return layout(self)

    monkeypatch.setattr(RunDir, "rows", spy_rows)
    monkeypatch.setattr(RunDir, "layout", spy_layout)

    assert [str(r) for r in scan(root)] == [str(rd)] and rd.layout().variant == ""
    assert rd.final_camera() == (1.75, 93.5, -52.25) and rd.config()["task"] == "walker_walk"

    read.clear()  # collection: the eval rows, every kept value as written
    tidy = pd.read_csv(collect("fig6", [RunSpec("moser", "walker_walk", 0, "smoke")], root=str(root), out=str(tmp_path / "res")))
    assert read["eval"] == 1
    assert tidy["step"].tolist() == [0, 2000] and tidy["final_camera_el"].tolist() == [-45.0, -52.25]

    read.clear()  # claims: scan, then the rows, layout, DONE and env.json of each run
    frame = load_runs(root, "smoke")
    assert read["eval"] == 1 and read["layout"] >= 1
    assert frame[["method", "task", "variant", "seed", "done", "math"]].drop_duplicates().values.tolist() == [
        ["moser", "walker_walk", "", 0, True, "2,3"]]
    assert frame["return"].tolist() == [1.5, 7.25]

    read.clear()  # status: scan, then the saved config's budget and the layout's method and profile
    assert status_main(["--runs", str(root)]) == 0
    out = capsys.readouterr().out
    assert read["layout"] >= 1 and "1 runs: 1 done" in out and f"{rd}  step 2,000 / 2,000" in out

    # camera.from_run: the same final camera, through the same reader
    read.clear()
    cfg = method_config("dreamerv2", "smoke", [f"camera.from_run={rd}"], task="walker_walk")
    assert cfg.camera.pose == (1.75, 93.5, -52.25) and read["eval"] == 1


def test_a_malformed_run_file_is_one_error_naming_it(tmp_path: Path):
    """The reader's refusals name the file and what is wrong with it."""
    from harness.rundir import RunFileError

    rd = _write_run(tmp_path / "runs")
    (rd / RunDir.EVAL).write_text("step,return\n0,abc\n")
    with pytest.raises(RunFileError, match=r"eval\.csv: column 'return' holds a non-number 'abc' \(data row 1\)"):
        rd.rows(RunDir.EVAL, ("step", "return"))
    with pytest.raises(RunFileError, match="has no final_camera_d/az/el in its last row"):
        rd.final_camera()
    (rd / RunDir.CONFIG).write_text("[1, 2]")
    with pytest.raises(RunFileError, match="holds no config"):
        rd.config()
    (rd / RunDir.CONFIG).unlink()
    with pytest.raises(RunFileError, match=r"is not a run directory \(no config\.json\)"):
        rd.config()
    assert rd.config(missing_ok=True) is None and rd.saved_config() is None


def test_each_runs_config_is_built_once_from_plan_to_worker(tmp_path: Path, monkeypatch):
    """fig5b (variants, one of them each task's own k: the default run), fig7 (a camera from another
    run, resolved when the run starts) and `reproduce paper`, each planned, planned again for
    collection, and every job's worker started."""
    import reproduce.registry as registry
    import reproduce.sweep.jobs as jobs_module
    from reproduce.commands.paper import planned
    from reproduce.hooks import Request, hooks_of

    built: Counter = Counter()
    real = registry.method_config

    def counting(name, preset="paper", overrides=None, **top):
        # the worker's threads=N aside: a worker building its run's config again is the same config twice
        key = (name, preset, tuple(o for o in overrides or () if not o.startswith("threads=")), tuple(sorted(top.items())))
        built[key] += 1
        return real(name, preset, overrides, **top)

    trained, current = [], {}  # current: the kwargs of the job whose worker runs
    for module in (registry, jobs_module):  # every caller that builds a run's config
        monkeypatch.setattr(module, "method_config", counting)
    monkeypatch.setattr(jobs_module, "run_method", lambda method, cfg, run_dir: trained.append((dict(current), cfg)))
    runs = tmp_path / "runs"
    source = _write_run(runs, task="quadruped_run")  # fig7's MOSER camera, finished
    started = 0
    for name, tasks in (("fig5b", ("cheetah_run", "walker_walk")), ("fig7", None)):
        req = Request(profile="smoke", tasks=tasks, runs=str(runs), results=str(tmp_path / "results"))
        jobs = hooks_of(name).jobs(name, req)
        hooks_of(name).runs(name, req)  # what collection plans after the sweep
        for job in jobs:
            if job.run_dir != str(source):
                current.update(dict(job.kwargs))
                jobs_module.load(job.target)(**dict(job.kwargs), threads=1)
                started += 1
        assert built and max(built.values()) == 1, f"{name}: configs built twice: {[k for k, n in built.items() if n > 1]}"
        built.clear()
    planned(Request(profile="smoke", runs=str(runs), results=str(tmp_path / "results")))
    assert built and max(built.values()) == 1, f"paper: configs built twice: {[k for k, n in built.items() if n > 1]}"

    assert len(trained) == started > 10
    for job, cfg in trained:  # the config the worker built itself before configs travelled with the jobs
        assert cfg == method_config(job["method"], job["profile"], [*job["overrides"], "threads=1"], task=job["task"],
                                    seed=job["seed"]), job["run_dir"]
    assert {cfg.camera.pose for _, cfg in trained if cfg.camera.from_run} == {(1.75, 93.5, -52.25)}


def test_a_run_of_another_method_is_named_not_diffed(tmp_path: Path):
    """Resuming MOSER's run with DrQ's config: one message that says it is another method's run,
    not a list of every differing field."""
    import json

    from harness.rundir import ConfigMismatchError, RunDir
    from moser.config import make_config
    from reproduce.registry import method_config

    run = tmp_path / "moser" / "walker_walk" / "smoke" / "default" / "seed0"
    run.mkdir(parents=True)
    from harness.config import to_dict

    (run / "config.json").write_text(json.dumps(to_dict(make_config("smoke"))))
    (run / "checkpoint.pt").write_bytes(b"trained")
    with pytest.raises(ConfigMismatchError) as caught:
        RunDir(run).check_config(method_config("drq", "smoke"))
    message = str(caught.value)
    assert "holds a run of another method (moser's, by its place in the layout)" in message
    assert "intrinsic" in message and "DrqConfig has not" in message
    RunDir(run).check_config(make_config("smoke"))  # its own method's config still resumes

"""Bad input, as a table: every case exits with its code, says one line that names the problem,
shows no traceback, and leaves a finished run directory and the results beside it unchanged
(compared by hash). All cases share one smoke run; argparse's own errors are one line too (the
CLI drops argparse's usage block and points to --help)."""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from reproduce import cli
from runtools import run_train

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "results"

# (argv, exit code, text the last stderr line must hold). {run}: a finished smoke MOSER run, {runs}: the
# root above it, {results}: a results folder (copies of the fixtures, claims.csv among them), {file}: a
# plain file, {tmp}: a scratch folder (with an empty folder {tmp}/empty_runs).
CASES = [
    # ----- reproduce train: names, numbers, types, camera, config groups
    (["train", "--task", "walker_fly", "--preset", "smoke"], 2, "unknown task 'walker_fly'"),
    (["train", "--method", "dreamer"], 2, "unknown method 'dreamer'"),
    (["train", "--preset", "giant"], 2, "unknown preset 'giant'"),
    (["train", "--preset", "smoke", "--seed", "-3"], 2, "seed must be an integer >= 0, got -3"),
    (["train", "--preset", "smoke", "seed=-3"], 2, "seed must be an integer >= 0"),
    (["train", "--preset", "smoke", "threads=-1"], 2, "threads must be an integer >= 0"),
    (["train", "--preset", "smoke", "threads=1.5"], 2, "takes an integer"),
    (["train", "--preset", "smoke", "sensor_every=abc"], 2, "'sensor_every' takes an integer or none, got 'abc'"),
    (["train", "--preset", "smoke", "sensor_every=0"], 2, "sensor_every (k) must be >= 1"),
    (["train", "--preset", "smoke", "camera.mjcf=1"], 2, "camera.mjcf picks a fixed view"),
    (["train", "--method", "dreamerv2", "--preset", "smoke", "camera.mjcf=99"], 2, "has no such MJCF camera; its cameras: 0='side'"),
    (["train", "--method", "dreamerv2", "--preset", "smoke", "camera.mjcf=side"], 2, "'camera.mjcf' takes an integer or none, got 'side'"),
    (["train", "--method", "drq", "--preset", "smoke", "camera.d_min=1"], 2, "a fixed view has none"),
    (["train", "--method", "mb_multiview", "--preset", "smoke", "camera.pose=3,90,-45"], 2, "do not apply to the 'multiview'"),
    (["train", "--preset", "smoke", "camera.pose=3,90"], 2, "camera.pose"),
    (["train", "--preset", "smoke", "camera.pose=50,90,-45"], 2, "camera.pose"),
    (["train", "--preset", "smoke", "camera.d_min=5"], 2, "above the start distance"),
    (["train", "--preset", "smoke", "camera.d_min=-1"], 2, "camera.d_min must be >= 0"),
    (["train", "--preset", "smoke", "camera.from_run=/nonexistent/run"], 2, "is not a finished run"),
    (["train", "--method", "dreamerv2", "--task", "cheetah_run", "--preset", "smoke", "camera.from_run={run}"], 2,
     "is a run of walker_walk, not of cheetah_run"),
    (["train", "--preset", "smoke", "motor.gamma=1.5"], 2, "motor.gamma must be in (0, 1], got 1.5"),
    (["train", "--preset", "smoke", "model.lr=nan"], 2, "model.lr must be a finite number, got nan"),
    (["train", "--preset", "smoke", "motor.actor_lr=-1e-4"], 2, "motor.actor_lr is a learning rate and must be >= 0"),
    (["train", "--preset", "smoke", "replay_capacity=100000000000"], 2, "replay_capacity=100000000000 is above"),
    (["train", "--preset", "smoke", "model.deter=0"], 2, "model.deter must be >= 1"),
    (["train", "--preset", "smoke", "intrinsic.amim=-1"], 2, "intrinsic.amim must be >= 0"),
    (["train", "--preset", "smoke", "intrinsic.amim_form=entropy"], 2, "posterior_entropy"),
    (["train", "--preset", "smoke", "sensory.reward_baseline=2"], 2, "reward_baseline"),
    (["train", "--preset", "smoke", "no_such_field=1"], 2, "unknown option 'no_such_field'"),
    (["train", "--preset", "smoke", "model=3"], 2, "option 'model' is a group"),
    (["train", "--preset", "smoke", "modeldeter"], 2, "must look like key=value"),
    (["train", "--preset", "smoke", "device=tpu"], 2, "device='tpu' is not one of"),
    (["train", "--preset", "smoke", "precision=fp8"], 2, "precision='fp8' is not one of"),
    (["train", "--preset", "smoke", "render_quality=ultra"], 2, "render_quality='ultra' is not one of"),
    (["train", "--preset", "smoke", "out_of_bounds=wrap"], 2, "out_of_bounds='wrap' is not one of"),
    (["train", "--preset", "smoke", "save_video=maybe"], 2, "takes true/false"),
    (["train", "--preset", "smoke", "total_env_steps=0"], 2, "total_env_steps must be >= 1"),
    (["train", "--preset", "smoke", "eval_episodes=0"], 2, "eval_episodes must be >= 1"),
    (["train", "--preset", "smoke", "sensor_scale=0,1,1"], 2, "sensor_scale must be"),
    (["train", "--preset", "smoke", "sensor_scale=1,2"], 2, "sensor_scale must be"),
    (["train", "--method", "sugarl", "--preset", "smoke", "fovea.size=100"], 2, "fovea"),
    (["train", "--method", "drq", "--preset", "smoke", "joint=true"], 2, "mf_joint"),
    (["train", "--preset", "smoke", "--run-dir", "{run}", "model.deter=64"], 3, "different config (model.deter"),
    (["train", "--preset", "smoke", "--run-dir", "{file}/run"], 2, "{file}"),
    (["train", "--preset", "smoke", "--variant", "nope"], 2, "unknown variant 'nope'; valid: startpose, paper-literal"),
    (["train", "--preset", "smoke", "eval_camera=fixed"], 2, "eval_camera='fixed' is not one of learned, start"),
    (["rescore", "{tmp}"], 2, "is not a run directory (no config.json)"),
    (["rescore", "{run}", "--episodes", "0"], 2, "--episodes must be in 1..1000"),
    # ----- experiments (sweeps)
    (["fig9"], 2, "unknown command 'fig9'"),
    (["fig3", "--profile", "huge", "--dry-run"], 2, "invalid choice: 'huge' (choose from 'smoke', 'small', 'paper')"),
    (["fig3", "--tasks", "walker_run", "--dry-run"], 2, "unknown task 'walker_run'"),
    (["fig3", "--methods", "dreamer", "--dry-run"], 2, "unknown method 'dreamer'"),
    (["fig3", "--methods", "drq", "--dry-run"], 2, "method 'drq' is not part of fig3"),
    (["fig3", "--workers", "0", "--dry-run"], 2, "--workers"),
    (["fig3", "--workers", "-2", "--dry-run"], 2, "--workers"),
    (["fig3", "--threads-per-worker", "-1", "--dry-run"], 2, "--threads-per-worker"),
    (["fig3", "--seeds", "0", "--dry-run"], 2, "--seeds must be >= 1"),
    (["fig3", "--backend", "cloud", "--dry-run"], 2, "invalid choice: 'cloud'"),
    (["fig3", "--backend", "slurm", "--time", "-5", "--dry-run"], 2, "--time"),
    (["fig3", "--backend", "slurm", "--cpus", "0", "--dry-run"], 2, "argument --cpus: 0 is below 1"),
    (["fig3", "--backend", "slurm", "--mem", "0", "--dry-run"], 2, "argument --mem: 0 is below 0.001"),
    (["fig3", "--backend", "slurm", "--gpus", "-1", "--dry-run"], 2, "argument --gpus: -1 is below 0"),
    (["fig3", "--backend", "slurm", "--array-parallelism", "0", "--dry-run"], 2, "--array-parallelism: 0 is below 1"),
    (["fig3", "--seeds", "two", "--dry-run"], 2, "argument --seeds: invalid int value: 'two'"),
    (["fig3", "--profile", "smoke", "--runs", "{file}/runs"], 2, "--runs"),
    (["fig3", "--profile", "smoke", "--results", "{file}/results", "--runs", "{tmp}/runs"], 2, "--results"),
    # An empty or mistyped --runs never replaces a result (the fixture's fig3.csv is hashed before and after).
    (["fig3", "--profile", "smoke", "--collect-only", "--runs", "{tmp}/no_runs", "--results", "{results}",
      "--figures", "{tmp}/f"], 2, "none of the 24 runs of fig3 has logged an evaluation under"),
    (["ablation", "--remove", "foo", "--dry-run"], 2, "unknown part 'foo'; valid: vwm"),
    (["fig3", "--profile", "smoke", "--dry-run", "--bench", "{tmp}/no_bench"], 2, "--bench {tmp}/no_bench is not a folder"),
    (["paper", "--profile", "smoke", "--dry-run", "--bench", "{tmp}/no_bench"], 2, "is not a folder; give the folder of benchmark"),
    (["report", "--results", "{tmp}/no_results", "--out", "{tmp}/r/report.html"], 2, "--results {tmp}/no_results is not a folder"),
    (["status", "fig9"], 2, "unknown experiment 'fig9'"),
    (["status", "fig3", "--profile", "huge"], 2, "invalid choice: 'huge'"),
    # ----- plot, report, claims: the CSVs are checked
    (["plot", "fig9", "--from", "{results}"], 2, "unknown experiment 'fig9'"),
    (["plot", "fig3", "--from", "/nonexistent.csv"], 2, "does not exist"),
    (["plot", "fig3", "--from", "{results}/fig6.csv", "--out", "{tmp}/p"], 2, "holds results of fig6, not of fig3"),
    (["plot", "fig4", "--from", "{results}/fig3.csv", "--out", "{tmp}/p"], 2, "holds results of fig3"),
    (["plot", "fig6", "--from", "{tmp}/fig6_nofinal.csv", "--out", "{tmp}/p"], 2, "lacks the column(s) ['final_camera_d'"),
    (["plot", "fig3", "--from", "{tmp}/garbage.csv", "--out", "{tmp}/p"], 2, "garbage.csv"),
    (["plot", "fig3", "--from", "{results}", "--reps", "0"], 2, "--reps must be >= 1"),
    (["plot", "fig3", "--from", "{results}", "--out", "{file}/figs"], 2, "cannot write to"),
    (["report", "--results", "{results}", "--out", "{file}/r/report.html"], 2, "cannot write to"),
    (["claims", "--profile", "huge"], 2, "invalid choice: 'huge'"),
    # No finished run found (missing, empty or mistyped --runs, the wrong --profile) writes no claims table,
    # nor does a table with fewer runs behind a claim than the claims.csv it replaces ({results} is hashed).
    (["claims", "--runs", "{tmp}/no_runs", "--results", "{results}", "--figures", "{results}"], 2,
     "{tmp}/no_runs is not a folder (looked for {tmp}/no_runs/*/*/small/*/seed*/eval.csv with a DONE beside it)"),
    (["claims", "--runs", "{tmp}/empty_runs", "--results", "{results}", "--figures", "{results}"], 2,
     "no finished run under {tmp}/empty_runs/: looked for {tmp}/empty_runs/*/*/small/*/seed*/eval.csv"),
    (["claims", "--runs", "{run}", "--profile", "smoke", "--results", "{results}", "--figures", "{results}"], 2,
     "no finished run under {run}/: looked for {run}/*/*/smoke/*/seed*/eval.csv"),
    (["claims", "--runs", "{runs}", "--results", "{results}", "--figures", "{results}"], 2,
     "no finished run under {runs}/: looked for {runs}/*/*/small/*/seed*/eval.csv"),
    (["claims", "--runs", "{runs}", "--profile", "smoke", "--results", "{results}", "--figures", "{results}"], 2,
     "fewer runs behind"),
    # ----- analyses and tools
    (["viewmap", "/nonexistent/run"], 2, "/nonexistent/run is not a directory; give a run directory"),
    (["viewmap", "{run}", "--distances", "1,12"], 2, "distance 12.0 not in [0.0, 10.0]"),
    (["viewmap", "{run}", "--steps", "600"], 2, "--steps must be in [1, 501]"),
    (["viewmap", "{run}", "--out", "{file}/vm"], 2, "cannot write to"),
    (["views", "--tasks", "foo"], 2, "unknown task 'foo'"),
    (["views", "--tasks", "walker_walk", "--size", "100000"], 2, "image size 100000 is above 8192 px"),
    (["train", "--method", "drq", "--preset", "smoke", "--run-dir", "{run}"], 3, "holds a run of another method (moser's"),
    (["paper", "--profile", "nope"], 2, "invalid choice: 'nope' (choose from 'smoke', 'small', 'paper')"),
    (["mine", "/nonexistent.npz"], 2, "nonexistent.npz"),
    (["fig1", "--profile", "huge"], 2, "invalid choice: 'huge'"),
    (["list", "--bogus"], 2, "unrecognized arguments: --bogus"),
]


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def place(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_input")
    run = root / "runs" / "moser" / "walker_walk" / "smoke" / "default" / "seed0"
    run_train("--preset", "smoke", "--run-dir", str(run), "total_env_steps=1000")
    results = root / "results"
    shutil.copytree(FIXTURES, results)
    (root / "a_file").write_text("not a folder\n")
    scratch = root / "scratch"
    (scratch / "empty_runs").mkdir(parents=True)
    lines = (FIXTURES / "fig6.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, c in enumerate(header) if not c.startswith("final_camera")]
    (scratch / "fig6_nofinal.csv").write_text("\n".join(",".join(row.split(",")[i] for i in keep) for row in lines) + "\n")
    (scratch / "garbage.csv").write_bytes(b"\x00\x01\xff not,a\ncsv\x00")
    before = {"run": _digest(run), "results": _digest(results)}
    yield {"run": str(run), "runs": str(root / "runs"), "results": str(results), "file": str(root / "a_file"),
           "tmp": str(scratch)}
    assert {"run": _digest(run), "results": _digest(results)} == before, "a bad input changed the run or the results"


def test_the_table_has_sixty_cases():
    assert len(CASES) >= 60 and len({tuple(c[0]) for c in CASES}) == len(CASES)


@pytest.mark.parametrize("argv, code, text", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_input_is_one_line_and_changes_nothing(place, argv, code, text, capsys, monkeypatch):
    monkeypatch.chdir(place["tmp"])
    argv = [a.format(**place) for a in argv]
    try:
        got = cli.main(argv)
    except SystemExit as exit_:  # argparse's own errors
        got = exit_.code
    assert got == code, capsys.readouterr().err
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert lines, f"no message for {argv}"
    assert len(lines) == 1, f"{len(lines)} lines for {argv}:\n{err}"
    assert text.format(**place) in lines[0], err


@pytest.mark.parametrize("call, error, text", [
    (lambda: __import__("reproduce.registry", fromlist=["x"]).method_config("drq", "smoke", "lr=1"),
     "ConfigError", "overrides must be a list of 'key=value' strings"),
    (lambda: __import__("harness.envs", fromlist=["x"]).make_env("walker_walk", variant="nope"),
     "ValueError", "'active', 'fixed', 'multiview', 'fovea'"),
    (lambda: __import__("reproduce.figures.draw", fromlist=["x"]).draw("fig3", __import__("pandas").DataFrame()),
     "PlotError", "the results frame of 'fig3' has no rows"),
], ids=["method_config-string", "make_env-variant", "draw-empty"])
def test_python_bad_input_is_one_named_error(call, error, text):
    """From Python too: the error's type and message name the problem (not a bare KeyError or AttributeError)."""
    with pytest.raises(Exception) as caught:
        call()
    assert type(caught.value).__name__ == error and text in str(caught.value), repr(caught.value)

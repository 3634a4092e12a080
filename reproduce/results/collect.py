"""Result collection: every run CSV of an experiment gathered into one tidy long-format CSV.

`collect(experiment, runs)` reads each run's eval.csv (or train.csv for the experiments whose
`source` is 'train': alpha, intrinsic) and writes results/<experiment>.csv with one row per run
CSV row: experiment, method, label, variant, task, seed, profile, step, then the value columns.
Figures and tables (reproduce/figures/draw.py) read only these files. Run directories are read
through harness.rundir.RunDir (its `rows` and `config`). Imports neither torch nor dm_control.

Error policy: a run with no CSV yet, or a CSV with a header and no rows, is skipped and listed
in one log line (a sweep in progress is normal); a CSV that is present but unreadable or
malformed (no `step`/`return` column, non-numbers) is an error that names the file, because a
figure silently missing a run would mislead.
"""
from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from harness.rundir import RunDir, RunFileError
from reproduce.experiments import get_experiment
from reproduce.registry import ABLATIONS, METHODS, RunSpec

KEY_COLUMNS = ["experiment", "method", "label", "variant", "task", "seed", "profile", "step"]
VALUE_COLUMNS = {
    "eval": ["return", "return_std", "return_min", "return_max", "episodes", "camera_d", "camera_az", "camera_el",
             "final_camera_d", "final_camera_az", "final_camera_el"],
    "train": ["sensor_alpha", "r_amim", "r_nfp", "r_frm", "sensor_reward", "sensor_out_of_bounds", "return",
              "inverse_loss", "motor_action_var"],
}
"""The run-CSV columns kept per source (eval: a subset of harness.trainer.EVAL_COLUMNS; train: of TRAIN_COLUMNS, the MOSER agent's metrics (moser.agent) and SUGARL's (baselines/sugarl.py); a column a run lacks is NaN)."""
REQUIRED = ("step", "return")
"""Columns a run CSV must have; a missing optional column becomes NaN."""


class ResultsError(ValueError):
    """A run CSV or a results CSV that is unreadable or malformed; the message names the file."""


class MissingResultsError(ResultsError, FileNotFoundError):
    """A results CSV that does not exist yet; the message names the command that creates it."""


def variant_label(method: str, variant: str = "") -> str:
    """Figure label of a (method, variant): 'MOSER', 'w/o AMIM', 'k=4', 'DreamerV2 (MOSER camera)'."""
    label = METHODS[method].label if method in METHODS else method
    if not variant:
        return label
    if variant.startswith("-") and variant[1:] in ABLATIONS:
        return ABLATIONS[variant[1:]][1].split(":")[0]
    if variant.startswith("k="):
        return variant
    if variant == "moser-camera":
        return f"{label} (MOSER camera)"
    return f"{label} ({variant})"


def run_values(run_dir: str | Path | RunDir, source: str = "eval") -> pd.DataFrame | None:
    """The kept columns (VALUE_COLUMNS[source]) of a run's <source>.csv, as floats, a column the run
    lacks NaN; None when it has no rows yet. ResultsError naming the file when it is unreadable or
    malformed (RunDir.rows, the one reader of run CSVs)."""
    keep = ["step", *VALUE_COLUMNS[source]]
    try:
        frame = RunDir(run_dir).rows(source, needed=REQUIRED, numbers=tuple(keep))
    except RunFileError as err:
        raise ResultsError(str(err)) from None
    if frame is None or frame.empty:
        return None
    return frame.reindex(columns=keep)


@dataclass(frozen=True)
class RunRecord:
    """One run directory as read by read_run: its saved config and its two CSVs, every column."""

    run_dir: Path
    config: Any
    """The method's config object when read_run was given the method, else the config.json dict."""
    train: pd.DataFrame
    eval: pd.DataFrame


def read_run(run_dir: str | Path, method: str | None = None) -> RunRecord:
    """A run directory's config.json (as `method`'s config class when given) and its train.csv and
    eval.csv (empty frames before their first row); ResultsError naming the file that is missing or bad."""
    rd = RunDir(run_dir)
    try:
        config = rd.config()
    except RunFileError as err:
        make = ("`reproduce train --run-dir DIR` makes one" if not (rd / RunDir.CONFIG).exists()
                else "the run's `reproduce train` command rewrites it")
        raise ResultsError(f"{err}; {make}") from None
    if method is not None:
        from harness.config import from_dict
        from reproduce.registry import get_method, load

        config = from_dict(config, load(get_method(method).config))
    frames = {}
    for name in ("train", "eval"):
        try:
            frame = rd.rows(name, numbers=())
        except RunFileError as err:
            raise ResultsError(str(err)) from None
        frames[name] = pd.DataFrame() if frame is None else frame
    return RunRecord(rd.path, config, frames["train"], frames["eval"])


def gather(experiment: str, runs: list[RunSpec], root: str = "runs"
           ) -> tuple[pd.DataFrame, list[str], dict[tuple, str]]:
    """The tidy frame of `runs` (the columns of results/<experiment>.csv), the run CSVs skipped
    (no rows yet) and the unreadable ones: {run key (method, variant, task, seed, profile): why}."""
    source = get_experiment(experiment).source
    parts, skipped, unreadable = [], [], {}
    for run in dict.fromkeys(runs):
        path = Path(run.run_dir(root)) / f"{source}.csv"
        try:
            frame = run_values(run.run_dir(root), source)
        except ResultsError as err:  # one broken run must not cost the others (or its own old rows)
            unreadable[(run.method, run.shown_variant, run.task, run.seed, run.profile)] = str(err)
            continue
        if frame is None:
            skipped.append(str(path))
            continue
        keys = {"experiment": experiment, "method": run.method, "label": variant_label(run.method, run.shown_variant),
                "variant": run.shown_variant, "task": run.task, "seed": run.seed, "profile": run.profile}
        parts.append(frame.assign(**keys))
    columns = KEY_COLUMNS + VALUE_COLUMNS[source]
    if not parts:
        return pd.DataFrame(columns=columns), skipped, unreadable
    tidy = pd.concat(parts, ignore_index=True)[columns]
    tidy["step"] = tidy["step"].astype("int64")
    return tidy, skipped, unreadable


RUN_KEY = ["method", "variant", "task", "seed", "profile"]
"""The columns that name a run in a results CSV."""


def _previous(path: Path, columns: list[str]) -> tuple[pd.DataFrame, list[tuple]]:
    """The rows of an existing results CSV (in `columns`) and each row's run key (RUN_KEY values,
    seed an int); empty when there is no such file or it cannot be read as one."""
    empty = pd.DataFrame(columns=columns), []
    if not path.exists():
        return empty
    try:
        old = pd.read_csv(path, dtype={"variant": str, "label": str})
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return empty
    if any(c not in old.columns for c in RUN_KEY):
        return empty
    old["variant"] = old["variant"].fillna("")
    try:
        keys = [(m, v, t, int(sd), pr) for m, v, t, sd, pr in old[RUN_KEY].itertuples(index=False)]
    except (TypeError, ValueError):  # a seed that is not a number: not a results CSV of ours
        return empty
    return old.reindex(columns=columns), keys


class UnwritableError(ResultsError):
    """An output folder that cannot be created or written."""


def check_writable(folder: str | Path, option: str) -> Path:
    """Make `folder` (and its parents) and prove a file can be written there, before long work
    starts; UnwritableError naming the folder and the option that sets it otherwise."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-check.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise UnwritableError(f"cannot write to {folder} ({err.strerror or err}); give a writable {option}") from None
    return folder


def write_text_atomic(text: str, path: Path) -> None:
    """Write `text` to `path` through a temporary file in the same folder and os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would hide results from colleagues on a shared machine
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_csv_atomic(frame: pd.DataFrame, path: Path) -> None:
    """Write `frame` to `path` atomically (write_text_atomic)."""
    write_text_atomic(frame.to_csv(index=False), path)


def collect(experiment: str, runs: list[RunSpec], root: str = "runs", out: str = "results", replace: bool = False,
            report: dict | None = None) -> Path:
    """Gather `runs`' CSVs into <out>/<experiment>.csv (atomically) and return its path.

    Runs without a CSV (or with a header only) are skipped and named in one line on stderr. A run
    whose CSV cannot be read is named too, and the rows the previous <experiment>.csv held for it
    are kept: results never shrink because one file broke. With no run to collect at all, nothing
    is written (ResultsError naming the folder). Rows of the previous file for runs not gathered now
    are kept unless `replace`: an empty or mistyped --runs never replaces a result. `report`, when
    given, receives 'unreadable' (why, per run whose CSV could not be read) and 'skipped'.
    """
    tidy, skipped, unreadable = gather(experiment, runs, root)
    if report is not None:
        report.update(unreadable=list(unreadable.values()), skipped=list(skipped))
    path = Path(out) / f"{experiment}.csv"
    if tidy.empty and not unreadable:
        source = get_experiment(experiment).source
        raise ResultsError(f"no run of {experiment} under {root}/ has {source}.csv rows (looked for {len(dict.fromkeys(runs))} "
                           f"run directories, e.g. {runs[0].run_dir(root) if runs else root}); nothing written"
                           f"{f', {path} is kept' if path.exists() else ''}. Check --runs")
    old, old_keys = _previous(path, list(tidy.columns))
    if unreadable:
        kept = old[[k in unreadable for k in old_keys]]
        tidy = pd.concat([tidy, kept], ignore_index=True) if len(kept) else tidy
        for why in unreadable.values():
            print(f"[collect] {experiment}: {why}; its previous rows in {path} are kept ({len(kept)} rows in all "
                  "for the unreadable runs)", file=sys.stderr)
    if not replace:
        gathered = {(m, v, t, int(sd), pr) for m, v, t, sd, pr in tidy[RUN_KEY].itertuples(index=False)}
        others = old[[k not in gathered for k in old_keys]]
        if len(others):
            tidy = pd.concat([tidy, others], ignore_index=True)
            print(f"[collect] {experiment}: kept {len(others.groupby(RUN_KEY))} run(s) of the previous {path} not found "
                  f"under {root}/ (--replace drops them)", file=sys.stderr)
    write_csv_atomic(tidy, path)
    n_runs = len(tidy.groupby(RUN_KEY)) if len(tidy) else 0
    print(f"[collect] {experiment}: {n_runs} run(s), {len(tidy)} rows -> {path}", file=sys.stderr)
    if skipped:
        shown = ", ".join(skipped[:5]) + (f" and {len(skipped) - 5} more" if len(skipped) > 5 else "")
        print(f"[collect] {experiment}: skipped {len(skipped)} run(s) with no rows yet: {shown}", file=sys.stderr)
    return path


def experiment_tasks(name: str) -> set[str]:
    """The tasks an experiment's figure has panels for: its cells' tasks and those of what it reads."""
    spec = get_experiment(name)
    tasks = {t for cell in spec.cells for t in cell.tasks}
    for other in spec.reads:
        tasks |= experiment_tasks(other)
    return tasks


def read_results(path: str | Path, experiment: str) -> pd.DataFrame:
    """A results/<experiment>.csv written by `collect`; ResultsError (naming the file and the
    command that makes it) when it is missing, unreadable, malformed or empty."""
    path = Path(path)
    make = f"`reproduce {experiment}`"
    if not path.exists():
        raise MissingResultsError(f"{path} does not exist; {make} creates it")
    try:
        frame = pd.read_csv(path, dtype={"variant": str, "label": str}, keep_default_na=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise ResultsError(f"{path} is not a readable CSV ({str(err).strip()}); {make} rewrites it") from None
    source = get_experiment(experiment).source
    missing = [c for c in [*KEY_COLUMNS, "return", *get_experiment(experiment).columns] if c not in frame.columns]
    if missing:
        raise ResultsError(f"{path} lacks the column(s) {missing}; is it a results CSV of {experiment!r} "
                           f"({source} source)? {make} rewrites it")
    if frame.empty:
        raise ResultsError(f"{path} holds no rows yet (no run had written its {source}.csv); run {make} first")
    spec = get_experiment(experiment)
    foreign = sorted(set(frame["experiment"].astype(str)) - {experiment, *spec.reads})
    if foreign:
        raise ResultsError(f"{path} holds results of {', '.join(foreign)}, not of {experiment}; give results/{experiment}.csv "
                           f"(or the folder that holds it)")
    tasks = experiment_tasks(experiment)
    if tasks and not set(frame["task"].astype(str)) & tasks:
        raise ResultsError(f"{path} has no rows on any task of {experiment} ({', '.join(sorted(tasks))}); {make} trains them")
    frame["variant"] = frame["variant"].fillna("")
    for col in ["seed", "step"] + [c for c in VALUE_COLUMNS[source] if c in frame.columns]:
        values = pd.to_numeric(frame[col], errors="coerce")
        if (values.isna() & frame[col].notna()).any() or (col in ("seed", "step") and values.isna().any()):
            raise ResultsError(f"{path}: column {col!r} holds non-numbers; {make} rewrites it")
        frame[col] = values
    return frame

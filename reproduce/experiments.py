"""Every figure and table of the paper as data: which runs it trains and which runs it reads.

An experiment is a list of cells; a cell is methods x tasks x variants (a label and the dotted
overrides it adds), with seeds and budget set per profile. Expanding an experiment gives RunSpecs
(reproduce/registry.py): a run is named by (method, variant, task, seed, profile) and lives in its
run directory, so experiments that share a run (fig3's MOSER runs are table1's, fig6's, the
ablations' reference and fig7's camera source) train it once. Importing this module imports
neither torch nor dm_control.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from harness.envs.tasks import TASKS, paper_tasks
from moser.config import PAPER_LITERAL
from reproduce.registry import ABLATIONS, METHODS, SENSOR_FREQUENCIES, RunSpec, planned, run_config

DMC_TASKS = paper_tasks("dmc")
JACO_TASKS = paper_tasks("jaco")
TABLE1_METHODS = ("moser", "sugarl", "mb_free", "mf_joint", "mb_multiview", "mf_multiview")
SEEDS = {"smoke": 1, "small": 2, "paper": 4}
"""Default seeds per profile (the paper: four)."""
PROFILES = tuple(SEEDS)

Variant = tuple[str, tuple[str, ...]]
DEFAULT: Variant = ("", ())


class ExperimentError(ValueError):
    """An unknown experiment, task, method or profile, or an experiment naming an unregistered method."""


@dataclass(frozen=True)
class Cell:
    """Methods x tasks x variants trained alike."""

    methods: tuple[str, ...]
    tasks: tuple[str, ...]
    variants: tuple[Variant, ...] = (DEFAULT,)
    budget: dict[str, int] = field(default_factory=dict)
    """total_env_steps per profile; a profile not listed keeps the method preset's budget."""
    camera_from: str | None = None
    """A method whose run (same task, seed and profile, default variant) gives this cell's camera:
    camera.from_run=<its run directory> (Fig. 7), so that run must finish first."""


@dataclass(frozen=True)
class ExperimentSpec:
    """One figure or table: the runs it trains (cells) and the experiments whose runs it reads."""

    name: str
    figure: str
    description: str
    cells: tuple[Cell, ...] = ()
    reads: tuple[str, ...] = ()
    """Experiments whose runs this one also reads (their runs are part of its plan)."""
    source: str = "eval"
    """Which run CSV feeds its results: 'eval' (eval.csv) or 'train' (train.csv: alpha, intrinsic terms)."""
    columns: tuple[str, ...] = ()
    """Value columns its drawer needs beyond step and return: a results CSV without them is refused
    with one line (reproduce/results/collect.py read_results)."""
    drawer: str = ""
    """'module:function(frame, out_dir, Options) -> list[Path]' drawing its figures and tables from its
    results frame (`reproduce plot`); empty: nothing is drawn."""
    paper: str = ""
    """The paper's side in the report: what its figure shows (captions quoted where short)."""
    paper_numbers: tuple[str, tuple[str, ...] | None] | None = None
    """(appendix table, its tasks or None for all) whose published numbers the report shows beside ours."""
    hooks: str = ""
    """'module:attr' of its three hooks, what it runs, how its results are collected and how it is
    drawn (reproduce/hooks.py Hooks); empty: trainer runs from its cells, collected into
    results/<name>.csv and drawn by `drawer` (reproduce.hooks.TrainerRuns). Fig. 1's MINE
    pipeline has its own: reproduce/fig1/hooks.py."""


_ABLATION_VARIANTS = tuple((f"-{name}", (override,)) for name, (override, _) in ABLATIONS.items())
_FREQUENCY_VARIANTS = tuple((f"k={k}", (f"sensor_every={k}",)) for k in SENSOR_FREQUENCIES)
_FIG7_BUDGET = {"paper": 500_000}  # Fig. 7 reads 100K, 250K and 500K
CAMERA_VARIANTS: tuple[Variant, ...] = (
    DEFAULT,
    # No pose closer than d = 1, and each axis crossing its box in about 40 sensory steps
    # (10 / 40 distance units, 180 / 40 degrees) instead of 1 unit and 1 degree.
    ("dmin1-scale", ("camera.d_min=1", "sensor_scale=0.25,4.5,4.5")),
    # r^s minus its running mean (rate 0.02: about one walker episode of 50 blocks), so that the
    # replay's rewards say where the camera was rather than how old the world model was.
    ("rs-centred", ("sensory.reward_baseline=0.02",)),
    # The distance floor under Eq. 4 as printed: the control of the degenerate-view finding, whose runs
    # predate learning math 3 (docs/viewpoints.md).
    ("paper-literal-dmin1-scale", (*PAPER_LITERAL, "camera.d_min=1", "sensor_scale=0.25,4.5,4.5")),
)
"""The variants of camera_variants (docs/viewpoints.md)."""
DRQV2_DRQ_LR: Variant = ("lr1e-3", ("lr=1e-3",))
"""DrQ-v2 at DrQ's learning rate: the test of whether `small`'s batch of 64 at DrQ-v2's lr 1e-4 is why
DrQ-v2 did not learn walker there (docs/baselines.md, DrQ-v2 evidence)."""
PAPER_LITERAL_VARIANT: Variant = ("paper-literal", PAPER_LITERAL)
"""MOSER as the paper's text states it (Eq. 4's -H(posterior)); the default is as its authors ran it."""


def start_pose_variant(task: str) -> Variant:
    """A fixed camera held at the task's start pose, the pose MOSER's camera starts every episode
    from: the 'camera never moves' control of the camera question (docs/moser.md)."""
    d, az, el = TASKS[task].start_pose
    return ("startpose", (f"camera.pose={d:g},{az:g},{el:g}",))


def named_variant(name: str, task: str) -> tuple[str, ...]:
    """The overrides of variant `name` on `task` (`reproduce train --variant NAME`): paper-literal,
    startpose, an ablation (-amim, -nfp, -frm, -vwm) or one of camera_variants'."""
    fixed = {label: overrides for label, overrides in (PAPER_LITERAL_VARIANT, *_ABLATION_VARIANTS, *CAMERA_VARIANTS[1:])}
    if name == "startpose":
        return start_pose_variant(task)[1]
    if name not in fixed:
        raise ExperimentError(f"unknown variant {name!r}; valid: {', '.join(['startpose', *fixed])}")
    return fixed[name]


def _camera_question_cells(tasks: tuple[str, ...]) -> tuple[Cell, ...]:
    # Per task, since the start pose is the task's own; E1-E3 of docs/moser.md, "The camera question".
    return tuple(cell for task in tasks for cell in (
        Cell(("moser",), (task,), (DEFAULT, PAPER_LITERAL_VARIANT, ("-amim", (ABLATIONS["amim"][0],)))),
        Cell(("dreamerv2",), (task,), (DEFAULT, start_pose_variant(task)))))

EXPERIMENTS: dict[str, ExperimentSpec] = {e.name: e for e in (
    ExperimentSpec("fig1", "Fig. 1 (appendix D.1)", "MINE estimate of I(image; state) per Walker2d viewpoint against "
                   "the return of a policy trained there", hooks="reproduce.fig1.hooks:FIG1",
                   paper="Fig. 1 / appendix D.1: the mutual information between image and state differs across "
                         "viewpoints and tracks the return of a policy trained from each viewpoint."),
    ExperimentSpec("fig3", "Fig. 3", "DMC learning curves: MOSER and the five baselines on four tasks",
                   cells=(Cell(TABLE1_METHODS, DMC_TASKS),),
                   drawer="reproduce.figures.curves:fig3",
                   paper='Fig. 3: “The solid curves show the average episodic returns and the shaded region indicates the performance range under different runs” (four seeds, four DMC tasks).',
                   paper_numbers=("table1", DMC_TASKS)),
    ExperimentSpec("fig4", "Fig. 4", "Jaco reach aggregates (rliable IQM, mean, median, optimality gap)",
                   cells=(Cell(TABLE1_METHODS, JACO_TASKS),),
                   drawer="reproduce.figures.aggregates:fig4",
                   paper='Fig. 4: “Aggregate metrics on Jaco Arm tasks of MOSER and the baselines with 95% confidence intervals”; MOSER leads on mean, median and IQM.',
                   paper_numbers=("table1", ('jaco_arm',))),
    ExperimentSpec("fig5a", "Fig. 5a", "ablations: w/o VWM, AMIM, NFP, FRM on the DMC tasks",
                   cells=(Cell(("moser",), DMC_TASKS, (DEFAULT, *_ABLATION_VARIANTS)),),
                   drawer="reproduce.figures.bars:fig5a",
                   paper='Fig. 5a: ablation of the viewpoint condition and the three intrinsic rewards; “Removing any one will result in decreased performance” (error bars: std over four seeds).',
                   paper_numbers=("table2", None)),
    ExperimentSpec("fig5b", "Fig. 5b", "sensory-action frequency k = 2..10 on the DMC tasks",
                   cells=(Cell(("moser",), DMC_TASKS, _FREQUENCY_VARIANTS),),
                   drawer="reproduce.figures.bars:fig5b",
                   paper='Fig. 5b: sensory action every k = 2..10 motor actions; Quadruped Run prefers small k, Cheetah Run and Walker Walk do best at k = 10.'),
    ExperimentSpec("fig6", "Fig. 6", "the camera parameters MOSER ends with, per task",
                   cells=(Cell(("moser",), DMC_TASKS + JACO_TASKS),),
                   columns=('camera_d', 'camera_az', 'camera_el', 'final_camera_d', 'final_camera_az', 'final_camera_el'),
                   drawer="reproduce.figures.cameras:fig6",
                   paper='Fig. 6: the camera parameters (d, β, h) MOSER ends with per task (angles in radians); cameras are closer on Cheetah, Walker and Reacher than on Quadruped, and elevations are negative.'),
    ExperimentSpec("fig7", "Fig. 7", "Quadruped Run: DreamerV2 and DrQ on the default camera, MOSER's camera and two cameras",
                   # MOSER's camera comes from its fig3 run; the two-camera runs are fig3's too (their curves
                   # pass 500K), so nothing is trained twice.
                   cells=(Cell(("dreamerv2", "drq"), ("quadruped_run",), budget=_FIG7_BUDGET),
                          Cell(("dreamerv2", "drq"), ("quadruped_run",), (("moser-camera", ()),), budget=_FIG7_BUDGET,
                               camera_from="moser"),
                          Cell(("mb_multiview", "mf_multiview"), ("quadruped_run",))),
                   drawer="reproduce.figures.bars:fig7",
                   paper="Fig. 7: DreamerV2 and DrQ on Quadruped Run at 100K/250K/500K with the default camera, MOSER's camera and two cameras; MOSER's camera helps both at the intermediate and final stages."),
    ExperimentSpec("table1", "Table 1 (appendix)", "final returns of every method, beside the paper's", reads=("fig3", "fig4"),
                   drawer="reproduce.figures.tables:table1",
                   paper='Appendix Table 1: final return, mean ± std over 4 seeds x 10 episodes.'),
    ExperimentSpec("table2", "Table 2 (appendix)", "final returns of the ablations, beside the paper's", reads=("fig5a",),
                   drawer="reproduce.figures.tables:table2",
                   paper='Appendix Table 2: final return of the ablations, mean ± std over 4 seeds.'),
    ExperimentSpec("alpha", "Appendix Fig. 4", "the sensory SAC's temperature over training",
                   cells=(Cell(("moser",), DMC_TASKS),), source="train",
                   columns=('sensor_alpha',),
                   drawer="reproduce.figures.curves:alpha",
                   paper='Appendix Fig. 4: the sensory SAC temperature over training.'),
    ExperimentSpec("intrinsic", "Appendix E.4", "AMIM, NFP and FRM over training",
                   cells=(Cell(("moser",), DMC_TASKS),), source="train",
                   columns=('r_amim', 'r_nfp', 'r_frm'),
                   drawer="reproduce.figures.curves:intrinsic",
                   paper='Appendix E.4: the AMIM, NFP and FRM rewards over training.'),
    # The harness's own checks (no paper counterpart); their default runs are fig3's.
    ExperimentSpec("precision", "harness (docs/moser.md, Speed)",
                   "MOSER on walker_walk in the default precision (bf16 where native) and in fp32: the curves should overlap",
                   cells=(Cell(("moser",), ("walker_walk",), (DEFAULT, ("fp32", ("precision=fp32",)))),),
                   drawer="reproduce.figures.curves:comparison",
                   paper="No counterpart: the paper does not say which arithmetic it trained in. The harness's check that bf16 learns as fp32 does (docs/moser.md, Speed)."),
    ExperimentSpec("sugarl_inverse", "harness (docs/baselines.md, SUGARL)",
                   "SUGARL's inverse-model loss beside the motor actions' variance (the loss of predicting their mean): "
                   "below it, the inverse model learns", cells=(Cell(("sugarl",), DMC_TASKS),), source="train",
                   columns=("inverse_loss", "motor_action_var"), drawer="reproduce.figures.curves:inverse_model",
                   paper="No counterpart: the check that the rebuilt SUGARL's inverse model learns (the first one "
                         "predicted the batch mean, docs/baselines.md)."),
    ExperimentSpec("sugarl_backbone", "harness (docs/baselines.md, SUGARL)",
                   "SUGARL on its DrQ-v2 backbone beside DrQ-v2 itself (at its own lr and at DrQ's) and DrQ, on "
                   "walker_walk, same budget and evaluation episodes",
                   cells=(Cell(("sugarl", "drqv2", "drq"), ("walker_walk",)),
                          Cell(("drqv2",), ("walker_walk",), (DRQV2_DRQ_LR,))),
                   drawer="reproduce.figures.curves:comparison",
                   paper="No counterpart: the check that the rebuilt SUGARL learns where its backbone does, at the "
                         "harness's budget (docs/baselines.md)."),
    ExperimentSpec("fixed_camera", "harness (docs/baselines.md)",
                   "MOSER beside DreamerV2 and DrQ on walker_walk's default camera (MJCF camera 0), same budget and "
                   "evaluation episodes: the paper's main claim at the profile's scale",
                   cells=(Cell(("moser", "dreamerv2", "drq"), ("walker_walk",)),),
                   drawer="reproduce.figures.curves:comparison",
                   paper="No counterpart on Walker Walk: Fig. 7 compares DreamerV2 and DrQ on the default and on MOSER's camera for Quadruped Run only. Table 1's claim that MOSER beats fixed cameras, at the harness's scale (docs/baselines.md)."),
    ExperimentSpec("camera_variants", "harness (docs/viewpoints.md)",
                   "MOSER on walker_walk as the release has it; with a distance floor d >= 1 and a per-axis "
                   "sensory scale (0.25, 4.5, 4.5); with r^s centred by a running mean before the sensory SAC stores it",
                   cells=(Cell(("moser",), ("walker_walk",), CAMERA_VARIANTS),),
                   drawer="reproduce.figures.curves:comparison",
                   paper="No counterpart: §5.4 reports that MOSER places the camera closer for cheetah, walker and reacher than for quadruped. The harness's check of the release's sensory setup against a distance floor with a per-axis scale, and against r^s centred by a running mean (docs/viewpoints.md)."),
    ExperimentSpec("camera_question", "harness (docs/moser.md, The camera question)",
                   "Does a learned camera beat a fixed one? MOSER as its authors ran it (E1), DreamerV2 with the camera "
                   "held at MOSER's start pose (E2) and on camera 0, MOSER without AMIM (E3), MOSER as the paper's "
                   "text states it (paper-literal), on the DMC tasks",
                   cells=_camera_question_cells(("walker_walk", "reacher_easy", "cheetah_run", "quadruped_run")),
                   drawer="reproduce.figures.curves:comparison",
                   paper="Table 1's claim that MOSER beats fixed cameras, asked of the camera's own contribution: the same world model and motor policy with the camera held where MOSER's starts (E2), and MOSER with and without its learned camera's main reward (Table 2's w/o AMIM)."),
)}


def register_experiment(spec: ExperimentSpec, replace: bool = False) -> ExperimentSpec:
    """Add `spec` to EXPERIMENTS: `reproduce <name>` plans, trains, collects and plots it
    (docs/extending.md, "A new experiment"). Its methods must be registered, its reads known."""
    for cell in spec.cells:
        _check(cell.methods, METHODS, "method")
        _check(cell.tasks, tuple(TASKS), "task")
    _check(spec.reads, EXPERIMENTS, "experiment")
    if spec.hooks and ":" not in spec.hooks:
        raise ExperimentError(f"experiment {spec.name!r}: hooks must be 'module:attr', got {spec.hooks!r}")
    if spec.source not in ("eval", "train"):
        raise ExperimentError(f"experiment {spec.name!r}: source must be 'eval' or 'train', got {spec.source!r}")
    if spec.name in EXPERIMENTS and not replace and EXPERIMENTS[spec.name] != spec:
        raise ExperimentError(f"experiment {spec.name!r} is registered already; pick another name or pass replace=True")
    EXPERIMENTS[spec.name] = spec
    return spec


def get_experiment(name: str) -> ExperimentSpec:
    """The experiment `name`; the error lists the valid names."""
    if name not in EXPERIMENTS:
        raise ExperimentError(f"unknown experiment {name!r}; valid: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


def _check(names, valid, what: str) -> None:
    bad = [n for n in names if n not in valid]
    if bad:
        raise ExperimentError(f"unknown {what} {', '.join(map(repr, bad))}; valid: {', '.join(valid)}")


def paper_experiments() -> list[str]:
    """The experiments of the paper itself, in registry order (not the harness's own, whose figure
    says 'harness'): what `reproduce paper` plans and the published GPU hours cover."""
    return [name for name, exp in EXPERIMENTS.items() if not exp.figure.startswith("harness")]


def resolves_to_default(method: str, task: str, profile: str, overrides: list[str], here: bool = True,
                        built: dict | None = None) -> bool:
    """Whether `overrides` leave `method`'s config on `task` at `profile` as it is by default (Fig. 5b's
    k equal to the task's own k): such a variant is the default run, not a second one. here: the runs
    train on this machine, so a precision that resolves to the default's here is the same too
    (`precision` where auto is fp32); False for runs planned elsewhere (SLURM nodes). The two configs
    are seed 0's runs', built once with `built` (reproduce.registry.run_config)."""
    from harness.config import resolved_dict, trained_dict

    same = trained_dict if here else resolved_dict
    variant, default = RunSpec(method, task, 0, profile, tuple(overrides)), RunSpec(method, task, 0, profile)
    return same(run_config(variant, built)) == same(run_config(default, built))


def reused_variants(name: str, profile: str, tasks=None, methods=None, here: bool = True,
                    built: dict | None = None) -> list[tuple[str, str, str, str]]:
    """(method, task, variant label, why) of each variant of experiment `name` that cell_runs trains as
    the default run because its config resolves to the default's (resolves_to_default): what the dry
    run names, so that a variant missing from the plan is explained. `built`: as plan's."""
    out, built = [], {} if built is None else built
    for cell in get_experiment(name).cells:
        anywhere = {(r.method, r.task, r.setting) for r in cell_runs(cell, profile, 1, tasks, methods, here=False, built=built)
                    if r.setting}
        for r in cell_runs(cell, profile, 1, tasks, methods, here, built):
            if r.setting:
                out.append((r.method, r.task, r.setting, "the same settings" if (r.method, r.task, r.setting) in anywhere
                            else "its precision computes as the default's on this machine (auto is fp32 here)"))
    return out


def cell_runs(cell: Cell, profile: str, seeds: int, tasks=None, methods=None, here: bool = True,
              built: dict | None = None) -> list[RunSpec]:
    """The RunSpecs of one cell, optionally restricted to some tasks and methods (here: resolves_to_default),
    each carrying its config (RunSpec.config), built once for everyone sharing `built`."""
    runs, built = [], {} if built is None else built
    for method in cell.methods:
        if method not in METHODS:
            raise ExperimentError(f"method {method!r} of this experiment is not registered; registered: {', '.join(METHODS)}")
        if methods is not None and method not in methods:
            continue
        for task in cell.tasks:
            if tasks is not None and task not in tasks:
                continue
            for label, overrides in cell.variants:
                extra = list(overrides)
                if profile in cell.budget:
                    extra.append(f"total_env_steps={cell.budget[profile]}")
                same_as_default = cell.camera_from is None and extra and resolves_to_default(method, task, profile, extra, here, built)
                for seed in range(seeds):
                    if same_as_default:  # trained once: the default run, shown as this variant
                        runs.append(planned(RunSpec(method, task, seed, profile, setting=label), built))
                        continue
                    if cell.camera_from is None:
                        runs.append(planned(RunSpec(method, task, seed, profile, tuple(extra), label), built))
                        continue
                    source = planned(RunSpec(cell.camera_from, task, seed, profile), built)  # that method's default run
                    runs.append(source)
                    runs.append(planned(RunSpec(method, task, seed, profile, (*extra, f"camera.from_run={source.run_dir()}"),
                                                label, depends=(source.run_dir(),)), built))
    return runs


def members(name: str) -> tuple[list[str], list[str]]:
    """(methods, tasks) of experiment `name`'s plan, with those of the experiments it reads, in the
    order plan() lists them, and without building a config: what --methods and --tasks may name."""
    ordered = sorted(_walk(name), key=lambda s: s[2])  # as plan(): runs others depend on first
    return list(dict.fromkeys(m for m, _, _ in ordered)), list(dict.fromkeys(t for _, t, _ in ordered))


def _walk(name: str) -> list[tuple[str, str, bool]]:
    """(method, task, depends on another run) of each run plan() makes for `name`, in its order."""
    exp, seen = get_experiment(name), []
    for other in exp.reads:
        seen += _walk(other)
    for cell in exp.cells:
        for method in cell.methods:
            for task in cell.tasks:
                if cell.camera_from is not None:
                    seen.append((cell.camera_from, task, False))
                seen.append((method, task, cell.camera_from is not None))
    return seen


def plan(name: str, profile: str = "smoke", seeds: int | None = None, tasks=None, methods=None,
         here: bool = True, built: dict | None = None) -> list[RunSpec]:
    """Every run experiment `name` needs (its own and those it reads), each once, dependencies first,
    each carrying its config. here: the runs train on this machine (False for SLURM: see
    resolves_to_default). built: a memo of the configs built (reproduce.registry.run_config), shared
    by whoever plans the same runs again (reproduce.hooks.Request.built); default: this plan's own."""
    built = {} if built is None else built
    _check([profile], PROFILES, "profile")
    exp = get_experiment(name)
    if tasks is not None:
        _check(tasks, tuple(TASKS), "task")
    if methods is not None:
        _check(methods, METHODS, "method")
    seeds = SEEDS[profile] if seeds is None else seeds
    if seeds < 1:
        raise ExperimentError(f"--seeds must be >= 1, got {seeds}")
    runs: list[RunSpec] = []
    for other in exp.reads:
        runs += plan(other, profile, seeds, tasks, methods, here, built)
    for cell in exp.cells:
        runs += cell_runs(cell, profile, seeds, tasks, methods, here, built)
    unique = list(dict.fromkeys(runs))  # shared runs once, first occurrence kept
    by_dir: dict[str, RunSpec] = {}
    for run in unique:
        other = by_dir.setdefault(run.run_dir(), run)
        if other != run:  # a definition error: two experiments would train one directory differently
            raise ExperimentError(f"{run.run_dir()} is planned twice with different settings: {other} and {run}")
    return sorted(unique, key=lambda r: len(r.depends))  # runs others depend on come first

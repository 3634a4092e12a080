"""The task registry of the camera-controllable envs, as data.

Importing this module imports neither dm_control, mujoco nor torch, so `reproduce list`, sweep
planning and plotting can read it cheaply. Every number is sourced in docs/envs.md; the short
`notes` field of each spec says where a value departs from the paper's defaults and why.

Camera convention (MuJoCo's free camera, degrees): forward = (cos el cos az, cos el sin az, sin el)
and camera position = lookat - d * forward. az=90, el=-45 views from the -y side, 45 degrees above.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

Pose = tuple[float, float, float]
Bounds = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
# A lookat is tracked or fixed: a geom name (the camera follows that geom's world position),
# 'body:NAME' (a body's position), 'com:NAME' (the centre of mass of a body's subtree), or a fixed
# world point (x, y, z).
Lookat = str | tuple[float, float, float]
# A view is an MJCF camera (index or name) or a free-camera pose (d, az, el) at the task's lookat.
View = int | str | Pose

SUITES = ("dmc", "jaco")

# Paper, section "Settings of camera parameters": start (3, 90, -45), d in [0, 10],
# azimuth in [0, 180], elevation in [-90, 90].
PAPER_START: Pose = (3.0, 90.0, -45.0)
PAPER_BOUNDS: Bounds = ((0.0, 10.0), (0.0, 180.0), (-90.0, 90.0))
# Appendix Fig. 2 and the release's max(10, d0): quadruped's distance runs over [0, 30].
QUADRUPED_BOUNDS: Bounds = ((0.0, 30.0), (0.0, 180.0), (-90.0, 90.0))


class UnknownTaskError(KeyError, ValueError):
    """An unknown task name; both a KeyError and a ValueError, so either `except` catches it."""

    def __str__(self) -> str:  # KeyError would print the message with quotes around it
        return str(self.args[0]) if self.args else ""


def format_cameras(names) -> str:
    """MJCF camera names as errors list them: "0='side', 1='back'" ("none" for a model without one)."""
    return ", ".join(f"{i}={n!r}" for i, n in enumerate(names)) or "none"


def check_bounds(bounds: Bounds) -> None:
    """Raise ValueError unless bounds are ((dmin, dmax), (azmin, azmax), (elmin, elmax)), min < max."""
    if len(bounds) != 3 or any(len(b) != 2 for b in bounds):
        raise ValueError(f"bounds must be ((dmin, dmax), (azmin, azmax), (elmin, elmax)); got {bounds!r}")
    for axis, (lo, hi) in zip(("distance", "azimuth", "elevation"), bounds):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"{axis} bounds must be finite; got ({lo}, {hi})")
        if not lo < hi:
            raise ValueError(f"{axis} bounds are inverted or empty: ({lo}, {hi}); need min < max")
    if bounds[0][0] < 0:
        raise ValueError(f"distance bounds must be >= 0; got {bounds[0]}")


def check_scale(scale, what: str = "sensor_scale") -> float | tuple[float, float, float]:
    """A sensory scale: one positive number for all three axes (the release), or three
    (distance units, degrees, degrees). Raises ValueError otherwise."""
    values = tuple(scale) if hasattr(scale, "__len__") else (scale,)
    try:
        values = tuple(float(x) for x in values)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number or 3 numbers; got {scale!r}") from None
    if len(values) not in (1, 3) or not all(math.isfinite(x) and x > 0 for x in values):
        raise ValueError(f"{what} must be one number or 3 numbers (distance, azimuth, elevation), "
                         f"each finite and > 0; got {scale!r}")
    return values[0] if len(values) == 1 else values


def floor_bounds(bounds: Bounds, d_min: float, start_pose: Pose) -> Bounds:
    """`bounds` with the distance floor raised to `d_min`; refuses a negative floor or one above
    the start pose's distance (the camera would start out of bounds)."""
    if not (math.isfinite(d_min) and d_min >= 0):
        raise ValueError(f"camera.d_min must be >= 0; got {d_min!r}")
    if d_min > start_pose[0]:
        raise ValueError(f"camera.d_min={d_min:g} is above the start distance {start_pose[0]:g}: the camera would "
                         f"start out of bounds; use a floor <= {start_pose[0]:g}")
    if d_min >= bounds[0][1]:
        raise ValueError(f"camera.d_min={d_min:g} must be below the distance bound {bounds[0][1]:g}")
    return ((max(bounds[0][0], d_min), bounds[0][1]), bounds[1], bounds[2])


def check_pose(pose, bounds: Bounds, what: str = "camera pose") -> Pose:
    """Return `pose` as a float 3-tuple; raise ValueError if it is malformed or outside `bounds`."""
    try:
        p = tuple(float(x) for x in pose)
    except TypeError:
        raise ValueError(f"{what} must be (distance, azimuth, elevation); got {pose!r}") from None
    if len(p) != 3 or not all(math.isfinite(x) for x in p):
        raise ValueError(f"{what} must be 3 finite numbers (distance, azimuth, elevation); got {pose!r}")
    for axis, x, (lo, hi) in zip(("distance", "azimuth", "elevation"), p, bounds):
        if not lo <= x <= hi:
            raise ValueError(f"{what} {p} is outside the bounds: {axis} {x} not in [{lo}, {hi}]")
    return p


@dataclass(frozen=True)
class TaskSpec:
    """One task of the camera-controllable env layer (all camera angles in degrees).

    `episode_steps` (agent steps) is derived: control_steps // action_repeat.
    """

    name: str
    domain: str                  # dm_control domain ("cheetah", ...) or "jaco"
    task: str                    # suite task ("run", ...) or the Jaco target corner ("top_left", ...)
    suite: str                   # "dmc" | "jaco"
    motor_dim: int               # motor action size (checked against the loaded env)
    sensor_every: int            # k: the sensory action is applied every k agent steps
    sensor_scale: float | tuple[float, float, float]  # a^s in [-1, 1]^3 times this (one, or per axis)
    bounds: Bounds               # ((dmin, dmax), (azmin, azmax), (elmin, elmax))
    start_pose: Pose             # (d, az, el) at every reset
    lookat: Lookat               # geom name to track, or a fixed (x, y, z)
    control_steps: int           # simulator control steps per episode
    control_timestep: float      # seconds per control step
    action_repeat: int = 2
    fixed_camera: View = 0       # default view of the "fixed" variant
    multiview_cameras: tuple[View, ...] = (0, 1)
    return_normaliser: float = 1000.0  # max episode return, for the rliable aggregates
    target_xy: tuple[float, float] | None = None  # Jaco: Duplo target position on the table
    notes: str = ""              # overrides of the paper's defaults, and why
    sources: str = field(default="", compare=False)
    in_paper: bool = True        # False: a dm_control suite task the paper did not run (suite_task)

    def __post_init__(self) -> None:
        if self.suite not in SUITES:
            raise ValueError(f"task {self.name!r}: suite must be one of {SUITES}; got {self.suite!r}")
        if not isinstance(self.sensor_every, int) or isinstance(self.sensor_every, bool) or self.sensor_every < 1:
            raise ValueError(f"task {self.name!r}: sensor_every (k) must be an int >= 1; got {self.sensor_every!r}")
        check_scale(self.sensor_scale, f"task {self.name!r}: sensor_scale")
        if not isinstance(self.action_repeat, int) or self.action_repeat < 1:
            raise ValueError(f"task {self.name!r}: action_repeat must be an int >= 1; got {self.action_repeat!r}")
        if self.control_steps % self.action_repeat:
            raise ValueError(f"task {self.name!r}: control_steps {self.control_steps} is not a multiple "
                             f"of action_repeat {self.action_repeat}")
        check_bounds(self.bounds)
        check_pose(self.start_pose, self.bounds, what=f"task {self.name!r}: start_pose")

    @property
    def episode_steps(self) -> int:
        """Agent steps per episode (each agent step = action_repeat control steps)."""
        return self.control_steps // self.action_repeat

    def trained_env_steps(self, total_env_steps: int) -> int:
        """Env steps a run with budget `total_env_steps` trains: the trainer runs whole episodes until
        the budget is reached, so the budget rounded up to a whole number of episodes."""
        episode = self.episode_steps * self.action_repeat
        return -(-int(total_env_steps) // episode) * episode

    def replay_capacity(self, cfg) -> int:
        """Replay rows a run of `cfg` holds: min(cfg.replay_capacity, rows its budget adds)."""
        return min(cfg.replay_capacity, self.replay_rows(cfg.total_env_steps))

    def replay_rows(self, total_env_steps: int) -> int:
        """Replay rows a run with budget `total_env_steps` adds: every episode stores its reset frame
        plus one row per agent step, and the trainer runs whole episodes until the budget is reached."""
        episodes = self.trained_env_steps(total_env_steps) // (self.episode_steps * self.action_repeat)
        return episodes * (self.episode_steps + 1)

    @property
    def tracks_geom(self) -> bool:
        """True when the camera follows a geom; False for a fixed world look-at point."""
        return isinstance(self.lookat, str)


def _dmc(name, domain, task, motor_dim, k, scale, *, bounds=PAPER_BOUNDS, start=PAPER_START,
         lookat="torso", fixed_camera=0, notes="", sources="") -> TaskSpec:
    # DMC: 1000 control steps per episode (500 agent steps at action repeat 2), max return 1000.
    return TaskSpec(name=name, domain=domain, task=task, suite="dmc", motor_dim=motor_dim,
                    sensor_every=k, sensor_scale=scale, bounds=bounds, start_pose=start,
                    lookat=lookat, control_steps=1000,
                    control_timestep={"cheetah": 0.01, "walker": 0.025}.get(domain, 0.02),
                    fixed_camera=fixed_camera, multiview_cameras=(0, 1),
                    return_normaliser=1000.0, notes=notes, sources=sources)


# Jaco: the release's own default free camera is d=1.35 (1.5 x extent 0.9); at the paper's d=3
# the arm fills under a third of a 64-pixel frame, so the start distance is 1.35 (see notes).
JACO_START: Pose = (1.35, 90.0, -45.0)


def _jaco(corner: str, x: float, y: float) -> TaskSpec:
    # 250 control steps of 0.04 s (the 10 s URLB time limit) = 125 agent steps; reward <= 1 per
    # control step, so the max return is 250.
    d, _, el = JACO_START
    return TaskSpec(
        name=f"jaco_reach_{corner}", domain="jaco", task=corner, suite="jaco", motor_dim=9,
        sensor_every=4, sensor_scale=1.0, bounds=PAPER_BOUNDS, start_pose=JACO_START,
        lookat=(0.0, 0.0, 0.0), control_steps=250, control_timestep=0.04,
        fixed_camera="front_close", multiview_cameras=((d, 90.0, el), (d, 0.0, el)),
        return_normaliser=250.0, target_xy=(x, y),
        notes="start d=1.35 (release's default free camera; d=3 frames the arm too small); "
              "lookat (0,0,0) = centre of the four targets, the same for all four tasks; "
              "fixed view = URLB's front_close camera",
        sources="k=4, scale 1x: appendix Table 3; targets, TCP box, reward: URLB jaco.py")


_TASK_LIST = [
    _dmc("cheetah_run", "cheetah", "run", 6, 10, 1.0,
         sources="k=10, scale 1x: appendix Table 3; lookat torso: release --lookat default"),
    _dmc("walker_walk", "walker", "walk", 6, 10, 1.0,
         sources="k=10, scale 1x: appendix Table 3; lookat torso: release --lookat default"),
    _dmc("quadruped_run", "quadruped", "run", 12, 2, 5.0, bounds=QUADRUPED_BOUNDS,
         fixed_camera=2,
         notes="distance bounds [0, 30] (appendix Fig. 2); start d=3 as in the paper (the "
               "release starts at its d=30 bound); fixed view = camera 2 ('y'), as DreamerV2/DrQ",
         sources="k=2, scale 5x: appendix Table 3"),
    _dmc("reacher_easy", "reacher", "easy", 2, 4, 1.0,
         start=(1.0, 90.0, -45.0), lookat=(0.0, 0.0, 0.0),
         notes="k=4 and scale 1x chosen (Table 3 is silent: the release's CLI defaults); "
               "start d=1.0 (release's default free camera is 0.99; at d=3 the 0.5-wide arena "
               "is ~13 px); lookat (0,0,0) = arm base = arena centre (reacher has no torso geom)",
         sources="release env_wrapper defaults; reacher.xml"),
] + [_jaco(c, x, y) for c, x, y in (("top_left", -0.09, 0.09), ("top_right", 0.09, 0.09),
                                     ("bottom_left", -0.09, -0.09), ("bottom_right", 0.09, -0.09))]

TASKS: dict[str, TaskSpec] = {spec.name: spec for spec in _TASK_LIST}
"""Every task `make_env` and `reproduce train --task` accept; the paper's eight come first, in
the order of its figures (Fig. 3: cheetah, walker, quadruped, reacher; Fig. 4: the Jaco corners)."""
_PAPER_TASKS = tuple(TASKS)


def paper_tasks(suite: str) -> tuple[str, ...]:
    """The paper's tasks of `suite` ('dmc' or 'jaco') in figure order: the experiments' task groups."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; valid: {', '.join(SUITES)}")
    return tuple(name for name in _PAPER_TASKS if TASKS[name].suite == suite)


def register_task(spec: TaskSpec, replace: bool = False) -> TaskSpec:
    """Add `spec` to TASKS, so make_env, `reproduce train --task` and `reproduce list` know it
    (docs/extending.md, "A new task"). Refuses a taken name unless `replace`; the paper's eight
    cannot be replaced, and a new task joins no paper figure."""
    if spec.name in _PAPER_TASKS:
        raise ValueError(f"task {spec.name!r} is one of the paper's; register yours under another name")
    if spec.name in TASKS and not replace and TASKS[spec.name] != spec:
        raise ValueError(f"task {spec.name!r} is registered already; pick another name or pass replace=True")
    TASKS[spec.name] = spec
    return spec


PAPER_DOMAINS = {spec.domain: spec.name for spec in _TASK_LIST if spec.suite == "dmc"}
"""Suite domain -> the paper's task of it: another task of that domain takes its camera settings."""
SUITE_OVERRIDES = ("lookat", "bounds", "start_pose", "sensor_every", "sensor_scale", "fixed_camera",
                   "multiview_cameras")
"""TaskSpec fields suite_task may be given (the camera's; the rest is the suite's own)."""


def suite_task(name: str, **overrides) -> TaskSpec:
    """A TaskSpec for any dm_control suite task '<domain>_<task>' that is not one of the paper's.

    Another task of a paper domain (walker_run, quadruped_walk, ...) takes that paper task's camera
    settings; any other takes the paper's DMC defaults (k=10, scale 1, start PAPER_START, box
    PAPER_BOUNDS, fixed view camera 0, multiview cameras 0 and 1) and looks at what the task's own
    tracking camera follows (harness/envs/suite.py). `overrides` replace SUITE_OVERRIDES fields.
    Loads the task once (dm_control) and caches its facts. Raises UnknownTaskError listing the
    valid names, ValueError for a bad override.
    """
    import dataclasses

    from harness.envs.suite import suite_facts, suite_names

    unknown = sorted(set(overrides) - set(SUITE_OVERRIDES))
    if unknown:
        raise ValueError(f"suite_task takes overrides of {', '.join(SUITE_OVERRIDES)}; got {', '.join(unknown)}")
    if name in TASKS:
        raise ValueError(f"{name} is one of the paper's tasks: get_task({name!r}) gives its registry entry")
    if name not in suite_names():
        raise UnknownTaskError(_unknown(name))
    facts = suite_facts(name)
    common = dict(name=name, domain=facts.domain, task=facts.task, suite="dmc", motor_dim=facts.motor_dim,
                  control_steps=facts.control_steps, control_timestep=facts.control_timestep, in_paper=False)
    paper = TASKS.get(PAPER_DOMAINS.get(facts.domain, ""))
    if paper is not None:
        spec = dataclasses.replace(paper, **common, notes=f"not in the paper; the camera settings of {paper.name}",
                                   sources=f"{paper.name}'s: {paper.sources}")
    else:
        spec = TaskSpec(**common, sensor_every=10, sensor_scale=1.0, bounds=PAPER_BOUNDS, start_pose=PAPER_START,
                        lookat=facts.lookat, fixed_camera=0, multiview_cameras=(0, 1) if facts.cameras > 1 else (0,),
                        return_normaliser=float(facts.control_steps),  # suite rewards are <= 1 per control step
                        notes=f"not in the paper; look-at: {facts.lookat_source}",
                        sources="k=10, scale 1x, start, box: the paper's DMC settings (appendix Table 3, "
                                "'Settings of camera parameters')")
    return dataclasses.replace(spec, **overrides) if overrides else spec


def _unknown(name) -> str:
    from harness.envs.suite import suite_names

    others = [n for n in suite_names() if n not in TASKS]
    return (f"unknown task {name!r}; known tasks: {', '.join(TASKS)} (the paper's), and these dm_control suite "
            f"tasks, not in the paper: {', '.join(others)}")


def get_task(name: str) -> TaskSpec:
    """The TaskSpec called `name`: a paper task of TASKS, else any dm_control suite task
    (suite_task: imports dm_control); raises UnknownTaskError (a KeyError and ValueError) listing
    the valid names."""
    if isinstance(name, TaskSpec):
        return name
    if isinstance(name, str) and name in TASKS:
        return TASKS[name]
    if not isinstance(name, str):
        raise UnknownTaskError(f"unknown task {name!r}; a task is a name such as {', '.join(TASKS)}")
    return suite_task(name)


def _fmt_view(v: View) -> str:
    return f"({v[0]:g},{v[1]:g},{v[2]:g})" if isinstance(v, tuple) else str(v)


def _fmt_scale(scale) -> str:
    return f"{scale:g}x" if not isinstance(scale, tuple) else "(" + ",".join(f"{x:g}" for x in scale) + ")"


def format_task_table(specs=None) -> str:
    """A plain-text table of tasks (default: the paper's, printed by `reproduce list`); a list of
    specs with tasks not in the paper gets an "in paper" column."""
    specs = list(TASKS.values()) if specs is None else list(specs)
    marked = not all(s.in_paper for s in specs)
    head = ("task", "suite", "motor", "k", "scale", "start (d,az,el)", "d range", "lookat",
            "agent steps", "fixed view", "multiview", "return max") + (("in paper",) if marked else ())
    rows = [head]
    for s in specs:
        look = s.lookat if isinstance(s.lookat, str) else _fmt_view(s.lookat)
        rows.append((s.name, s.suite, str(s.motor_dim), str(s.sensor_every), _fmt_scale(s.sensor_scale),
                     _fmt_view(s.start_pose), f"[{s.bounds[0][0]:g},{s.bounds[0][1]:g}]", look,
                     str(s.episode_steps), _fmt_view(s.fixed_camera),
                     " + ".join(_fmt_view(v) for v in s.multiview_cameras), f"{s.return_normaliser:g}")
                    + ((("yes" if s.in_paper else "no: not in the paper"),) if marked else ()))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append("azimuth in [0,180], elevation in [-90,90] for every task; action repeat 2; "
                 "angles in degrees.")
    if not marked:
        lines.append("Any other dm_control suite task (<domain>_<task>, e.g. cartpole_swingup) is accepted too, "
                     "not in the paper: `reproduce list suite` shows them.")
    return "\n".join(lines)

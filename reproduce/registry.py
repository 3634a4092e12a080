"""Registries of methods, ablations, experiments and profiles, as data.

Methods are reached through lazy 'module:attr' strings, so listing and planning import neither
torch nor dm_control (docs/extending.md). A method from outside this project registers itself
with `register_method` from a plugin module, which the entry points import once this module and
reproduce/experiments.py are whole (reproduce/plugins.py). Experiments are data in reproduce/experiments.py; they
expand into RunSpecs, which the sweep runner (reproduce/sweep/jobs.py) hands to each method's trainer.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from typing import Any


def load(target: str):
    """Import 'package.module:attr' and return the attribute."""
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class MethodSpec:
    """One method of the paper's comparisons: what `reproduce train --method NAME` builds."""

    name: str
    label: str
    """Name in the paper's figures and tables."""
    colour: str
    """Matplotlib colour of the method in every figure."""
    env_variant: str
    """Camera variant of harness.envs.make_env the method trains on: active, fixed, multiview or fovea."""
    config: str
    """'module:Class' of the method's config (a harness.config.RunConfig subclass)."""
    presets: str
    """'module:NAME' of its presets dict (paper, small, smoke, ...)."""
    agent: str
    """'module:function' building the agent from a harness.agent.AgentContext (the contract: harness/agent.py)."""
    description: str
    paper_section: str


METHODS: dict[str, MethodSpec] = {
    "moser": MethodSpec(
        name="moser", label="MOSER", colour="#d62728", env_variant="active",
        config="moser.config:MoserConfig", presets="moser.config:PRESETS", agent="moser.train:build_agent",
        paper_section="§4, Fig. 3-6, Tables 1-2",
        description="view-conditional world model + Dreamer motor policy + SAC sensory policy on AMIM/NFP/FRM"),
    "dreamerv2": MethodSpec(
        name="dreamerv2", label="DreamerV2", colour="#7f7f7f", env_variant="fixed",
        config="moser.config:DreamerConfig", presets="baselines.dreamer:DREAMERV2_PRESETS",
        agent="baselines.dreamer:build_dreamer", paper_section="Fig. 7",
        description="DreamerV2 on a fixed camera (camera.mjcf / camera.pose / camera.from_run)"),
    "mb_free": MethodSpec(
        name="mb_free", label="MB-free", colour="#1f77b4", env_variant="active",
        config="moser.config:MoserConfig", presets="baselines.dreamer:MB_FREE_PRESETS",
        agent="baselines.dreamer:build_mb_free", paper_section="§5.1, Table 1",
        description="DreamerV2 world model (no view condition) + a separate sensory SAC on the env reward"),
    "mb_multiview": MethodSpec(
        name="mb_multiview", label="MB-multiview", colour="#2ca02c", env_variant="multiview",
        config="moser.config:DreamerConfig", presets="baselines.dreamer:DREAMERV2_PRESETS",
        agent="baselines.dreamer:build_dreamer", paper_section="§5.1, Table 1, Fig. 7",
        description="DreamerV2 on two fixed views stacked as 6 channels (encoder and decoder)"),
    "drq": MethodSpec(
        name="drq", label="DrQ", colour="#8c564b", env_variant="fixed",
        config="baselines.drq:DrqConfig", presets="baselines.drq:DRQ_PRESETS", agent="baselines.drq:build_drq",
        paper_section="Fig. 7", description="DrQ (SAC + random shifts, K=2/M=2) on a fixed camera, frame stack 3"),
    "mf_joint": MethodSpec(
        name="mf_joint", label="MF-joint", colour="#9467bd", env_variant="active",
        config="baselines.drq:DrqConfig", presets="baselines.drq:MF_JOINT_PRESETS", agent="baselines.drq:build_mf_joint",
        paper_section="§5.1, Table 1", description="DrQ whose actor outputs [motor, sensory] from [z_t; c_t]"),
    "mf_multiview": MethodSpec(
        name="mf_multiview", label="MF-multiview", colour="#e377c2", env_variant="multiview",
        config="baselines.drq:DrqConfig", presets="baselines.drq:DRQ_PRESETS", agent="baselines.drq:build_drq",
        paper_section="§5.1, Table 1, Fig. 7", description="DrQ on two fixed views stacked as 6 channels"),
    "drqv2": MethodSpec(
        name="drqv2", label="DrQ-v2", colour="#17becf", env_variant="fixed",
        config="baselines.drqv2:DrqV2Config", presets="baselines.drqv2:DRQV2_PRESETS",
        agent="baselines.drqv2:build_drqv2", paper_section="not in the paper (SUGARL's backbone; a fixed-camera baseline)",
        description="DrQ-v2 (DDPG, n-step returns, scheduled exploration std, random shifts) on a fixed camera, 84 px"),
    "sugarl": MethodSpec(
        name="sugarl", label="SUGARL", colour="#ff7f0e", env_variant="fovea",
        config="baselines.sugarl:SugarlConfig", presets="baselines.sugarl:SUGARL_PRESETS",
        agent="baselines.sugarl:build_sugarl", paper_section="§5.1, Table 1",
        description="SUGARL as the paper runs it: DrQ-v2 with a fovea moved over the fixed camera's frame, an "
                    "inverse model's sensorimotor reward, motor and sensory heads"),
    "sugarl_camera": MethodSpec(
        name="sugarl_camera", label="SUGARL-camera (ours)", colour="#bcbd22", env_variant="active",
        config="baselines.sugarl:SugarlConfig", presets="baselines.sugarl:SUGARL_CAMERA_PRESETS",
        agent="baselines.sugarl:build_sugarl", paper_section="not in the paper (this project's adaptation)",
        description="this project's adaptation, not the paper's: SUGARL whose sensory action moves MOSER's camera"),
}


ENV_VARIANTS = ("active", "fixed", "multiview", "fovea")


def register_method(spec: MethodSpec, replace: bool = False) -> MethodSpec:
    """Add `spec` to METHODS (`reproduce train --method NAME`, `reproduce list`, experiments' cells).
    Refuses a taken name unless `replace`, and an env variant make_env does not have."""
    if spec.env_variant not in ENV_VARIANTS:
        raise ValueError(f"method {spec.name!r}: env_variant {spec.env_variant!r} is not one of {', '.join(ENV_VARIANTS)}")
    for field_name in ("config", "presets", "agent"):
        if ":" not in getattr(spec, field_name):
            raise ValueError(f"method {spec.name!r}: {field_name} must be 'module:attr', got {getattr(spec, field_name)!r}")
    if spec.name in METHODS and not replace and METHODS[spec.name] != spec:
        raise ValueError(f"method {spec.name!r} is registered already; pick another name or pass replace=True")
    METHODS[spec.name] = spec
    return spec


class UnknownMethodError(KeyError, ValueError):
    """A method name that is not registered."""

    def __str__(self) -> str:  # KeyError would print the message with quotes
        return str(self.args[0])


def get_method(name: str) -> MethodSpec:
    """The registered method `name`; the error lists the valid names."""
    if name not in METHODS:
        raise UnknownMethodError(f"unknown method {name!r}; valid: {', '.join(METHODS)}")
    return METHODS[name]


def method_presets(name: str) -> dict:
    """The presets dict of a method (imports its config module, not torch)."""
    return load(get_method(name).presets)


def method_config(name: str, preset: str = "paper", overrides=None, **top):
    """A validated config for method `name` (harness.config.build_config with its class and presets,
    camera.from_run resolved by harness.rundir.resolve_camera)."""
    from harness.config import build_config, check_env_variant
    from harness.rundir import resolve_camera

    spec = get_method(name)
    cfg = resolve_camera(build_config(load(spec.config), load(spec.presets), preset, overrides, **top))
    check_env_variant(cfg, spec.env_variant)
    return cfg


def run_method(method: str, cfg, run_dir, quiet: bool = False) -> dict:
    """Train (or resume) one run of registered method `method` with config `cfg` in `run_dir`
    (harness.trainer.train with the method's builder and env variant); returns its last evaluation row."""
    from harness.trainer import train

    spec = get_method(method)
    return train(cfg, run_dir, quiet=quiet, make_agent=load(spec.agent), env_variant=spec.env_variant)


def method_agent(name: str, cfg, env, device: str = "cpu", rng=None):
    """The agent of method `name` for config `cfg` on `env` (make_env of the method's env_variant), built
    as the trainer builds it (harness.agent.context_for): its replay sized for cfg's budget, its
    generator seeded with cfg.seed."""
    import numpy as np
    import torch

    from harness.agent import check_agent, context_for

    spec = get_method(name)
    rng = np.random.default_rng(cfg.seed) if rng is None else rng
    builder = load(spec.agent)
    return check_agent(builder(context_for(cfg, env, torch.device(device), rng, spec.env_variant)), builder)


# MOSER's ablations (Fig. 5a, Table 2): `reproduce ablation --remove <name>` applies the override.
ABLATIONS: dict[str, tuple[str, str]] = {
    "vwm": ("model.condition=none", "w/o VWM: the decoder sees the latent only"),
    "amim": ("intrinsic.amim=0", "w/o AMIM"),
    "nfp": ("intrinsic.nfp=0", "w/o NFP"),
    "frm": ("intrinsic.frm=0", "w/o FRM"),
}

# Fig. 5b: sensory-action frequency k.
SENSOR_FREQUENCIES: tuple[int, ...] = (2, 4, 6, 8, 10)

PROFILES: dict[str, str] = {
    "smoke": "every part runs end to end on a CPU in about a minute; nothing is expected to learn",
    "small": "shows learning; a run takes about 2 hours on one CPU core (measured: MOSER, DreamerV2 and DrQ "
             "at 100k env steps took 1.7-2.2 h each on an AMX Xeon core beside a second run)",
    "paper": "the paper's settings (appendix Table 3, 1M env steps on DMC): GPU work",
}


@dataclass(frozen=True)
class RunSpec:
    """One (method, task, seed) run of an experiment: the unit a sweep shards and resumes."""

    method: str
    task: str
    seed: int
    profile: str
    overrides: tuple[str, ...] = ()
    variant: str = ""
    """Label of the ablation or setting (e.g. '-amim', 'k=4'); empty for the method as published."""
    depends: tuple[str, ...] = ()
    """Run directories that must be finished before this run starts (Fig. 7's camera source)."""
    setting: str = field(default="", compare=False)
    """The experiment's name for this run where it reuses another's directory: Fig. 5b's k=10 on
    cheetah is fig3's default run (its config is the same), so the run is trained once and its rows
    say 'k=10' in fig5b's results. Empty: the variant."""
    config: Any = field(default=None, compare=False, repr=False)
    """Its config (camera.from_run left to the run's start), built once when it is planned
    (run_config) and carried to its job and its worker; None: built when its job is made."""

    @property
    def shown_variant(self) -> str:
        """The variant this run stands for in an experiment's results (setting, else variant)."""
        return self.setting or self.variant

    def run_dir(self, root: str = "runs") -> str:
        """Its run directory under `root`: <method>/<task>/<profile>/<variant or default>/seed<k>."""
        tag = self.variant or "default"
        return f"{root}/{self.method}/{self.task}/{self.profile}/{tag}/seed{self.seed}"

    @property
    def planned_overrides(self) -> tuple[str, ...]:
        """Its overrides but camera.from_run, which names a run that may not have finished yet."""
        return tuple(o for o in self.overrides if not o.startswith(FROM_RUN))


FROM_RUN = "camera.from_run="
"""The override that takes a fixed camera from another run (Fig. 7): resolved when the run starts."""


def run_config(run: RunSpec, built: dict | None = None):
    """The config `run` trains, camera.from_run left out: run.config where planning built it, else
    built now (method_config), once per run for everyone sharing `built` (a memo: reproduce.hooks.
    Request.built, or one plan's own)."""
    if run.config is not None:
        return run.config
    key = (run.method, run.task, run.seed, run.profile, run.planned_overrides)
    if built is not None and key in built:
        return built[key]
    cfg = method_config(run.method, run.profile, list(run.planned_overrides), task=run.task, seed=run.seed)
    if built is not None:
        built[key] = cfg
    return cfg


def planned(run: RunSpec, built: dict | None = None) -> RunSpec:
    """`run` carrying its config (run_config)."""
    return run if run.config is not None else replace(run, config=run_config(run, built))


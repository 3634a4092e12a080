"""Registries of methods, ablations, experiments and profiles, as data.

Methods and experiments are reached through lazy 'module:attr' strings, so listing and planning
import neither torch nor dm_control (design decision 10). A sweep runner expands an experiment
into RunSpecs and hands each to its method's `train` entry.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field


def load(target: str):
    """Import 'package.module:attr' and return the attribute."""
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class MethodSpec:
    """One method of the paper's comparisons."""

    name: str
    label: str
    """Name in the paper's figures and tables."""
    train: str
    """'module:function' taking (config, run_dir) and returning the last evaluation row."""
    make_config: str
    """'module:function' taking (preset, overrides, **fields) and returning a validated config."""
    env_variant: str
    """Camera variant of moser.envs.make_env the method trains on."""
    description: str
    paper_section: str


METHODS: dict[str, MethodSpec] = {
    "moser": MethodSpec(
        name="moser", label="MOSER", train="moser.train:train", make_config="moser.config:make_config",
        env_variant="active", paper_section="§4, Fig. 3-6, Tables 1-2",
        description="view-conditional world model + Dreamer motor policy + SAC sensory policy on AMIM/NFP/FRM"),
}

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
    "small": "shows learning on a 2-core CPU in about an hour per run",
    "paper": "the paper's settings (appendix Table 3, 1M env steps on DMC): GPU work",
}


@dataclass(frozen=True)
class ExperimentSpec:
    """One figure or table of the paper and the command that regenerates it."""

    name: str
    figure: str
    entry: str
    """'module:function' taking argv (the `reproduce <name>` subcommand)."""
    description: str
    outputs: tuple[str, ...] = field(default_factory=tuple)


EXPERIMENTS: dict[str, ExperimentSpec] = {
    "fig1": ExperimentSpec(
        name="fig1", figure="Fig. 1 (appendix D.1)", entry="reproduce.fig1:main",
        description="MINE estimate of I(image; state) per Walker2d viewpoint against the return of a policy trained there",
        outputs=("results/fig1.csv", "paper_figures/fig1.png")),
    "smoke": ExperimentSpec(
        name="smoke", figure="(harness check)", entry="reproduce.smoke:main",
        description="one smoke MOSER run and a figure of its return and camera path",
        outputs=("runs/smoke/", "paper_figures/smoke_moser_walker_walk.png")),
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

    def run_dir(self, root: str = "runs") -> str:
        tag = self.variant or "default"
        return f"{root}/{self.method}/{self.task}/{self.profile}/{tag}/seed{self.seed}"


def format_registry() -> str:
    """Plain-text listing of methods, ablations, profiles and experiments (`reproduce list`)."""
    lines = ["methods:"]
    for m in METHODS.values():
        lines.append(f"  {m.name:<10} {m.label:<10} [{m.env_variant} camera] {m.description} ({m.paper_section})")
    lines.append("ablations (reproduce train ... <override>):")
    for name, (override, text) in ABLATIONS.items():
        lines.append(f"  {name:<10} {override:<24} {text}")
    lines.append(f"sensory frequencies (Fig. 5b): k in {SENSOR_FREQUENCIES} (override sensor_every=<k>)")
    lines.append("profiles:")
    for name, text in PROFILES.items():
        lines.append(f"  {name:<10} {text}")
    lines.append("experiments:")
    for e in EXPERIMENTS.values():
        lines.append(f"  {e.name:<10} {e.figure:<22} {e.description}")
    return "\n".join(lines)

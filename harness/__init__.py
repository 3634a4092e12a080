"""The shared harness of moser-repro: what every method of the paper's comparisons stands on.

    harness.envs      camera-controllable dm_control envs (active, fixed, multiview, fovea)
    harness.trainer   the one training loop, with resume, evaluation and CSV logs
    harness.config    run-level configs, presets, dotted overrides and their checks
    harness.replay    the sequence replay of uint8 frames, checkpointed in chunks
    harness.sac       the one soft actor-critic (MOSER's sensory policy, the DrQ family, SUGARL)
    harness.nets      encoders, decoders and MLPs
    harness.rundir    the run directory's files: atomic writes, CSV logs, env.json
    harness.precision bf16 / fp32 arithmetic, decided in one place
    harness.mine      MINE mutual-information estimates (Fig. 1, viewmaps)
    harness.timing, harness.malloc   profiling sections and the allocator setting

It knows no method and imports none: moser/ (the method) and baselines/ stand on it, reproduce/
on all three (docs/extending.md; pyproject's import-linter contracts hold the layers).
"""

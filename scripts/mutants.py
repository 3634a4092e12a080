#!/usr/bin/env python
"""Mutation check of the learning-math tests: plant one plausible bug at a time, run the tests
that should catch it, and report CAUGHT or MISSED.

Each mutant copies the repository (without .venv, .git, runs, results) to a temporary folder,
replaces one exact snippet (it must occur exactly once in the file), and runs
`python -m pytest -q -x -p no:cacheprovider <tests>` there with PYTHONPATH pointing at the copy
(the baseline checks that the copy's `moser` is the one imported, not the editable install).
An unmutated baseline over every listed test file runs first and must pass.

    .venv/bin/python scripts/mutants.py                 # baseline + every mutant
    .venv/bin/python scripts/mutants.py --only lambda_swap sac_max_target
    .venv/bin/python scripts/mutants.py --list
    .venv/bin/python scripts/mutants.py --jobs 2

Exit status 0 only if the baseline passes and every mutant is caught. The table also goes to
results/mutants.txt. To add a mutant, add one M(...) line to MUTANTS.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKIP_TOP = {".venv", ".git", "runs", "logs", "paper_figures"}  # results/ holds data the tests read (paper_tables.csv)
SKIP_ANY = {"__pycache__", ".pytest_cache"}


@dataclass(frozen=True)
class M:
    """One planted bug: replace `original` (exactly once in `file`) by `replacement`."""

    id: str
    file: str
    original: str
    replacement: str
    tests: str
    """Space-separated test files or node ids that must fail."""
    what: str


RS = "tests/test_math_returns_sac.py"
WM = "tests/test_math_world_model.py"
IN = "tests/test_math_intrinsic.py"
MO = "tests/test_math_motor.py"
RMC = "tests/test_math_replay_mine_camera.py"
BL = "tests/test_moser_blocks.py"
TR = "tests/test_moser_train.py"
PL = "tests/test_plots.py"
PR = "tests/test_precision.py::test_drq_sac_bf16_matches_fp32"
VM = "tests/test_viewmap.py::test_sensory_replay_reward_structure_by_hand tests/test_viewmap.py::test_rank_agreement_with_mine_by_hand"
P1K = "tests/test_envs.py::test_paper_1k_is_the_paper_scene_with_a_smaller_shadow_map"
FST = "tests/test_envs.py::test_fast_is_the_paper_scene_without_shadows_or_reflections"
HS = "tests/test_baselines_drq.py::test_a_head_never_sees_the_other_part_of_the_action tests/test_baselines_sugarl.py::test_sugarl_parts_as_the_original"
PH = "tests/test_baselines_drq.py::test_joint_camera_methods_store_and_see_the_sensory_phase"
INV = "tests/test_baselines_sugarl.py::test_diagnostic_metrics_are_the_inverse_loss_and_the_loss_of_predicting_the_batch_mean tests/test_baselines_sugarl.py::test_sugarl_critic_target_by_hand"
NS = "tests/test_baselines_drqv2.py::test_nstep_return_by_hand_across_episode_ends tests/test_baselines_drqv2.py::test_drqv2_update_trains_the_critic_on_the_nstep_target"
V2 = "tests/test_baselines_drqv2.py"
STD = "tests/test_baselines_drqv2.py::test_drqv2_std_schedule_reaches_the_actor_at_the_trainers_agent_step tests/test_baselines_drqv2.py::test_linear_std_by_hand"
SGT = "tests/test_baselines_sugarl.py::test_sugarl_critic_target_by_hand"
SGI = "tests/test_baselines_sugarl.py::test_inverse_model_reads_the_conv_maps_of_s_detached_and_of_s_next tests/test_baselines_sugarl.py::test_inverse_trunk_learns_from_the_inverse_loss_only"
INIT = "tests/test_baselines_drq.py::test_drq_linear_layers_start_orthogonal_with_zero_bias"
FV = "tests/test_envs_fovea.py"
CL = "tests/test_claims.py"
SM = "tests/test_seams.py"
BI = "tests/test_bad_input.py"
SC = "tests/test_seams_calls.py"
DQ = "tests/test_baselines_drq.py::test_random_shift_is_a_replicate_padded_shift_within_bounds tests/test_baselines_drq.py::test_k_target_and_m_critic_views_on_a_hand_made_case tests/test_baselines_drq.py::test_frame_stacks_repeat_the_first_frame_of_an_episode tests/test_baselines_drq.py::test_sugarl_reward_and_per_part_critic_heads"

MUTANTS: list[M] = [
    # --- lambda-returns (motor.py)
    M("lambda_swap", "moser/motor.py", "(1 - lam) * value[t + 1] + lam * last", "lam * value[t + 1] + (1 - lam) * last", RS, "lambda and 1-lambda swapped"),
    M("lambda_bootstrap_vt", "moser/motor.py", "(1 - lam) * value[t + 1]", "(1 - lam) * value[t]", RS, "bootstrap from V(s_t) instead of V(s_t+1)"),
    M("lambda_not_reversed", "moser/motor.py", "return torch.stack(out[::-1])", "return torch.stack(out)", RS, "returns left in reversed time order"),
    # --- SAC (sac.py; the sensory policy is moser.sensory_sac.SensorySAC on top of it)
    M("sac_no_entropy_target", "harness/sac.py", " - self.log_alpha.exp() * next_logp", "", RS, "entropy term dropped from the soft target"),
    M("sac_max_twins", "harness/sac.py", "return torch.min(self.q_parts(nets[0], feat, action), self.q_parts(nets[1], feat, action))", "return torch.max(self.q_parts(nets[0], feat, action), self.q_parts(nets[1], feat, action))", RS, "max of twin critics instead of min"),
    M("sac_not_done_ignored", "harness/sac.py", "reward + not_done * self.cfg.gamma *", "reward + self.cfg.gamma *", RS, "terminals bootstrap anyway"),
    M("sac_alpha_sign", "harness/sac.py", "(-logp.detach() - self.target_entropy)", "(logp.detach() + self.target_entropy)", RS, "temperature loss sign flipped"),
    M("sac_polyak_reversed", "harness/sac.py", "tp.lerp_(p, self.cfg.tau)", "tp.lerp_(p, 1 - self.cfg.tau)", RS, "Polyak with 1-tau"),
    M("sac_polyak_online", "harness/sac.py", "tp.lerp_(p, self.cfg.tau)", "p.lerp_(tp, self.cfg.tau)", RS, "online critics pulled to the targets"),
    M("sac_tanh_sign", "harness/sac.py", "return log_prob - (2 *", "return log_prob + (2 *", RS, "tanh log-det correction sign flipped"),
    # --- intrinsic rewards (intrinsic.py)
    M("amim_prior", "moser/intrinsic.py", "post_h = categorical_entropy(post_logits).mean()", "post_h = categorical_entropy(prior_logits).mean()", IN, "AMIM from the prior entropy"),
    M("amim_args_swapped", "moser/intrinsic.py", "amim_reward(torch.cat(self.post_logits), torch.cat(self.prior_logits)", "amim_reward(torch.cat(self.prior_logits), torch.cat(self.post_logits)", IN, "the block feeds the prior as posterior"),
    M("nfp_zero_cond", "moser/intrinsic.py", "cond = torch.cat(self.conditions) if", "cond = torch.zeros_like(torch.cat(self.conditions)) if", IN, "NFP decoded with a zero view condition"),
    M("frm_sign", "moser/intrinsic.py", "return world_model.predict_reward(feat).mean()", "return -world_model.predict_reward(feat).mean()", IN, "FRM sign flipped"),
    M("weights_swapped", "moser/intrinsic.py", 'cfg.amim * terms.get("amim", 0.0)', 'cfg.nfp * terms.get("amim", 0.0)', IN, "AMIM weighted by the NFP weight"),
    M("settle_count_lost", "moser/intrinsic.py", "self.scored += len(self.feats)", "self.scored += 0", IN, "settled frames dropped from the block's mean"),
    M("gauss_no_constant", "harness/nets.py", "return -0.5 * sq - 0.5 * LOG_2PI * mean.shape[-3:].numel()", "return -0.5 * sq", f"{IN} {WM}", "Gaussian log-likelihood without its constant"),
    M("preprocess_no_shift", "harness/nets.py", "pixels.float() / 255.0 - 0.5", "pixels.float() / 255.0", f"{IN} {WM}", "pixels not centred to [-0.5, 0.5]"),
    # --- world model (world_model.py, rssm.py)
    M("kl_call_flipped", "moser/world_model.py", 'balanced_kl(post["logits"], prior["logits"],', 'balanced_kl(prior["logits"], post["logits"],', WM, "KL(prior||post) at the call site"),
    M("kl_balance_inverted", "moser/world_model.py", "self.cfg.kl_balance, self.cfg.free_nats", "1 - self.cfg.kl_balance, self.cfg.free_nats", WM, "1-balance passed at the call site"),
    M("kl_balance_inside", "moser/rssm.py", "return balance * to_prior + (1 - balance) * to_post", "return balance * to_post + (1 - balance) * to_prior", WM, "balance applied to the posterior side"),
    M("kl_direction", "moser/rssm.py", "return (lp.exp() * (lp - rp)).sum(-1).sum(-1)", "return (rp.exp() * (rp - lp)).sum(-1).sum(-1)", WM, "categorical KL computed the wrong way round"),
    M("rssm_no_reset", "moser/rssm.py", "keep = (1.0 - is_first.float()).unsqueeze(-1)", "keep = torch.ones_like(is_first.float()).unsqueeze(-1)", WM, "no state reset at is_first"),
    M("rssm_action_kept", "moser/rssm.py", "action = action * keep", "action = action", WM, "previous action not zeroed at is_first"),
    M("reward_mask_dropped", "harness/replay.py", "(1.0 - self.is_first.float()) if self.reward_mask is None else self.reward_mask.float()", "torch.ones_like(self.is_first.float())", WM, "first-step rewards not masked"),
    M("reward_mask_is_reset_flag", "moser/world_model.py", "valid = batch.reward_weights()", "valid = 1.0 - batch.is_first.float()", WM, "reward mask follows the RSSM reset flag (drops every window's first reward)"),
    M("replay_mask_from_forced_first", "harness/replay.py", "reward_mask=torch.as_tensor(1.0 - true_first)", "reward_mask=torch.as_tensor(1.0 - first)", WM, "replay's reward mask includes the forced window start"),
    # --- motor actor-critic (motor.py)
    M("actor_loss_sign", "moser/motor.py", "actor_loss = -(weight * returns).mean()", "actor_loss = (weight * returns).mean()", MO, "actor descends the return"),
    M("no_actor_step", "moser/motor.py", "self.actor_opt.step()", "pass  # self.actor_opt.step()", MO, "actor optimiser step commented out"),
    M("frozen_noop", "moser/motor.py", "p.requires_grad_(False)", "pass", MO, "frozen() leaves parameter grads on"),
    M("critic_unweighted", "moser/motor.py", "critic_loss = 0.5 * (weight * (", "critic_loss = 0.5 * ((", MO, "critic loss without the gamma^t weights"),
    # --- MINE (mine.py)
    M("mine_train_bound", "harness/mine.py", "j, m = _scores(net, xt[te], yt[te],", "j, m = _scores(net, xt[tr], yt[tr],", RMC, "reported MI is the training-split bound"),
    M("mine_no_bias_correction", "harness/mine.py", "loss = -(tj.mean() - torch.exp(lse - log_ema))", "loss = -(tj.mean() - lse)", RMC, "plain minibatch DV gradient"),
    M("mine_ema_weights_swapped", "harness/mine.py", "math.log1p(-cfg.ema_rate) + log_ema, math.log(cfg.ema_rate) + cur", "math.log(cfg.ema_rate) + log_ema, math.log1p(-cfg.ema_rate) + cur", RMC, "EMA mixes old and new the wrong way"),
    # --- replay (replay.py)
    M("replay_start_short", "harness/replay.py", "self.size - length + 1", "self.size - length", RMC, "newest valid start never sampled"),
    M("replay_start_long", "harness/replay.py", "self.size - length + 1", "self.size - length + 2", RMC, "windows run over the write position"),
    M("replay_oldest_off", "harness/replay.py", "oldest = self.total - self.size", "oldest = self.total - self.size + 1", RMC, "oldest valid start never sampled"),
    M("replay_condition_not_reloaded", "harness/replay.py", "getattr(self, key)[i] = arr[j]", 'if key != "condition": getattr(self, key)[i] = arr[j]', RMC, "condition column not restored by load"),
    # --- camera (envs/camera.py)
    M("camera_upper_exclusive", "harness/envs/camera.py", "np.any(new > hi)", "np.any(new >= hi)", RMC, "upper pose bound treated as exclusive"),
    M("camera_lower_exclusive", "harness/envs/camera.py", "np.any(new < lo)", "np.any(new <= lo)", RMC, "lower pose bound treated as exclusive"),
    # --- sensory blocks and evaluation (agent.py, envs/camera_env.py)
    M("block_first_frame_dropped", "moser/agent.py", "        if block is not None:\n", '        if block is not None and not info.get("sensor_applied"):\n', BL, "a block misses the frame its action produced (shifted alignment)"),
    M("block_not_settled_before_training", "moser/agent.py", "self._block.settle(self.wm, self.cfg.intrinsic)", "pass", BL, "an open block is scored by the model trained after it"),
    M("eval_posterior_global_rng", "moser/agent.py", "generator=None if training else self._eval_generator)", "generator=None)", BL, "evaluation samples posteriors from the global torch RNG"),
    M("eval_motor_global_rng", "moser/agent.py", '(mode == "eval"), generator=self._eval_generator)', '(mode == "eval"))', BL, "evaluation's motor mode samples from the global torch RNG"),
    M("condition_rejected_delta", "moser/agent.py", 'info.get("sensor_delta", action[self.motor_dim:])', "action[self.motor_dim:]", BL, "decoder conditioned on the rejected a^s after a reset"),
    M("env_delta_is_the_request", "harness/envs/camera_env.py", "delta = ((self._cam.pose - before) / self._cam.scale).astype(np.float32)", "delta = a[self.motor_dim:].astype(np.float32)", "tests/test_envs.py::test_out_of_bounds_resets_to_start_pose_by_default", "env reports the requested, not the applied, view change"),
    # --- run directory and resume (replay.py, sensory_sac.py, agent.py, trainer.py)
    M("capacity_no_reset_rows", "harness/envs/tasks.py", "return episodes * (self.episode_steps + 1)", "return episodes * self.episode_steps", f"{TR}::test_replay_capacity_counts_every_episode_reset_row", "replay capacity ignores the reset row of each episode"),
    M("sensory_replay_not_restored", "moser/sensory_sac.py", '        self.replay.load_state_dict(state["replay"])', "        pass", f"{TR}::test_resume_restores_sensory_replay_optimisers_and_rng", "resume leaves the sensory replay empty"),
    M("wm_optimiser_not_restored", "moser/agent.py", 'self.wm.optimizer.load_state_dict(state["wm_opt"])', "pass", f"{TR}::test_resume_restores_sensory_replay_optimisers_and_rng", "resume starts the world model's Adam afresh"),
    M("torch_rng_not_restored", "harness/trainer.py", 'torch.set_rng_state(state["torch_rng"])', "pass", f"{TR}::test_resume_restores_sensory_replay_optimisers_and_rng", "resume does not restore the torch RNG"),
    M("resume_from_scratch", "harness/checkpoint.py", 'if p.exists()]', 'if False]', f"{TR}::test_kill_after_a_mid_run_checkpoint_resumes_from_it", "a killed run restarts from step 0"),
    # --- DrQ and SUGARL (baselines/drq.py, baselines/sugarl.py, sac.py)
    M("drq_shift_range_short", "baselines/drq.py", "oy = torch.randint(0, 2 * pad + 1,", "oy = torch.randint(0, 2 * pad,", DQ, "vertical shifts never reach +pad"),
    M("drq_k_not_averaged", "harness/sac.py", "return torch.stack(targets).mean(0)", "return targets[0]", DQ, "soft target from the first of the K views only"),
    M("drq_m_first_view_only", "harness/sac.py", "for obs in obs_views:", "for obs in obs_views[:1]:", DQ, "critic loss on the first of the M views only"),
    M("drq_stack_no_padding", "harness/replay.py", "for i in range(1, L):", "for i in range(2, L):", DQ, "frame stacks reach into the previous episode"),
    M("heads_see_whole_action", "harness/sac.py", "torch.cat([feat, action[..., lo:hi]], -1)", "torch.cat([feat, action], -1)[..., : feat.shape[-1] + hi - lo]", HS, "a critic head sees the other part of the action"),
    M("actor_heads_mixed", "harness/sac.py", "mu, raw = torch.cat([m for m, _ in parts], -1), torch.cat([r for _, r in parts], -1)", "mu, raw = torch.cat(outs, -1).float().chunk(2, -1)", HS, "the heads' means and log-stds mixed across parts"),
    M("sugarl_unsplit", "baselines/drqv2.py", "split = (motor_dim, self.sensor_dim) if self.sensor_dim else (motor_dim,)", "split = (self.action_dim,)", HS, "SUGARL built with one critic MLP on the whole action"),
    M("phase_off_by_one", "baselines/drq.py", "self.phase(self._t), obs[\"camera\"])", "self.phase(self._t - 1), obs[\"camera\"])", PH, "the stored phase is the previous state's"),
    M("phase_not_seen", "baselines/drq.py", "return np.concatenate([camera, phase[..., :2]], -1) if self.cfg.sensor_phase else camera", "return np.concatenate([camera, 0 * phase[..., :2]], -1) if self.cfg.sensor_phase else camera", PH, "the critic never sees the phase"),
    M("inverse_loss_unweighted", "baselines/sugarl.py", "loss = weighted_mean((predicted - motor).pow(2).mean(-1), weight)", "loss = (predicted - motor).pow(2).mean()", INV, "the inverse model trains on episode-start rows"),
    M("drq_default_init", "baselines/drq.py", "        drq_weight_init(self.sac)  #", "        pass  #", INIT, "DrQ keeps torch's default init"),
    M("fovea_threshold_inclusive", "harness/envs/fovea.py", "np.where(a > 0.5, 1, np.where(a < -0.5, -1, 0))", "np.where(a >= 0.5, 1, np.where(a <= -0.5, -1, 0))", FV, "a^s = 0.5 already moves the fovea"),
    M("fovea_axes_swapped", "harness/envs/fovea.py", "out[..., r:r + fov_size, c:c + fov_size] = frames[..., r:r + fov_size, c:c + fov_size]", "out[..., c:c + fov_size, r:r + fov_size] = frames[..., c:c + fov_size, r:r + fov_size]", FV, "the mask puts rows and columns the other way round"),
    M("fovea_step_full_room", "harness/envs/fovea.py", "step = room // RELATIVE_STEPS", "step = room // 2", FV, "relative moves of half the room"),
    M("fovea_pvm_last_only", "harness/envs/fovea.py", "np.maximum.reduce(list(self._pvm))", "self._pvm[-1]", FV, "no persistence of vision: only this step's masked stack"),
    M("fovea_stack_filled_with_first", "harness/envs/fovea.py", "blank = np.zeros_like(self._frame(obs[\"pixels\"]))", "blank = self._frame(obs[\"pixels\"])", FV, "the stack starts with copies of the first frame (active-gym: zeros)"),
    M("fovea_grey_rgb_order", "harness/envs/fovea.py", "np.array([0.114, 0.587, 0.299])", "np.array([0.299, 0.587, 0.114])", FV, "the usual RGB grey, not SUGARL's BGR2GRAY-on-RGB"),
    M("verdict_either_ci", "reproduce/analyses/verdicts.py", "holds = (side(fin) == 1) & (side(mean) == 1)", "holds = (side(fin) == 1) | (side(mean) == 1)", CL, "a per-task win from the final or the mean alone"),
    M("verdict_any_task", "reproduce/analyses/rules.py", "    if all(v == HOLDS for v in verdicts):\n        return HOLDS", "    if any(v == HOLDS for v in verdicts):\n        return HOLDS", CL, "one task establishes a claim over every task"),
    M("verdict_one_seed", "reproduce/analyses/verdicts.py", "    if min(np.shape(final_a)[-1], np.shape(final_b)[-1]) < MIN_SEEDS:\n        return np.full(np.shape(fin[0]), SHORT_C)\n    holds", "    holds", CL, "the minimum-seed guard dropped: 2 seeds a side give a verdict"),
    M("poi_swapped", "reproduce/analyses/rules.py", "stats = V.aggregate(x.to_numpy(), y.to_numpy())", "stats = V.aggregate(y.to_numpy(), x.to_numpy())", CL, "probability of improvement of B over A"),
    M("poi_point_not_ci", "reproduce/analyses/verdicts.py", "np.where((p[1] > 0.5) & (d[1] > 0), HOLDS_C", "np.where((p[0] > 0.5) & (d[0] > 0), HOLDS_C", CL, "aggregate win judged on point estimates"),
    M("claims_unfinished_counted", "reproduce/analyses/rules.py", '& (frame["task"] == task)\n                 & frame["done"]]', '& (frame["task"] == task)]', CL, "unfinished runs judged as if finished"),
    M("free_nats_per_element", "moser/rssm.py", "    to_prior = categorical_kl(post_logits.detach(), prior_logits).mean()\n    to_post = categorical_kl(post_logits, prior_logits.detach()).mean()\n    if free > 0:\n        to_prior, to_post = to_prior.clamp(min=free), to_post.clamp(min=free)\n", "    to_prior = categorical_kl(post_logits.detach(), prior_logits)\n    to_post = categorical_kl(post_logits, prior_logits.detach())\n    if free > 0:\n        to_prior, to_post = to_prior.clamp(min=free), to_post.clamp(min=free)\n    to_prior, to_post = to_prior.mean(), to_post.mean()\n", SM, "free nats clamp each KL element before the mean"),
    M("wm_free_nats_dropped", "moser/world_model.py", "self.cfg.kl_balance, self.cfg.free_nats)", "self.cfg.kl_balance, 0.0)", SM, "the world model never passes its free nats"),
    M("eval_motor_sampled", "moser/agent.py", "deterministic=(mode == \"eval\"), generator=self._eval_generator", "deterministic=False, generator=self._eval_generator", SM, "evaluation acts with one motor sample, not the mode"),
    M("eval_sensory_stochastic", "moser/agent.py", "self.sensory.act(obs[\"camera\"], deterministic=(mode == \"eval\"))", "self.sensory.act(obs[\"camera\"], deterministic=False)", SM, "evaluation samples the sensory action"),
    M("camera_obs_raw", "harness/envs/camera_env.py", "cam = self._cam.normalise()", "cam = self._cam.pose.astype(np.float32)", SM, "the policies see the raw camera pose, not the normalised state"),
    M("drq_m_k_swapped", "baselines/drq.py", "self._views(obs, cam, self.cfg.m_critic), self._views(nxt, next_cam, self.cfg.k_target)", "self._views(obs, cam, self.cfg.k_target), self._views(nxt, next_cam, self.cfg.m_critic)", SM, "K views of s and M of s'"),
    M("drq_shared_shift", "baselines/drq.py", "views = [to_unit(random_shift(pixels, self.cfg.image_pad)) for _ in range(n)]", "views = [to_unit(random_shift(pixels, self.cfg.image_pad))] * n", SM, "every view of a batch shares one shift"),
    M("sugarl_reward_subtracted", "baselines/sugarl.py", 'return batch["reward"] + self.scale * bonus, scalars', 'return batch["reward"] - self.scale * bonus, scalars', INV, "the sensorimotor penalty enters the TD target as a bonus"),
    M("sugarl_scale_ignored", "baselines/sugarl.py", 'return batch["reward"] + self.scale * bonus, scalars', 'return batch["reward"] + bonus, scalars', INV, "the per-task scale is not applied where the reward enters the TD target"),
    M("fig4_iqm_is_mean", "reproduce/figures/aggregates.py", "metrics.aggregate_iqm(x)", "metrics.aggregate_mean(x)", SM, "Fig. 4's IQM is the mean"),
    M("tidy_seed_is_index", "reproduce/results/collect.py", '"seed": run.seed,', '"seed": len(parts),', SM, "the tidy CSV labels runs by their order, not their seed"),
    M("execute_no_done_check", "reproduce/sweep/jobs.py", "        if rd.is_done():\n            return 0\n", "", SM, "execute (the SLURM path) retrains a finished run"),
    # --- the run directory, the agent contract, bad input (harness/rundir.py, agent.py, config.py; reproduce/results/collect.py)
    M("trainer_takes_no_lock", "harness/trainer.py", "        if not self._lock.enter_context(self.rundir.lock()):", "        if False:", f"{TR}::test_a_run_directory_in_use_is_refused", "the trainer trains a directory another process holds"),
    M("lock_not_reentrant", "harness/rundir.py", "        if _HELD.get(key):", "        if False:", "tests/test_sweep.py::test_the_run_lock_is_reentrant_in_its_process_and_exclusive_across_processes", "a sweep worker deadlocks on its own lock (the trainer re-takes it)"),
    M("contract_unchecked", "harness/agent.py", "    missing = [m for m in CONTRACT_METHODS if not callable(getattr(agent, m, None))]", "    missing = []", "tests/test_extending.py::test_an_agent_missing_part_of_the_contract_is_refused_by_name", "an agent lacking part of the contract is trained"),
    M("mjcf_range_unchecked", "harness/config.py", "        if not 0 <= cam.mjcf < len(names):", "        if cam.mjcf < 0:", BI, "camera.mjcf=99 passes the config and fails at start"),
    M("field_type_unchecked", "harness/config.py", "    if hint is int:\n        return isinstance(value, int) and not isinstance(value, bool)", "    if hint is int:\n        return True", BI, "sensor_every=abc passes the config"),
    M("unreadable_rows_dropped", "reproduce/results/collect.py", "        tidy = pd.concat([tidy, kept], ignore_index=True) if len(kept) else tidy", "        pass", "tests/test_sweep.py::test_a_failed_run_keeps_its_rows_in_the_results tests/test_results_safety.py::test_an_unreadable_run_keeps_its_rows_even_with_replace", "a corrupt eval.csv drops the run's previous rows"),
    M('variant_retrains_default', 'reproduce/experiments.py', 'same_as_default = cell.camera_from is None and extra and resolves_to_default(method, task, profile, extra, here, built)', 'same_as_default = False', 'tests/test_registry.py::test_no_two_planned_runs_of_the_paper_share_a_resolved_config', "Fig. 5b trains each task's own k a second time"),
    M("reused_run_loses_its_setting", "reproduce/results/collect.py", '"variant": run.shown_variant,', '"variant": run.variant,', "tests/test_registry.py::test_a_reused_run_shows_its_setting_in_the_results", "fig5b's k=10 rows (fig3's run) are collected as the default"),
    M("dict_actions_swapped", "harness/envs/actions.py", "        return np.concatenate(parts)", "        return np.concatenate(parts[::-1])", "tests/test_envs_gym.py::test_dict_actions_give_the_flat_trajectory", "the Dict action's parts reach the env in the wrong order"),
    M("tensorboard_keeps_resumed_steps", "harness/loggers.py", "if not event.HasField(\"summary\") or event.step > resume_step:", "if not event.HasField(\"summary\"):", "tests/test_loggers.py::test_a_resumed_tensorboard_log_has_each_step_once", "a resumed run's TensorBoard log keeps the steps after its checkpoint"),
    M("trim_rewrites_finished_runs", "harness/rundir.py", "    if len(kept) < len(lines) or not lines[0].endswith(\"\\n\"):\n        ending = \"\\r\\n\" if lines[0].endswith(\"\\r\\n\") else \"\\n\"\n        kept[0] = kept[0] if kept[0].endswith(\"\\n\") else kept[0] + ending\n        atomic_write_bytes(path, \"\".join(kept).encode())", "    if True:\n        atomic_write_bytes(path, (\"\\n\".join(x.rstrip(\"\\r\\n\") for x in kept) + \"\\n\").encode())", "tests/test_extending.py::test_a_method_from_a_test_only_module_trains_through_reproduce_train", "a rerun of a finished run rewrites its CSVs with other line endings (as trim_csv did)"),
    M("plugin_modules_ignored", "reproduce/plugins.py", "    for name in names:\n        try:\n            importlib.import_module(name)", "    for name in []:\n        try:\n            importlib.import_module(name)", "tests/test_extending.py::test_a_method_from_a_test_only_module_trains_through_reproduce_train", "REPRODUCE_PLUGINS is not imported"),
    M("squeue_default_states", "reproduce/sweep/slurm.py", '["squeue", "-h", "-r", "-t", LIVE_STATES, "-o", "%i"]', '["squeue", "-h", "-r", "-o", "%i"]', "tests/test_slurm.py::test_a_job_between_requeue_and_restart_is_still_waited_for", "the sweep asks squeue for its default states: a requeued job looks ended and is submitted again"),
    M("viewmap_name_outside_runs", "reproduce/analyses/viewmap.py", 'if key is not None and key.method == "moser":', "if False:", "tests/test_viewmap.py::test_run_names_outside_a_runs_folder_keep_their_layout", "a run outside a `runs` folder (the lanes' runs) is named seed<k>, so every run's map lands in one file"),
    M("lanes_no_install_check", "scripts/evidence_lanes.sh", """    [ -x .venv/bin/reproduce ] || { echo "evidence lanes: .venv/bin/reproduce is missing: run 'bash scripts/setup.sh' first"; exit 1; }\n""", "", "tests/test_evidence_lanes.py::test_start_without_an_install_says_so_in_one_line_and_touches_nothing", "the lanes start without an install and mark every queued run failed"),
    M("lanes_broken_install_marks_failed", "scripts/evidence_lanes.sh", 'elif [ ! -f "$dir/config.json" ]; then', "elif false; then", "tests/test_evidence_lanes.py::test_a_harness_that_cannot_start_stops_the_lane_and_leaves_the_queue_queued", "a harness that cannot start marks the run failed and the lane goes through the queue"),
    M("lanes_no_rescore", "scripts/evidence_lanes.sh", 'if [ "$method" = moser ]; then', "if false; then", "tests/test_evidence_lanes.py::test_a_finished_moser_run_is_rescored_before_its_record_is_copied_and_others_are_not", "a finished MOSER run is not re-scored at the start pose before its checkpoint is lost with the machine"),
    M("lanes_rescore_not_kept", "scripts/evidence_lanes.sh", "camera_path.csv rescore.csv DONE", "camera_path.csv DONE", "tests/test_evidence_lanes.py::test_a_finished_moser_run_is_rescored_before_its_record_is_copied_and_others_are_not", "rescore.csv stays in the run directory and never reaches git"),
    M("lanes_rescore_failure_stops_lane", "scripts/evidence_lanes.sh", 'the run stays done"\n', 'the run stays done"; return 1\n', "tests/test_evidence_lanes.py::test_a_rescore_that_fails_leaves_the_run_done_its_record_copied_and_the_lane_going", "a failed re-score stops the lane before the finished run is copied and the next one taken"),
    M("lanes_rescore_redoes_existing", "scripts/evidence_lanes.sh", ' && [ ! -f "$d/rescore.csv" ]', "", "tests/test_evidence_lanes.py::test_rescore_takes_the_finished_moser_runs_here_that_lack_one_and_copies_them", "`rescore` scores again the runs that have a rescore.csv"),
    M("lanes_record_of_wrong_path", "scripts/evidence_lanes.sh", 'record_of() { echo "results/evidence/${1#"$RUNS"/}"; }', 'record_of() { echo "results/evidence/$1"; }', "tests/test_evidence_lanes.py::test_a_failed_run_is_marked_and_skipped_and_the_next_one_reaches_results", "a finished run's files are copied under its absolute path, not beside the other records"),
    M("collect_profile_seeds_only", "reproduce/hooks.py", "else replace(req, seeds=found))", "else req)", "tests/test_results_safety.py::test_collection_takes_every_seed_on_disk_unless_seeds_are_given", "collection takes only the profile's first N seeds: a third seed's run never reaches the results"),
    M("collect_overrides_given_seeds", "reproduce/hooks.py", "req if req.seeds is not None or found <= SEEDS[req.profile]", "req if found <= SEEDS[req.profile]", "tests/test_results_safety.py::test_collection_takes_every_seed_on_disk_unless_seeds_are_given", "an explicit --seeds is overridden by the seeds on disk"),
    M("runs_per_job_ignored", "reproduce/sweep/slurm.py", "                n = opts.runs_per_job\n", "                n = 1\n", "tests/test_slurm.py::test_two_runs_in_one_job_are_requeued_together_and_both_resume", "--runs-per-job submits one task per run"),
    M("pool_no_done_check", "reproduce/sweep/jobs.py", "        if job_dir(job).is_done():\n            report.done.append(job.run_dir)\n        else:\n            todo.append(job)", "        todo.append(job)", SM, "the local pool starts workers for finished runs"),
    M("dreamer_default_condition", "moser/config.py", 'field(default_factory=lambda: ModelConfig(condition="none"))', "field(default_factory=ModelConfig)", SM, "DreamerConfig's default decoder sees a^s"),
    M("without_view_keeps_condition", "baselines/dreamer.py", 'out["model"] = {**out.get("model", {}), "condition": "none"}', 'out["model"] = {**out.get("model", {})}', SM, "the fixed-view presets leave the condition to the default"),
    M("sugarl_reward_sign", "baselines/sugarl.py", "return -(predicted_motor - motor).pow(2).mean(-1)", "return (predicted_motor - motor).pow(2).mean(-1)", DQ, "inverse-model error rewarded instead of penalised"),
    # --- results and figures (reproduce/figures)
    M("table_std_population", "reproduce/figures/common.py", "arr.std(ddof=1)", "arr.std(ddof=0)", PL, "tables use the population std"),
    M("final_is_first_eval", "reproduce/figures/common.py", 'frame.groupby(RUN_KEYS, dropna=False)["step"].idxmax()', 'frame.groupby(RUN_KEYS, dropna=False)["step"].idxmin()', PL, "final performance read from the first evaluation"),
    M("fig7_step_exclusive", "reproduce/figures/bars.py", 'before = run[run["step"] <= step]', 'before = run[run["step"] < step]', PL, "Fig. 7 misses the evaluation at the step itself"),
    M("curve_partial_as_full", "reproduce/figures/curves.py", 'full = stats[stats["count"] == n]', 'full = stats', PL, "a mean of fewer seeds drawn as the mean of all"),
    M("comparison_one_budget", "reproduce/figures/curves.py", '("" if t == last[task] else', '("" if t == last.max() else', PL, "finished runs of a shorter-budget task named as unfinished"),
    M("rliable_unseeded", "reproduce/figures/aggregates.py", "        np.random.seed(seed)  # StratifiedBootstrap", "        pass  # StratifiedBootstrap", PL, "bootstrap CIs not reproducible"),
    M("baseline_after_update", "moser/sensory_sac.py", "            centred = float(reward) - self.baseline\n            self.baseline += rate * (float(reward) - self.baseline)\n", "            self.baseline += rate * (float(reward) - self.baseline)\n            centred = float(reward) - self.baseline\n", RS, "r^s centred by a mean that already includes it"),
    M("baseline_not_resumed", "moser/sensory_sac.py", "        self.baseline = state.get(\"baseline\")", "        self.baseline = None", RS, "the running mean of r^s restarts on resume"),
    M("replay_share_swapped", "reproduce/analyses/sensory_replay.py", "between = float(means.var() / total)", "between = float((reward - means).var() / total)", VM, "within-episode variance reported as between"),
    M("replay_corr_not_demeaned", "reproduce/analyses/sensory_replay.py", "p_res = (pose - pose.mean(1, keepdims=True)).reshape(n, -1)", "p_res = pose.reshape(n, -1)", VM, "within-episode correlation mixes in the camera's drift"),
    M("rank_reversed", "reproduce/analyses/viewmap.py", "rho[t] = float(\"nan\") if constant else float(spearmanr(values, mine).statistic)", "rho[t] = float(\"nan\") if constant else -float(spearmanr(values, mine).statistic)", VM, "viewmap's rank agreement with MINE reversed"),
    M("sac_bf16_outputs", "harness/sac.py", "            return upcast(net(x))", "            return net(x)", PR, "SAC losses and targets computed from bf16 outputs"),
    M("sac_bf16_ignored", "harness/sac.py", "action_split\n        self.autocast_dtype = autocast_dtype\n", "action_split\n        self.autocast_dtype = None\n", PR, "DrQ's precision setting silently ignored"),
    # --- rendering (envs/camera.py)
    M("paper1k_not_applied", "harness/envs/camera.py", "model.vis.quality.shadowsize = min(asked, PAPER_1K_SHADOW)", "pass", P1K, "'paper-1k' renders the full shadow map"),
    M("paper1k_model_changed", "harness/envs/camera.py", "        model.vis.quality.shadowsize = asked\n", "        pass\n", P1K, "'paper-1k' shrinks the shadow map of every later renderer of the model"),
    M("fast_keeps_shadows", "harness/envs/camera.py", "        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0\n", "        pass\n", FST, "'fast' still draws the shadow pass"),
    M("fast_keeps_reflections", "harness/envs/camera.py", "        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0\n", "        pass\n", FST, "'fast' still draws the reflection pass"),
    M("precision_dedupe_ignores_machine", "reproduce/experiments.py", "same = trained_dict if here else resolved_dict", "same = resolved_dict", "tests/test_projection.py", "`precision` trains fp32 twice where auto is fp32"),
    M("precision_dedupe_ignores_gpu", "harness/machine.py", "if device == \"cpu\" or (device == \"auto\" and not nvidia_gpu_visible()):", "if device in (\"cpu\", \"auto\"):", "tests/test_projection.py", "a GPU node's auto is taken for the planner's CPU"),
    M("published_gpu_at_every_profile", "reproduce/sweep/projection.py", "    if profile == \"paper\":\n        return Rate(", "    if True:\n        return Rate(", "tests/test_projection.py", "the paper's GPU hours are applied to smoke-sized networks"),
    M("evaluations_every_mark", "reproduce/sweep/jobs.py", "        step = min(budget, -(-mark // episode) * episode)", "        step = min(budget, mark)", "tests/test_sweep.py::test_dry_run_counts_runs_steps_and_projects_hours", "evaluations counted at every eval mark, not at episode ends"),
    M("seed_steps_at_loop_rate", "reproduce/sweep/projection.py", "seed = max(0, job.seed_env_steps - (job.budget - left))", "seed = 0", "tests/test_sweep.py::test_dry_run_counts_runs_steps_and_projects_hours", "the seed steps, collected without updates, are timed as training"),
    M("memory_without_replay", "reproduce/sweep/projection.py", "row[\"peak_rss_bytes\"] + job.replay_rows * row[\"replay_bytes_per_row\"]", "row[\"peak_rss_bytes\"]", "tests/test_sweep.py::test_dry_run_counts_runs_steps_and_projects_hours", "peak memory leaves out the replay"),
    M("disk_one_checkpoint", "reproduce/sweep/projection.py", "\"checkpoints\": None if row is None else 2 * row[\"checkpoint_bytes\"]", "\"checkpoints\": None if row is None else row[\"checkpoint_bytes\"]", "tests/test_sweep.py::test_dry_run_counts_runs_steps_and_projects_hours", "disk forgets checkpoint.prev.pt"),
    M("total_hides_unmeasured", "reproduce/sweep/projection.py", "return fmt(v) + (\"+\" if v is not None and c.missing[col] else \"\")", "return fmt(v)", "tests/test_sweep.py::test_dry_run_counts_runs_steps_and_projects_hours", "a total that leaves runs out reads as complete"),
    M("paper_counts_shared_twice", "reproduce/commands/paper.py", "jobs[name] = [j for j in own if j.run_dir not in seen]", "jobs[name] = own", "tests/test_projection.py", "`reproduce paper` counts Table 1's runs again"),
    M("plot_pools_profiles", "reproduce/figures/draw.py", "    if len(profiles) == 1:\n        return {profiles[0]: draw(name, frame, out, opts)}", "    if True:\n        return {profiles[0]: draw(name, frame, out, opts)}", "tests/test_projection.py", "`reproduce plot` pools smoke and small seeds into one curve"),
    M("viewmap_strip", "reproduce/figures/viewmap.py", "    ncols = min(3, len(terms))", "    ncols = len(terms)", "tests/test_viewmap.py::test_map_of_smoke_run", "the viewmap's heat maps are a 5:1 strip again"),
    M("joint_critic_min_of_sums", "harness/sac.py", "return torch.min(self.q_parts(nets[0], feat, action), self.q_parts(nets[1], feat, action)).sum(-1)", "return torch.min(self.q_parts(nets[0], feat, action).sum(-1), self.q_parts(nets[1], feat, action).sum(-1))", DQ, "min over twins of the summed heads, not per head"),
    # --- MOSER as its authors ran it (docs/moser.md): the reward form at its call site, the terminal, the protocols
    M("amim_form_ignored_at_block", "moser/intrinsic.py", "torch.cat(self.prior_logits), cfg.amim_form).item()", "torch.cat(self.prior_logits), \"posterior_entropy\").item()", BL, "the block scores Eq. 4's -H(posterior) whatever the config says"),
    M("amim_default_literal", "moser/config.py", '    amim_form: str = "info_gain"', '    amim_form: str = "posterior_entropy"', IN, "the default AMIM is Eq. 4's, not the release's information gain"),
    M("reset_never_terminal", "moser/agent.py", 'block.terminal = self.cfg.sensory.terminal_on_reset and bool(info.get("sensor_terminal", False))', "block.terminal = False", BL, "a camera reset bootstraps although the config ends the sensory episode"),
    M("start_eval_moves_camera", "harness/evaluation.py", "            if camera == \"start\" and len(action) > motor_dim:", "            if False:", "tests/test_moser_protocols.py", "eval_camera=start lets the sensory policy move the camera"),
    M("rescore_other_episodes", "reproduce/analyses/rescore.py", "seeds = evaluation_seeds(cfg, evals - 1, episodes)", "seeds = evaluation_seeds(cfg, evals, episodes)", "tests/test_moser_protocols.py::test_rescore_gives_the_runs_own_rows_under_each_protocol", "rescore scores other episodes than the run's last evaluation"),
    M("old_defaults_not_adopted", "harness/rundir.py", "        if not adopted:\n            return cfg, []", "        if True:\n            return cfg, []", "tests/test_moser_protocols.py::test_a_run_saved_under_the_old_defaults_resumes_under_them", "a run saved under the old defaults is refused (or retrained under new ones)"),
    # --- the fixture test: bookkeeping exact on any machine, numbers within a stated tolerance
    M("eval_row_episodes_off", "harness/evaluation.py", '"return_max": float(np.max(r)), "episodes": len(r),', '"return_max": float(np.max(r)), "episodes": len(r) + 1,', "tests/test_layers.py::test_a_run_from_before_the_move_resumes_exactly", "eval.csv counts one episode too many: bookkeeping the fixture holds exactly on any machine"),
    M("forced_flags_ignored", "harness/machine.py", "    forced = os.environ.get(FLAGS_ENV)\n", "    forced = None\n", "tests/test_precision.py", "REPRODUCE_CPU_BF16_FLAGS is ignored, so check_any_cpu.sh tests one path only"),
    # --- the claims' verdict rule, its power and the evidence queue (docs/claims.md)
    M("claims_z_interval", "reproduce/analyses/verdicts.py", "    half = stats.t.ppf(0.5 + level / 2, _df(va, vb, na, nb)) * np.sqrt(va + vb)", "    half = stats.norm.ppf(0.5 + level / 2) * np.sqrt(va + vb)", "tests/test_claims_calibration.py", "a z interval in place of Welch's t"),
    M("claims_min_seeds_2", "reproduce/analyses/verdicts.py", "MIN_SEEDS = 3\n", "MIN_SEEDS = 2\n", "tests/test_claims_calibration.py::test_better_rule_false_verdicts_within_5_percent_under_the_null", "the per-task rule decides from 2 seeds a side"),
    M("claims_agg_min_seeds_2", "reproduce/analyses/verdicts.py", "AGG_MIN_SEEDS = 4\n", "AGG_MIN_SEEDS = 2\n", "tests/test_claims_calibration.py::test_aggregate_rule_calibration_at_four_tasks", "the aggregate rule decides where its bootstrap is anti-conservative"),
    M("claims_power_one_sided", "reproduce/analyses/verdicts.py", "    crit, ncp = stats.t.ppf(1 - alpha / 2, df), np.asarray(delta, float) / se", "    crit, ncp = stats.t.ppf(1 - alpha, df), np.asarray(delta, float) / se", "tests/test_claims_calibration.py::test_seeds_needed_is_cohens_table", "power from a one-sided critical value: too few seeds asked for"),
    M("claims_power_ncp_without_n", "reproduce/analyses/verdicts.py", "df, se = _df(np.asarray(va, float), np.asarray(vb, float), na, nb), np.sqrt(va + vb)", "df, se = _df(np.asarray(va, float), np.asarray(vb, float), na, nb), np.sqrt(np.square(sa) + np.square(sb))", "tests/test_claims_calibration.py::test_seeds_needed_is_cohens_table", "the noncentrality ignores the seed count"),
    M("claims_queue_ignores_claim_weight", "reproduce/analyses/next_runs.py", "return math.inf if cost == 0 else (1 / count[unit[0]]) / cost", "return math.inf if cost == 0 else 1 / cost", "tests/test_claims.py::test_next_ranks_claims_settled_per_cpu_hour", "the queue counts each comparison as a whole claim"),
    M("claims_queue_charges_shared_runs", "reproduce/analyses/next_runs.py", "cost = sum(planner.runs[k].hours for k in unit[2] if k not in taken)", "cost = sum(planner.runs[k].hours for k in unit[2])", "tests/test_claims.py::test_next_counts_a_run_that_claims_share_once", "the queue charges a run two claims share twice"),
    # --- DrQ-v2 and SUGARL on it (harness/replay.py n-step transitions, baselines/drqv2.py, baselines/sugarl.py)
    M("nstep_first_reward_only", "harness/replay.py", "        for i in range(nstep):\n            reward +=", "        for i in range(1):\n            reward +=", NS, "the n-step return keeps only r_t"),
    M("nstep_discount_one_step", "harness/replay.py", "np.full(batch, gamma**nstep, np.float32)", "np.full(batch, gamma, np.float32)", NS, "an n-step bootstrap discounted by gamma, not gamma^n"),
    M("nstep_crossing_kept", "harness/replay.py", "weight = np.prod(1.0 - first[history:], axis=0).astype(np.float32)", "weight = (1.0 - first[-1]).astype(np.float32)", NS, "n-step windows that cross an episode start count"),
    M("drqv2_bootstraps_from_s1", "baselines/drqv2.py", "return self.sample_transitions(self.batch, self.nstep, self.cfg.gamma)", "return self.sample_transitions(self.batch, self.nstep, self.cfg.gamma, next_k=1)", NS, "DrQ-v2 bootstraps its n-step return from s_{t+1}"),
    M("std_on_update_clock", "baselines/drqv2.py", "return linear_std(self.schedule, self.agent_steps)", "return linear_std(self.schedule, self.updates)", STD, "the std schedule runs on updates, not on the trainer's agent steps"),
    M("std_counts_eval_steps", "baselines/drqv2.py", "        if training:\n            self.agent_steps += 1", "        self.agent_steps += 1", STD, "evaluation steps advance the std schedule"),
    M("std_schedule_unclipped", "baselines/drqv2.py", "mix = min(max(step / duration, 0.0), 1.0)", "mix = step / duration", STD, "the std keeps falling past the schedule's end"),
    M("drqv2_actor_on_attached_maps", "baselines/drqv2.py", "rep = rep.detach()  # the actor's trunk", "rep = rep  # the actor's trunk", V2 + "::test_drqv2_actor_learns_on_detached_conv_maps_and_moves_only_its_own_weights", "the actor loss reaches the encoder"),
    M("drqv2_hard_target", "baselines/drqv2.py", "tp.lerp_(p, self.cfg.tau)", "tp.copy_(p)", V2 + "::test_target_critic_follows_the_critic_by_tau_every_update", "the target critic copied, not Polyak-averaged"),
    M("drqv2_conv_default_init", "baselines/drqv2.py", "drq_weight_init(net, convs=True)", "drq_weight_init(net)", V2 + "::test_drqv2_encoder_and_init_as_the_original", "DrQ-v2's convolutions keep torch's init"),
    M("actor_saturation_of_noisy_action", "baselines/drqv2.py", "(mu.detach().abs() > 0.99)", "(action.detach().abs() > 0.99)", V2 + "::test_actor_saturation_is_the_share_of_mean_outputs_beyond_0_99", "actor_saturation counts the noisy action at its bounds, not the mean"),
    M("actor_spread_over_every_row", "baselines/drqv2.py", "weighted_std(mu.detach(), weight)", "mu.detach().std(0)", V2 + "::test_actor_spread_is_the_std_of_the_mean_over_the_batchs_states", "actor_spread counts the windows that are no transition (and is the sample std)"),
    M("drqv2_critic_lr_fixed", "baselines/drqv2.py", "self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr)", "self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=1e-4)", "tests/test_plots.py::test_sugarl_backbone_plans_drqv2_at_drqs_lr_and_draws_every_label_final_by_hand", "the critic's lr ignores the config (lr=1e-3 does not reach it)"),
    M("r_sm_per_transition_by_default", "baselines/sugarl.py", 'bonus = weighted_mean(r_sm, weight) if self.cfg.r_sm_mode == "batch_mean" else r_sm', "bonus = r_sm", SGT, "the released batch-mean r_sm applied per transition"),
    M("r_sm_mean_over_crossing_rows", "baselines/sugarl.py", "weighted_mean(r_sm, weight) if", "r_sm.mean() if", SGT, "the batch mean of r_sm counts windows that are no transition"),
    M("release_discount_gamma_n", "baselines/sugarl.py", "cfg.gamma ** (self.nstep - 1)", "cfg.gamma ** self.nstep", SGT, "the released target's discount gamma^(n-1) taken as gamma^n"),
    M("inverse_sees_s_twice", "baselines/sugarl.py", "self.inverse_step(rep.detach(), step_rep,", "self.inverse_step(rep.detach(), rep.detach(),", SGI, "the inverse model reads s twice, not (s, s')"),
    M("inverse_sees_s_far", "baselines/sugarl.py", 'if "step_obs" in batch:', "if False:", SGI, "with td_target=nstep the inverse model reads s_{t+n}, not s_{t+1}"),
    M("inverse_trains_encoder", "baselines/sugarl.py", "self.inverse_step(rep.detach(),", "self.inverse_step(rep,", SGI, "the inverse loss reaches the encoder (s not detached)"),
    M("inverse_trunk_frozen", "baselines/sugarl.py", "torch.optim.Adam(self.inverse.parameters(), lr=cfg.inverse_lr)", "torch.optim.Adam(self.inverse.pred_net.parameters(), lr=cfg.inverse_lr)", SGI, "the inverse model's trunk gets no step from its loss"),
    # --- plugins at the entry points, agents' own train.csv columns
    M("worker_without_plugins", "reproduce/sweep/jobs.py", "    load_plugins()  # a spawned worker", "    pass  # a spawned worker", "tests/test_plugins.py::test_a_plugin_experiment_lists_plans_trains_draws_and_shows_its_status", "a sweep worker does not load the plugins: a plugin's method is unknown there"),
    M("api_without_plugins", "reproduce/__init__.py", "    load_plugins()  # the API sees", "    pass  # the API sees", "tests/test_plugins.py::test_a_plugin_experiment_lists_plans_trains_draws_and_shows_its_status", "the Python API does not see the plugins' methods, tasks and experiments"),
    M("plugin_error_traceback", "reproduce/plugins.py", "        except Exception as err:  # noqa: BLE001 - any failure of a plugin", "        except ImportError as err:  # noqa: BLE001 - any failure of a plugin", "tests/test_plugins.py::test_a_plugin_that_raises_is_one_line_naming_it", "a plugin that raises is reported without naming the plugin"),
    M("trainer_names_moser_columns", "harness/trainer.py", '"updates", "steps_per_s",\n                 "wall_s"]', '"updates", "steps_per_s",\n                 "wall_s", "sensor_alpha", "r_amim"]', "tests/test_plugins.py::test_a_plugin_experiment_lists_plans_trains_draws_and_shows_its_status", "every method's train.csv gets MOSER's columns"),
    M("resume_drops_old_columns", "harness/rundir.py", "        return header + added", "        return columns", "tests/test_baselines.py::test_an_old_runs_wider_train_header_is_kept_on_resume", "a resumed old run's train.csv loses the columns its agent no longer declares"),
    # --- the fused update: RSSM filter over a sequence, column-phase decoder (tests/test_update_equivalence.py)
    M("observe_embed_off_by_one", "moser/rssm.py", "F.linear(deter, w_deter) + embed_part[t])", "F.linear(deter, w_deter) + embed_part[t - 1])", "tests/test_update_equivalence.py " + WM, "the fused filter's posterior sees the previous frame's embedding"),
    M("observe_action_off_by_one", "moser/rssm.py", "F.linear(stoch, w_stoch) + action_part[t])", "F.linear(stoch, w_stoch) + action_part[t - 1])", "tests/test_update_equivalence.py " + WM, "the fused filter's prior gets the action one step late"),
    M("observe_action_not_zeroed", "moser/rssm.py", "F.linear(actions * keep, img_first.weight[:, sk:]", "F.linear(actions, img_first.weight[:, sk:]", "tests/test_update_equivalence.py " + WM, "the fused filter keeps the action at episode starts"),
    M("observe_stoch_not_reset", "moser/rssm.py", "deter, stoch = deter * keep[t], stoch * keep[t]", "deter, stoch = deter * keep[t], stoch", "tests/test_update_equivalence.py " + WM, "the fused filter keeps the stochastic state at episode starts"),
    M("observe_reset_skipped", "moser/rssm.py", "            if resets[t]:", "            if False:", "tests/test_update_equivalence.py " + WM, "the fused filter never resets"),
    M("observe_deter_weight_wrong_end", "moser/rssm.py", "post_first.weight[:, :d]", "post_first.weight[:, -d:]", "tests/test_update_equivalence.py", "the posterior's deter weights taken from the embedding end of the layer"),
    M("observe_prior_head_shifted", "moser/rssm.py", "prior_logits = upcast(self.prior_net(deter))", "prior_logits = upcast(self.prior_net(deter.roll(1, 0)))", "tests/test_update_equivalence.py " + WM, "the batched prior head reads the previous step's state"),
    M("observe_uniforms_swapped", "moser/rssm.py", "uniform=uniform[t, 1])", "uniform=uniform[t, 0])", "tests/test_update_equivalence.py", "the posterior sample reuses the prior's uniforms"),
    M("observe_prior_uniforms", "moser/rssm.py", "uniform=uniform[:, 0])}", "uniform=uniform[:, 1])}", "tests/test_update_equivalence.py", "the prior sample uses the posterior's uniforms"),
    M("gru_split_order", "moser/rssm.py", "gi_rz, gi_n = upcast(F.linear(x, cell.weight_ih, cell.bias_ih)).split([2 * d, d], -1)", "gi_n, gi_rz = upcast(F.linear(x, cell.weight_ih, cell.bias_ih)).split([d, 2 * d], -1)", "tests/test_update_equivalence.py tests/test_precision.py::test_written_out_gru_is_the_gru_cell", "the GRU's input gates split in the wrong order"),
    M("onehot_shifted", "moser/rssm.py", "torch.arange(k, device=idx.device)", "torch.arange(1, k + 1, device=idx.device)", "tests/test_update_equivalence.py", "the one-hot marks the next class"),
    M("phase_kernel_order", "harness/nets.py", ".permute(0, 4, 1, 2, 3).reshape(cin, 2 * cout, k, kw // 2)", ".permute(0, 1, 4, 2, 3).reshape(cin, 2 * cout, k, kw // 2)", "tests/test_update_equivalence.py", "column-phase kernels ordered (c, q), read back as (q, c)"),
    M("phase_image_transposed", "harness/nets.py", ".reshape(n, h, 2 * w, c2 // 2).permute(0, 3, 1, 2)", ".reshape(n, h, 2 * w, c2 // 2).permute(0, 3, 2, 1)", "tests/test_update_equivalence.py", "the column phases read back as a transposed image"),
    M("channel_bias_interleaved", "harness/nets.py", "(rows + bias.repeat(w))", "(rows + bias.repeat_interleave(w))", "tests/test_update_equivalence.py", "the rows' bias repeated per channel instead of per pixel"),
    M("decoder_hidden_bias_dropped", "harness/nets.py", "h = F.relu(add_channel_bias(transposed_conv_stride2(h, conv.weight), conv.bias))", "h = F.relu(transposed_conv_stride2(h, conv.weight))", "tests/test_update_equivalence.py", "the decoder's hidden transposed convolutions lose their biases"),
    M("image_channels_reversed", "harness/nets.py", "torch.stack(pixels.unbind(-3), -1)", "torch.stack(pixels.unbind(-3)[::-1], -1)", "tests/test_update_equivalence.py " + WM, "channels-last training frames in BGR order"),
    M("log_prob_partial_sum", "harness/nets.py", 'reduction="none").sum((-3, -2, -1))', 'reduction="none").sum((-2, -1))', "tests/test_update_equivalence.py " + WM, "the image log-likelihood summed over two of its three axes"),
    # --- issue 35 seams: each through the real call (tests/test_seams_calls.py)
    M("eval_return_last_episode", "harness/evaluation.py", '"return": float(np.mean(r)),', '"return": float(r[-1]),', f"{SC}::test_the_logged_evaluation_return_is_the_mean_of_its_episodes", "eval.csv's return is the last episode's, not the mean of the evaluation's episodes"),
    M("sac_default_target_entropy_sign", "harness/sac.py", "self.target_entropy = -float(action_dim) if", "self.target_entropy = float(action_dim) if", f"{SC}::test_sac_temperature_moves_towards_the_default_target_entropy", "the default target entropy is +|A|: DrQ's and MF-joint's temperature moves the wrong way"),
    M("phase_acted_ahead", "baselines/drq.py", "state = self._state(np.asarray(camera, np.float32), self.phase(self._t))", "state = self._state(np.asarray(camera, np.float32), self.phase(self._t + 1))", f"{SC}::test_joint_methods_act_on_the_sensory_phase_they_store", "joint camera methods act on the next state's phase, not the one they store"),
    M("plan_config_shared_across_seeds", "reproduce/registry.py", "key = (run.method, run.task, run.seed, run.profile, run.planned_overrides)", "key = (run.method, run.task, run.profile, run.planned_overrides)", f"{SC}::test_runs_grouped_per_job_in_a_local_sweep_each_train_their_own_seed", "a plan's configs are memoised without the seed: every run of a sweep trains seed 0, whatever its seed<k> directory"),
    M("motor_mode_one_sample", "moser/motor.py", "deterministic: bool = False, mode_samples: int = 100,", "deterministic: bool = False, mode_samples: int = 1,", f"{SC}::test_the_evaluation_motor_action_is_the_mode_the_agent_really_asks_its_actor_for", "the evaluation's motor mode is one sample (the default the agent relies on), not the best of 100"),
    # --- issue 34: the run directory as the one reader, configs built once
    M('train_job_builds_again', 'reproduce/sweep/jobs.py', '    cfg = run_config(run)\n', '    cfg = method_config(run.method, run.profile, list(run.planned_overrides), task=run.task, seed=run.seed)\n', 'tests/test_run_reader.py::test_each_runs_config_is_built_once_from_plan_to_worker', "a sweep run's config is built again when its job is made"),
    M('worker_builds_again', 'reproduce/sweep/jobs.py', '    if not config:\n        cfg = method_config(', '    if True:\n        cfg = method_config(', 'tests/test_run_reader.py::test_each_runs_config_is_built_once_from_plan_to_worker', "every sweep worker builds its run's config again from the presets"),
    M('worker_camera_not_resolved', 'reproduce/sweep/jobs.py', '        at_start = [o for o in overrides if o.startswith(FROM_RUN)] + extra\n', '        at_start = extra\n', 'tests/test_run_reader.py::test_each_runs_config_is_built_once_from_plan_to_worker', "Fig. 7's runs train on the default camera, not MOSER's"),
    M('selection_plans_again', 'reproduce/hooks.py', '    have_methods, have_tasks = members(name)\n', '    full = plan(name, "smoke", 1) if tasks or methods else []\n    have_methods, have_tasks = list(dict.fromkeys(r.method for r in full)), list(dict.fromkeys(r.task for r in full))\n', 'tests/test_run_reader.py::test_each_runs_config_is_built_once_from_plan_to_worker', '--tasks/--methods plan the experiment a second time, building its configs again'),
    M('paper_builds_per_experiment', 'reproduce/commands/paper.py', '        own = hooks_of(name).jobs(name, req)\n', '        own = hooks_of(name).jobs(name, Request(req.profile, req.seeds, runs=req.runs, results=req.results))\n', 'tests/test_run_reader.py::test_each_runs_config_is_built_once_from_plan_to_worker', "`reproduce paper` builds a shared run's config once per experiment that plans it"),
    M('collect_reads_around_rundir', 'reproduce/results/collect.py', '        frame = RunDir(run_dir).rows(source, needed=REQUIRED, numbers=tuple(keep))\n', '        frame = pd.read_csv(Path(run_dir) / f"{source}.csv")\n', 'tests/test_run_reader.py::test_a_run_written_through_rundir_is_read_back_through_it', 'collection reads run CSVs with a reader of its own'),
    M('layout_keeps_default', 'harness/rundir.py', '        return RunKey(method, task, profile, "" if variant == "default" else variant, int(seed[4:]))', '        return RunKey(method, task, profile, variant, int(seed[4:]))', 'tests/test_run_reader.py::test_a_run_written_through_rundir_is_read_back_through_it', "claims and status take the default runs for a variant named 'default'"),
    M('scan_takes_any_seed_folder', 'harness/rundir.py', '    return [rd for rd in found if rd.layout() is not None]', '    return list(found)', 'tests/test_run_reader.py::test_a_run_written_through_rundir_is_read_back_through_it', 'status and claims take a folder not laid out as a run for one'),
    # --- the DrQ family's shift on uint8 (issue 33) and the camera course (issue 32)
    M("shift_axes_swapped", "baselines/drq.py", "out[i] = padded[i, :, y:y + h, x:x + w]", "out[i] = padded[i, :, x:x + h, y:y + w]", "tests/test_baselines_drqv2.py::test_random_shift_equals_drqv2_bilinear_grid_sample_of_integer_shifts tests/test_baselines_drq.py::test_random_shift_is_a_replicate_padded_shift_within_bounds", "the CPU shift crops at (dx, dy), not (dy, dx)"),
    M("unit_scale_dropped", "baselines/drq.py", "return pixels.float().div_(255.0)", "return pixels.float()", "tests/test_baselines_drqv2.py::test_drqv2_batch_is_the_shifted_frames_scaled tests/test_seams.py::test_drq_agent_hands_sac_m_views_of_s_and_k_independent_views_of_s_prime", "the shifted uint8 frames reach the update unscaled (0-255)"),
    M("another_method_diffed", "harness/rundir.py", "        if foreign:  # options this config class", "        if False:  # options this config class", "tests/test_run_reader.py::test_a_run_of_another_method_is_named_not_diffed", "a run of another method is answered with a list of differing fields"),
    M("sweep_counts_unreadable", "reproduce/hooks.py", "bad = len(report[\"unreadable\"]) + len(report[\"skipped\"])", "bad = 0", "tests/test_results_safety.py::test_a_sweep_with_one_unreadable_eval_csv_says_how_many_it_collected", "a sweep with an unreadable eval.csv says every run was collected"),
    M("inverse_terms_swapped", "reproduce/figures/curves.py", 'INVERSE_MODEL_TERMS = {"inverse_loss": "inverse-model loss", "motor_action_var": "motor-action variance"}', 'INVERSE_MODEL_TERMS = {"inverse_loss": "motor-action variance", "motor_action_var": "inverse-model loss"}', "tests/test_plots.py::test_sugarl_inverse_collects_both_terms_and_draws_each_as_its_own_line", "SUGARL's inverse-model loss drawn under the variance's name"),
    M("inverse_loss_not_collected", "reproduce/results/collect.py", '"return",\n              "inverse_loss", "motor_action_var"],', '"return",\n              "motor_action_var"],', "tests/test_plots.py::test_sugarl_inverse_collects_both_terms_and_draws_each_as_its_own_line", "the train source drops SUGARL's inverse-model loss"),
    M("course_bin_edges", "reproduce/analyses/camera_course.py", "if end - width < float(r[\"step\"]) <= end]", "if end - width <= float(r[\"step\"]) < end]", "tests/test_camera_course.py", "a train row at a bin's end counted in the next bin"),
]


def _ignore(directory: str, names: list[str]) -> set[str]:
    skip = {n for n in names if n in SKIP_ANY}
    if Path(directory).resolve() == ROOT:
        skip |= {n for n in names if n in SKIP_TOP}
    return skip


def _copy_repo(dest: Path) -> Path:
    repo = dest / "repo"
    shutil.copytree(ROOT, repo, ignore=_ignore, symlinks=True)
    return repo


def _check_snippet(m: M) -> str | None:
    """None if `original` occurs exactly once in the working tree's file, else the reason."""
    path = ROOT / m.file
    if not path.exists():
        return f"{m.file} does not exist"
    n = path.read_text().count(m.original)
    return None if n == 1 else f"snippet found {n} times in {m.file}: {m.original!r}"


def _env(repo: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(repo)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MUJOCO_GL", "egl")
    return env


def _pytest(repo: Path, tests: list[str], python: str, timeout: float) -> tuple[int | None, str, float]:
    cmd = [python, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=repo, env=_env(repo), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as err:
        out = (err.stdout or b"").decode() if isinstance(err.stdout, bytes) else (err.stdout or "")
        return None, out, time.perf_counter() - t0
    return proc.returncode, proc.stdout + proc.stderr, time.perf_counter() - t0


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][:110] if lines else ""


def _failed(text: str) -> str:
    """The first failing or erroring test node id in pytest's short summary (without -x, all)."""
    for ln in text.splitlines():
        if ln.startswith(("FAILED ", "ERROR ")):
            return ln.split(" ", 1)[1].split(" - ", 1)[0]
    return _last_line(text)


def run_baseline(tests: list[str], python: str, timeout: float) -> tuple[bool, str]:
    with tempfile.TemporaryDirectory(prefix="mutant_base_") as tmp:
        repo = _copy_repo(Path(tmp))
        probe = subprocess.run([python, "-c", "import moser; print(moser.__file__)"], cwd=repo, env=_env(repo),
                               capture_output=True, text=True)
        where = probe.stdout.strip()
        print(f"[baseline] moser imported from {where or probe.stderr.strip()}", flush=True)
        if probe.returncode != 0 or not Path(where).resolve().is_relative_to(repo.resolve()):
            return False, f"the copy's moser is not the one imported ({where!r}); mutants would test the original"
        rc, out, wall = _pytest(repo, tests, python, timeout)
        ok = rc == 0
        print(f"[baseline] {'PASS' if ok else 'FAIL'} in {wall:.1f} s: {_last_line(out)}", flush=True)
        if not ok:
            print(out[-4000:], flush=True)
        return ok, f"{'PASS' if ok else 'FAIL'} ({wall:.1f} s) {_last_line(out)}"


def run_mutant(m: M, python: str, timeout: float) -> tuple[str, float, str]:
    """(status, seconds, detail) with status CAUGHT, MISSED, TIMEOUT, BAD-SNIPPET or NO-TESTS."""
    bad = _check_snippet(m)
    if bad:
        return "BAD-SNIPPET", 0.0, bad
    with tempfile.TemporaryDirectory(prefix=f"mutant_{m.id}_") as tmp:
        repo = _copy_repo(Path(tmp))
        path = repo / m.file
        text = path.read_text()
        if text.count(m.original) != 1:
            return "BAD-SNIPPET", 0.0, f"snippet changed while copying {m.file}"
        path.write_text(text.replace(m.original, m.replacement))
        rc, out, wall = _pytest(repo, m.tests.split(), python, timeout)
    if rc is None:
        return "TIMEOUT", wall, f"no result within {timeout:.0f} s"
    if rc == 0:
        return "MISSED", wall, _last_line(out)
    if rc == 5:
        return "NO-TESTS", wall, _last_line(out)
    return "CAUGHT", wall, _failed(out) if rc == 1 else f"pytest exit {rc}: {_last_line(out)}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    p.add_argument("--list", action="store_true", help="list the mutants and exit")
    p.add_argument("--jobs", type=int, default=1, help="mutants run in parallel (default 1)")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per pytest run (default 900: the baseline runs every listed test file at once)")
    p.add_argument("--python", default=sys.executable, help="interpreter to run pytest with")
    p.add_argument("--no-baseline", action="store_true", help="skip the unmutated baseline run")
    p.add_argument("--out", default=str(ROOT / "results" / "mutants.txt"), help="where the table is written")
    a = p.parse_args(argv)

    ids = [m.id for m in MUTANTS]
    dupes = {i for i in ids if ids.count(i) > 1}
    if dupes:
        print(f"error: duplicate mutant ids {sorted(dupes)}", file=sys.stderr)
        return 2
    if a.list:
        for m in MUTANTS:
            print(f"{m.id:32s} {m.file:24s} {m.what}  [{m.tests}]")
        return 0
    chosen = MUTANTS
    if a.only:
        unknown = sorted(set(a.only) - set(ids))
        if unknown:
            print(f"error: unknown mutant ids {unknown}; see --list", file=sys.stderr)
            return 2
        chosen = [m for m in MUTANTS if m.id in set(a.only)]

    bad = [(m.id, r) for m in chosen if (r := _check_snippet(m))]
    for mid, reason in bad:
        print(f"ERROR: mutant {mid}: {reason}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    base_ok, base_detail = True, "skipped"
    if not a.no_baseline:
        tests = sorted({t for m in chosen for t in m.tests.split()})
        base_ok, base_detail = run_baseline(tests, a.python, a.timeout)
        if not base_ok:
            print("baseline failed: mutants not run", file=sys.stderr)
            _write_table(a.out, base_detail, [], time.perf_counter() - t0)
            return 1

    results: dict[str, tuple[str, float, str]] = {}

    def one(m: M):
        res = run_mutant(m, a.python, a.timeout)
        print(f"{m.id:32s} {res[0]:11s} {res[1]:6.1f} s  {res[2]}", flush=True)
        return m.id, res

    with ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for mid, res in pool.map(one, chosen):
            results[mid] = res
    rows = [(m, *results[m.id]) for m in chosen]
    table = _write_table(a.out, base_detail, rows, time.perf_counter() - t0)
    print("\n" + table)
    failed = [m.id for m, status, *_ in rows if status != "CAUGHT"]
    if failed:
        print(f"NOT CAUGHT: {' '.join(failed)}", file=sys.stderr)
    return 0 if base_ok and not failed else 1


def _write_table(out: str, base_detail: str, rows, wall: float) -> str:
    caught = sum(status == "CAUGHT" for _, status, *_ in rows)
    lines = [f"# scripts/mutants.py, {time.strftime('%Y-%m-%d %H:%M:%S')}, {wall:.0f} s",
             f"baseline: {base_detail}", f"caught {caught}/{len(rows)}", "",
             f"{'id':32s} {'status':11s} {'secs':>6s}  {'file':24s} {'what':46s} caught by / detail"]
    for m, status, secs, detail in rows:
        lines.append(f"{m.id:32s} {status:11s} {secs:6.1f}  {m.file:24s} {m.what:46s} {detail}")
    table = "\n".join(lines) + "\n"
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(table)
    return table


if __name__ == "__main__":
    sys.exit(main())

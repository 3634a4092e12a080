"""Recurrent state-space model with categorical latents (DreamerV2; the VWM's dynamics, §4.1).

A state is a dict of tensors: `deter` (B, D), `logits` and `stoch` (B, S, K), the latter a
straight-through one-hot sample. Tensors over time are time-major: (T, B, ...).
MOSER and the model-based baselines (MB-free, MB-multiview) share this module.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from harness.nets import MLP
from harness.precision import upcast

State = dict[str, torch.Tensor]


def sample_onehot(logits: torch.Tensor, generator: torch.Generator | None = None,
                  uniform: torch.Tensor | None = None) -> torch.Tensor:
    """Straight-through one-hot sample of independent categoricals over the last axis.

    The class is drawn by inverse CDF, exactly the categorical: the first class whose cumulative
    probability exceeds u * total with u ~ U[0, 1), one uniform per variable. It is several times
    faster than torch.multinomial on CPU (which draws K exponentials per variable). `uniform`
    (..., 1) gives the u to use (drawn by the caller, in the same order) instead of fresh ones.
    """
    probs = upcast(logits).softmax(-1)
    if uniform is None:
        uniform = torch.rand(*probs.shape[:-1], 1, generator=generator, device=probs.device, dtype=probs.dtype)
    cdf = probs.cumsum(-1)
    k = probs.shape[-1]
    idx = (cdf <= uniform * cdf[..., -1:]).sum(-1).clamp(max=k - 1)
    # F.one_hot's values, without its range checks (two reductions and two host syncs a call)
    onehot = (idx.unsqueeze(-1) == torch.arange(k, device=idx.device)).to(probs.dtype)
    return onehot + probs - probs.detach()


def categorical_entropy(logits: torch.Tensor) -> torch.Tensor:
    """Exact entropy (nats) of independent categoricals (..., S, K), summed over the S variables."""
    logp = logits.log_softmax(-1)
    return -(logp.exp() * logp).sum(-1).sum(-1)


def categorical_kl(lhs_logits: torch.Tensor, rhs_logits: torch.Tensor) -> torch.Tensor:
    """KL(lhs || rhs) of independent categoricals (..., S, K), summed over the S variables."""
    lp, rp = lhs_logits.log_softmax(-1), rhs_logits.log_softmax(-1)
    return (lp.exp() * (lp - rp)).sum(-1).sum(-1)


def balanced_kl(post_logits: torch.Tensor, prior_logits: torch.Tensor, balance: float, free: float) -> torch.Tensor:
    """DreamerV2 KL balancing: `balance` of the gradient trains the prior, the rest the posterior.

    Free nats are applied after averaging over batch and time, as in DreamerV2's free_avg.
    """
    to_prior = categorical_kl(post_logits.detach(), prior_logits).mean()
    to_post = categorical_kl(post_logits, prior_logits.detach()).mean()
    if free > 0:
        to_prior, to_post = to_prior.clamp(min=free), to_post.clamp(min=free)
    return balance * to_prior + (1 - balance) * to_post


class RSSM(nn.Module):
    """GRU dynamics with a categorical prior and posterior (release models.py sizes)."""

    def __init__(self, action_dim: int, embed: int, deter: int = 200, hidden: int = 200, stoch: int = 30, classes: int = 32):
        super().__init__()
        self.action_dim, self.deter, self.stoch, self.classes = action_dim, deter, stoch, classes
        # In-place ELUs: the same values, and a backward that reads the output (exp(x) = y + 1 for
        # x < 0) instead of recomputing exp(x) (harness/nets.py mlp and MLP)
        self.img_in = MLP(nn.Linear(stoch * classes + action_dim, hidden), nn.ELU(inplace=True))
        self.cell = nn.GRUCell(hidden, deter)
        self.prior_net = MLP(nn.Linear(deter, hidden), nn.ELU(inplace=True), nn.Linear(hidden, stoch * classes))
        self.post_net = MLP(nn.Linear(deter + embed, hidden), nn.ELU(inplace=True), nn.Linear(hidden, stoch * classes))

    @property
    def feat_size(self) -> int:
        """Size of feat(state) = [flattened stoch, deter]."""
        return self.stoch * self.classes + self.deter

    def initial(self, batch: int, device: torch.device | str = "cpu") -> State:
        """All-zero state, as at the start of every episode."""
        return {
            "deter": torch.zeros(batch, self.deter, device=device),
            "logits": torch.zeros(batch, self.stoch, self.classes, device=device),
            "stoch": torch.zeros(batch, self.stoch, self.classes, device=device),
        }

    @staticmethod
    def feat(state: State) -> torch.Tensor:
        """Model features (..., S*K + D) used by every head and policy."""
        stoch = state["stoch"]
        return torch.cat([stoch.reshape(*stoch.shape[:-2], -1), state["deter"]], -1)

    def gru(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """self.cell(x, h) written out (PyTorch's GRUCell, gate order r, z, n, same parameters).

        The two matrix products may run in bf16 under autocast; the gates and the new state are
        computed in fp32, so the recurrent state never rounds to bf16 across time steps.
        """
        cell, d = self.cell, self.deter
        # split, not slices: its backward is one concatenation, where each slice's backward
        # zero-fills a full-size gradient and the four are then added
        gi_rz, gi_n = upcast(F.linear(x, cell.weight_ih, cell.bias_ih)).split([2 * d, d], -1)
        gh_rz, gh_n = upcast(F.linear(h, cell.weight_hh, cell.bias_hh)).split([2 * d, d], -1)
        r, z = torch.sigmoid(gi_rz + gh_rz).chunk(2, -1)
        n = torch.tanh(gi_n + r * gh_n)
        return n + z * (h - n)  # (1 - z) * n + z * h

    def img_step(self, state: State, action: torch.Tensor, generator: torch.Generator | None = None) -> State:
        """Prior transition p(s_t | s_{t-1}, a_{t-1})."""
        x = self.img_in(torch.cat([state["stoch"].flatten(1), action], -1))
        deter = self.gru(x, state["deter"])
        logits = upcast(self.prior_net(deter)).reshape(-1, self.stoch, self.classes)
        return {"deter": deter, "logits": logits, "stoch": sample_onehot(logits, generator)}

    def obs_step(self, state: State, action: torch.Tensor, embed: torch.Tensor, is_first: torch.Tensor | None = None,
                 generator: torch.Generator | None = None) -> tuple[State, State]:
        """Posterior q(s_t | s_{t-1}, a_{t-1}, o_t) and the prior it corrects; resets where is_first."""
        if is_first is not None:
            keep = (1.0 - is_first.float()).unsqueeze(-1)
            state = {"deter": state["deter"] * keep, "logits": state["logits"] * keep.unsqueeze(-1),
                     "stoch": state["stoch"] * keep.unsqueeze(-1)}
            action = action * keep
        prior = self.img_step(state, action, generator)
        logits = upcast(self.post_net(torch.cat([prior["deter"], embed], -1))).reshape(-1, self.stoch, self.classes)
        post = {"deter": prior["deter"], "logits": logits, "stoch": sample_onehot(logits, generator)}
        return post, prior

    def observe(self, embed: torch.Tensor, actions: torch.Tensor, is_first: torch.Tensor, state: State | None = None,
                generator: torch.Generator | None = None) -> tuple[State, State]:
        """Filter a sequence: embed (T,B,E), actions (T,B,A) arriving with each obs, is_first (T,B).

        The posteriors and priors of obs_step at every step, with the same samples. Only what
        feeds the recurrence runs step by step; the rest runs once over the whole sequence: the
        action part of img_in's and the embedding part of post_net's first layer (their inputs
        are known up front), and the prior head and its sample (nothing downstream in the filter
        reads them). The uniforms are drawn up front in obs_step's order (per step: the prior's,
        then the posterior's), which on CPU gives the very same draws.
        """
        T, B = embed.shape[:2]
        sk, d = self.stoch * self.classes, self.deter
        if state is None:
            state = self.initial(B, embed.device)
        keep = 1.0 - is_first.float()[..., None]  # (T, B, 1): 0 where an episode starts, as in obs_step
        resets = is_first.bool().any(-1).tolist()  # steps where some sequence starts an episode
        img_first, post_first = self.img_in[0], self.post_net[0]
        # cat([stoch, action]) @ W.T + b == stoch @ W[:, :sk].T + (action @ W[:, sk:].T + b)
        action_part = F.linear(actions * keep, img_first.weight[:, sk:], img_first.bias)
        embed_part = F.linear(embed, post_first.weight[:, d:], post_first.bias)
        w_stoch, w_deter = img_first.weight[:, :sk], post_first.weight[:, :d]
        uniform = torch.rand(T, 2, B, self.stoch, 1, generator=generator, device=embed.device,
                             dtype=self.post_net[-1].weight.dtype)
        deter, stoch = state["deter"], state["stoch"].flatten(1)
        deters, logits, stochs = [], [], []
        for t in range(T):
            if resets[t]:  # elsewhere keep[t] is all ones: the products would be the state itself
                deter, stoch = deter * keep[t], stoch * keep[t]
            x = self.img_in[1](F.linear(stoch, w_stoch) + action_part[t])
            deter = self.gru(x, deter)
            hidden = self.post_net[1](F.linear(deter, w_deter) + embed_part[t])
            step_logits = upcast(self.post_net[2](hidden)).reshape(B, self.stoch, self.classes)
            step_stoch = sample_onehot(step_logits, uniform=uniform[t, 1])
            stoch = step_stoch.flatten(1)
            deters.append(deter)
            logits.append(step_logits)
            stochs.append(step_stoch)
        deter = torch.stack(deters)
        prior_logits = upcast(self.prior_net(deter)).reshape(T, B, self.stoch, self.classes)
        prior = {"deter": deter, "logits": prior_logits, "stoch": sample_onehot(prior_logits, uniform=uniform[:, 0])}
        post = {"deter": deter, "logits": torch.stack(logits), "stoch": torch.stack(stochs)}
        return post, prior

    def imagine(self, policy, start: State, horizon: int, generator: torch.Generator | None = None) -> tuple[State, torch.Tensor]:
        """Roll the prior forward `horizon` steps with actions from policy(feat).

        Returns the states s_0..s_H stacked (H+1, N, ...) and the actions a_0..a_{H-1}.
        """
        state, states, actions = start, [start], []
        for _ in range(horizon):
            action = policy(self.feat(state).detach())
            state = self.img_step(state, action, generator)
            states.append(state)
            actions.append(action)
        return _stack(states), torch.stack(actions)


def _stack(states: list[State]) -> State:
    return {k: torch.stack([s[k] for s in states]) for k in states[0]}


def flatten_time(state: State) -> State:
    """(T, B, ...) -> (T*B, ...) for every tensor of a state."""
    return {k: v.reshape(-1, *v.shape[2:]) for k, v in state.items()}

"""DDPG for K stacked agents: networks, a per-agent Adam, and the update step.

The update (:meth:`StackedDDPG.update`) is the textbook DDPG of Lillicrap et al. 2016 as in the
paper's Table II: critic regression on ``y = r + γ (1 − done) Q'(s', μ'(s'))``, then the actor
ascends ``Q(s, μ(s))`` through the freshly updated critic, then Polyak-averaged targets.
Every loss is a *sum over agents of per-agent means*, so agent k's gradient depends on agent k's
data only; the optimiser is elementwise with a per-agent step count and an update mask, so an
agent that does not learn this step (buffer still filling, or waiting at a checkpoint barrier)
is left exactly unchanged. Nothing here knows about environments or ROS.
"""
from __future__ import annotations

import torch

from hev_ems_agent import compat_torch, fast_update
from hev_ems_agent.config import DDPGConfig
from hev_ems_agent.networks import StackedMLP, actor_spec, critic_spec
from hev_ems_agent.replay import Batch, feature_major_rows

ADAM_BETAS = (0.9, 0.999)
"""Adam (β1, β2), the PyTorch/Kingma & Ba defaults."""


class StackedAdam:
    """Adam over stacked (K, …) parameters with per-agent step counts and update masks."""

    def __init__(self, params: list[torch.Tensor], lr: float, eps: float) -> None:
        """Args: params: stacked tensors, dim 0 = agent; lr: learning rate; eps: Adam ε.

        Entry points flush subnormal floats to zero (``hev_ems_agent.runtime.configure_runtime``):
        second moments of tiny gradients are otherwise 20–50× slower on x86.
        """
        self.params, self.lr, self.eps = params, lr, eps
        self.m = [torch.zeros_like(p) for p in params]
        self.v = [torch.zeros_like(p) for p in params]
        k = params[0].shape[0]
        self.t = torch.zeros(k, device=params[0].device)
        self.trainable = [torch.ones(k, dtype=torch.bool, device=params[0].device) for _ in params]

    def _fused(self, params, grads, ms, vs, t: float) -> None:
        """Fused Adam (:func:`compat_torch.fused_adam_`) on agents that share step count ``t``."""
        compat_torch.fused_adam_(params, grads, ms, vs, t, lr=self.lr, beta1=ADAM_BETAS[0],
                                 beta2=ADAM_BETAS[1], eps=self.eps)

    @torch.no_grad()
    def step(self, grads: list[torch.Tensor], learners: torch.Tensor) -> None:
        """One Adam step for the agents where ``learners`` (K,) is True (and the layer trains).

        Agents are grouped by step count; each group runs torch's fused Adam kernel, which is
        elementwise, so an agent's update does not depend on the other agents. The common case
        (every agent learning, same step count, nothing frozen) is a single fused call.
        """
        self.t += learners.to(self.t.dtype)
        if (bool(learners.all()) and bool((self.t == self.t[0]).all())
                and bool(torch.stack(self.trainable).all())):
            self._fused(self.params, grads, self.m, self.v, float(self.t[0]))
            return
        for p, g, m, v, tr in zip(self.params, grads, self.m, self.v, self.trainable):
            mask = learners & tr
            for t in self.t[mask].unique().tolist():
                idx = torch.nonzero(mask & (self.t == t)).view(-1)
                sub = [p[idx], g[idx].contiguous(), m[idx], v[idx]]
                self._fused([sub[0]], [sub[1]], [sub[2]], [sub[3]], t)
                p[idx], m[idx], v[idx] = sub[0], sub[2], sub[3]

    def agent_state(self, k: int) -> dict[str, torch.Tensor]:
        """Agent k's moments and step count."""
        sd = {"t": self.t[k].detach().cpu().clone()}
        for i, (m, v) in enumerate(zip(self.m, self.v)):
            sd[f"m{i}"], sd[f"v{i}"] = m[k].detach().cpu().clone(), v[k].detach().cpu().clone()
        return sd

    @torch.no_grad()
    def load_agent_state(self, k: int, sd: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`agent_state` output into slot k."""
        self.t[k] = sd["t"].to(self.t.device)
        for i, (m, v) in enumerate(zip(self.m, self.v)):
            m[k].copy_(sd[f"m{i}"])
            v[k].copy_(sd[f"v{i}"])


def polyak_update(targets: list[torch.Tensor], sources: list[torch.Tensor],
                  tau: torch.Tensor) -> None:
    """target ← target + τ (source − target), τ of shape (K,) (0 leaves an agent unchanged)."""
    with torch.no_grad():
        if bool((tau == tau[0]).all()):        # every agent learnt: one fused multi-tensor lerp
            compat_torch.foreach_lerp_(targets, [s.detach() for s in sources], float(tau[0]))
            return
        for t, s in zip(targets, sources):
            t.lerp_(s, tau.view((-1,) + (1,) * (t.dim() - 1)))


class StackedDDPG:
    """Actor, critic, their targets and optimisers for K agents (see module docstring)."""

    def __init__(self, cfg: DDPGConfig, gens: list[torch.Generator], ln_mask: list[bool],
                 device: str | torch.device = "cpu") -> None:
        """Args: cfg: hyper-parameters; gens: one init Generator per agent; ln_mask: per-agent
        actor layer norm; device: torch device."""
        self.cfg, self.k = cfg, len(gens)
        self.actor = StackedMLP(actor_spec(cfg.hidden_sizes), self.k, gens).to(device)
        self.critic = StackedMLP(critic_spec(cfg.hidden_sizes), self.k, gens).to(device)
        self.actor_t = [p.detach().clone() for p in self.actor.flat_params()]
        self.critic_t = [p.detach().clone() for p in self.critic.flat_params()]
        self.ln_mask = torch.tensor(ln_mask, dtype=torch.bool, device=device).view(-1, 1, 1)
        self.actor_opt = StackedAdam(self.actor.flat_params(), cfg.lr_actor, cfg.adam_eps)
        self.critic_opt = StackedAdam(self.critic.flat_params(), cfg.lr_critic, cfg.adam_eps)
        self.device = torch.device(device)
        self.bc_ref: list[torch.Tensor] | None = None
        """Frozen actor μ₀ the behaviour-cloning term pulls towards (:meth:`set_bc_reference`)."""
        self.bc_rho: torch.Tensor | None = None
        """Per-agent ρ = w/(1 + w) of ``cfg.bc_weight`` (0 for agents without a reference)."""

    @torch.no_grad()
    def set_bc_reference(self, agents: list[int]) -> None:
        """Hold ``agents`` near their actor as it is now (the checkpoint they start from) with
        ``cfg.bc_weight`` (no-op when it is 0); every other agent keeps the plain DDPG loss."""
        if self.cfg.bc_weight <= 0 or not agents:
            self.bc_ref = self.bc_rho = None
            return
        self.bc_ref = [p.detach().clone() for p in self.actor.flat_params()]
        self.bc_rho = torch.zeros(self.k, device=self.device)
        self.bc_rho[list(agents)] = self.cfg.bc_weight / (1.0 + self.cfg.bc_weight)

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Greedy action fractions (K, B, 1) in [0, 1] for states (K, B, 3)."""
        with torch.no_grad():
            return torch.sigmoid(self.actor(obs, self.ln_mask))

    def update(self, b: Batch, learners: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One DDPG update of every agent where ``learners`` (K,) bool is True.

        (1) TD target ``y = r + γ (1 − done) Q'(s', μ'(s'))`` from the target networks, (2) critic
        step on the per-agent mean squared TD error, (3) actor step on ``−mean Q(s, μ(s))``
        through the freshly updated critic (with the behaviour-cloning term of
        ``cfg.bc_weight`` for agents holding a reference; skipped while an agent's critic has
        made at most ``cfg.critic_warmup_updates`` steps), (4) Polyak targets. Gradients by the hand-written
        feature-major passes of :mod:`hev_ems_agent.fast_update` (equal to autograd's up to
        float32 rounding, tests/test_agent_fast_update.py).

        Returns:
            (critic_loss, actor_loss), each (K,) (computed for all agents, applied to learners).
        """
        cfg = self.cfg
        critic_p, actor_p = self.critic.flat_params(), self.actor.flat_params()
        rows = b.rows_fm if b.rows_fm is not None else feature_major_rows(b)
        ln = fast_update.LayerNormRows.from_mask(self.ln_mask)
        with torch.no_grad():
            grads, critic_loss = fast_update.critic_step_grads(
                critic_p, self.critic_t, self.actor_t, rows, cfg.gamma, cfg.reward_scale, ln)
            self.critic_opt.step(grads, learners)
            bc = None if self.bc_ref is None else (self.bc_ref, self.bc_rho)
            grads, actor_loss = fast_update.actor_step_grads(actor_p, critic_p, rows, ln, bc)
            actors = learners
            if cfg.critic_warmup_updates > 0:          # critic_opt.t: saved with the resume state
                actors = learners & (self.critic_opt.t > cfg.critic_warmup_updates)
            self.actor_opt.step(grads, actors)
            tau = cfg.tau * learners.to(torch.float32)
            polyak_update(self.actor_t, actor_p, tau)
            polyak_update(self.critic_t, critic_p, tau)
        return critic_loss, actor_loss

    # -- per-agent state (checkpoints, transfer) -------------------------------------------
    def agent_weights(self, k: int) -> dict[str, torch.Tensor]:
        """nn.Linear-convention weights of agent k: actor, critic and both targets."""
        sd = {**self.actor.agent_state(k, "actor"), **self.critic.agent_state(k, "critic")}
        for prefix, net, params in (("target_actor", self.actor, self.actor_t),
                                    ("target_critic", self.critic, self.critic_t)):
            for name, w, bias in zip(net.spec.layer_names, params[0::2], params[1::2]):
                sd[f"{prefix}.{name}.weight"] = w[k].t().contiguous().cpu().clone()
                sd[f"{prefix}.{name}.bias"] = bias[k, 0].cpu().clone()
        return sd

    @torch.no_grad()
    def load_agent_weights(self, k: int, sd: dict[str, torch.Tensor],
                           layers: list[str] | None = None, with_targets: bool = True) -> None:
        """Load agent k's weights (optionally only ``layers``); targets from ``target_*`` keys or,
        when ``with_targets`` is False, copied from the freshly loaded online networks."""
        self.actor.load_agent_state(k, "actor", sd, layers)
        self.critic.load_agent_state(k, "critic", sd, layers)
        for prefix, net, params in (("target_actor", self.actor, self.actor_t),
                                    ("target_critic", self.critic, self.critic_t)):
            src = net.flat_params()
            for i, name in enumerate(net.spec.layer_names):
                w, bias = params[2 * i], params[2 * i + 1]
                if with_targets:
                    w[k].copy_(sd[f"{prefix}.{name}.weight"].t())
                    bias[k, 0].copy_(sd[f"{prefix}.{name}.bias"])
                else:
                    w[k].copy_(src[2 * i][k])
                    bias[k].copy_(src[2 * i + 1][k])

    def freeze_layers(self, k: int, layers: list[str]) -> None:
        """Stop gradient steps on ``layers`` (actor and critic) of agent k."""
        for net, opt in ((self.actor, self.actor_opt), (self.critic, self.critic_opt)):
            for i, name in enumerate(net.spec.layer_names):
                if name in layers:
                    opt.trainable[2 * i][k] = False
                    opt.trainable[2 * i + 1][k] = False

"""torch's private multi-tensor kernels behind a public-API fallback (one place for them).

The trainer's hot path uses two private torch kernels: ``torch._fused_adam_`` (the kernel behind
``torch.optim.Adam(fused=True)``) and ``torch._foreach_lerp_`` (one multi-tensor lerp for the
Polyak targets). Private names may change or vanish in any torch release, so each is probed once,
at first use (no import-time work): the kernel must exist and reproduce the public reference math
on a small probe; otherwise the public per-tensor path (``Tensor`` arithmetic / ``Tensor.lerp_``)
is used for the rest of the process. A version bump then costs speed, never correctness.
:func:`kernels` says which path is in use (benchmarks print it).
"""
from __future__ import annotations

from functools import cache

import torch

__all__ = ["fused_adam_", "foreach_lerp_", "has_fused_adam", "has_foreach_lerp", "kernels",
           "adam_reference_", "lerp_reference_"]


def adam_reference_(params: list[torch.Tensor], grads: list[torch.Tensor],
                    ms: list[torch.Tensor], vs: list[torch.Tensor], step: float, *, lr: float,
                    beta1: float, beta2: float, eps: float) -> None:
    """Adam (Kingma & Ba, torch.optim's form) in place, one tensor at a time, public ops only.

    ``step`` is the step count *after* this step (≥ 1), shared by every tensor; moments ``ms``,
    ``vs`` and ``params`` are updated in place.
    """
    bias1, bias2_sqrt = 1.0 - beta1 ** step, (1.0 - beta2 ** step) ** 0.5
    for p, g, m, v in zip(params, grads, ms, vs):
        m.mul_(beta1).add_(g, alpha=1.0 - beta1)
        v.mul_(beta2).addcmul_(g, g, value=1.0 - beta2)
        denom = (v.sqrt() / bias2_sqrt).add_(eps)
        p.addcdiv_(m, denom, value=-lr / bias1)


def _fused_call(params, grads, ms, vs, step: float, *, lr, beta1, beta2, eps) -> None:
    steps = [torch.tensor(step, device=params[0].device)] * len(params)  # read-only in the kernel
    torch._fused_adam_(params, grads, ms, vs, [], steps, lr=lr, beta1=beta1, beta2=beta2,
                       weight_decay=0.0, eps=eps, amsgrad=False, maximize=False)


def lerp_reference_(targets: list[torch.Tensor], sources: list[torch.Tensor], weight: float) -> None:
    """target ← target + weight·(source − target) per tensor (public ``Tensor.lerp_``)."""
    for t, s in zip(targets, sources):
        t.lerp_(s, weight)


def _probe_tensors(seed: int = 0) -> list[torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    return [torch.randn(2, 3, generator=gen) for _ in range(4)]


@cache
def has_fused_adam() -> bool:
    """True when ``torch._fused_adam_`` exists and matches :func:`adam_reference_` on a probe."""
    if not callable(getattr(torch, "_fused_adam_", None)):
        return False
    kw = {"lr": 1e-2, "beta1": 0.9, "beta2": 0.999, "eps": 1e-8}
    try:
        p, g, m, v = _probe_tensors()
        v.abs_()
        ref = [x.clone() for x in (p, m, v)]
        _fused_call([p], [g], [m], [v], 3.0, **kw)
        adam_reference_([ref[0]], [g], [ref[1]], [ref[2]], 3.0, **kw)
    except (RuntimeError, TypeError, ValueError, AttributeError):
        return False
    return all(torch.allclose(a, b, rtol=1e-5, atol=1e-6) for a, b in zip((p, m, v), ref))


@cache
def has_foreach_lerp() -> bool:
    """True when ``torch._foreach_lerp_`` exists and matches :func:`lerp_reference_` on a probe."""
    if not callable(getattr(torch, "_foreach_lerp_", None)):
        return False
    try:
        t, s, _, _ = _probe_tensors(1)
        ref = t.clone()
        torch._foreach_lerp_([t], [s], 0.25)
        lerp_reference_([ref], [s], 0.25)
    except (RuntimeError, TypeError, ValueError, AttributeError):
        return False
    return torch.allclose(t, ref, rtol=1e-6, atol=1e-7)


def fused_adam_(params: list[torch.Tensor], grads: list[torch.Tensor], ms: list[torch.Tensor],
                vs: list[torch.Tensor], step: float, *, lr: float, beta1: float, beta2: float,
                eps: float) -> None:
    """One Adam step in place on tensors sharing step count ``step`` (fused kernel if usable)."""
    if has_fused_adam():
        _fused_call(params, grads, ms, vs, step, lr=lr, beta1=beta1, beta2=beta2, eps=eps)
    else:
        adam_reference_(params, grads, ms, vs, step, lr=lr, beta1=beta1, beta2=beta2, eps=eps)


def foreach_lerp_(targets: list[torch.Tensor], sources: list[torch.Tensor], weight: float) -> None:
    """``target.lerp_(source, weight)`` for every pair (one multi-tensor kernel if usable)."""
    if has_foreach_lerp():
        torch._foreach_lerp_(targets, sources, weight)
    else:
        lerp_reference_(targets, sources, weight)


def kernels() -> dict[str, str]:
    """Which path each wrapper takes in this process: ``"private"`` or ``"public"``."""
    return {"adam": "private" if has_fused_adam() else "public",
            "lerp": "private" if has_foreach_lerp() else "public"}

"""The aten-internal kernels of the hand-written update (:mod:`hev_ems_agent.fast_update`),
each behind a public-API fallback.

Each kernel is a single pass where the public form is two or more: bias add + ReLU, the ReLU
backward in place, layer norm forward/backward with saved statistics. Results are equal up to
float32 rounding order (``tests/test_agent_fast_update.py`` checks the fallbacks against the
kernels). ``USE_PRIVATE`` False forces the public forms. Adam and the Polyak lerp, the other two
private kernels of the update, sit in :mod:`hev_ems_agent.compat_torch` (probed at first use).
"""
from __future__ import annotations

from functools import cache

import torch

USE_PRIVATE = [True]
"""Use the private kernels when present (a list so tests can switch it off and on)."""


def _have(op_path: str) -> bool:
    """True when ``torch.ops.aten.<op_path>`` (``name`` or ``name.overload``) resolves."""
    try:
        obj = torch.ops.aten
        for part in op_path.split("."):
            obj = getattr(obj, part)
        return True
    except (AttributeError, RuntimeError):
        return False


@cache
def _has(name: str) -> bool:
    """Whether aten op ``name`` resolves (probed at first use, not at import)."""
    return _have(name)


def _use(name: str) -> bool:
    return USE_PRIVATE[0] and _has(name)


def add_relu_(z: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """In place ``z ← relu(z + bias)`` (bias broadcast), one pass with aten's fused kernel."""
    if _use("_add_relu_"):
        return torch.ops.aten._add_relu_(z, bias)
    return z.add_(bias).relu_()


def relu_backward_(grad: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """In place ``grad ← grad · [out > 0]`` (ReLU backward from its output), one pass."""
    if _use("threshold_backward.grad_input"):
        return torch.ops.aten.threshold_backward.grad_input(grad, out, 0, grad_input=grad)
    return grad.masked_fill_(out <= 0, 0.0)


def layer_norm_forward(x: torch.Tensor, eps: float) -> tuple:
    """Parameter-free layer norm over the last dim: (y, mean, rstd), torch's fused kernel."""
    n = x.shape[-1]
    return torch.native_layer_norm(x, [n], None, None, eps)


def layer_norm_backward(grad: torch.Tensor, x: torch.Tensor, mean: torch.Tensor,
                        rstd: torch.Tensor) -> torch.Tensor:
    """Input gradient of :func:`layer_norm_forward` (biased variance, as nn.LayerNorm)."""
    if _use("native_layer_norm_backward"):
        gi, _, _ = torch.ops.aten.native_layer_norm_backward(
            grad, x, [x.shape[-1]], mean, rstd, None, None, [True, False, False])
        return gi
    xhat = (x - mean) * rstd
    return rstd * (grad - grad.mean(-1, keepdim=True) - xhat * (grad * xhat).mean(-1, keepdim=True))

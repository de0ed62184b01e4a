"""Transfer: initialise an agent slot from a source checkpoint (the paper's all-but-output).

``all-but-output`` copies every hidden layer of actor and critic (``fc1 … fcH``) and keeps the
slot's fresh random output layers (``out``), as in Xu et al.; ``full`` copies everything. In both
modes the target networks are *copied from the freshly initialised online networks* (the source's
targets are not used), and ``freeze=True`` stops gradient steps on the transferred hidden layers
(``full`` + freeze still trains the output layers). The observation normalisation and the actor
layer-norm flag come with the weights and are reused unchanged in the target domain.
"""
from __future__ import annotations

from typing import Any

from hev_ems_agent.checkpoint import CheckpointError, load_checkpoint
from hev_ems_agent.learner import OUTPUT_LAYER, StackedLearner, transfer_layers
from hev_ems_agent.networks import actor_spec, critic_spec, expected_shapes

__all__ = ["OUTPUT_LAYER", "apply_transfer", "check_compatible", "transfer_layers"]


def check_compatible(meta: dict[str, Any], hidden: tuple, where: str) -> None:
    """Raise :class:`CheckpointError` naming the first layer whose shape differs from ``hidden``."""
    src_hidden = tuple(meta["architecture"]["hidden_sizes"])
    for prefix, spec_fn in (("actor", actor_spec), ("critic", critic_spec)):
        mine = expected_shapes(spec_fn(hidden), prefix)
        theirs = expected_shapes(spec_fn(src_hidden), prefix)
        for name in list(mine) + [n for n in theirs if n not in mine]:
            if mine.get(name) != theirs.get(name):
                raise CheckpointError(
                    f"{where}: layer '{name}' is {theirs.get(name)} in the checkpoint but "
                    f"{mine.get(name)} in this agent (hidden sizes {list(src_hidden)} vs "
                    f"{list(hidden)}); transfer needs the same architecture")


def apply_transfer(learner: StackedLearner, k: int, path: str, mode: str,
                   freeze: bool) -> dict[str, Any]:
    """Load checkpoint ``path`` into slot ``k`` of ``learner``; returns the checkpoint metadata.

    Any learner from any learner's checkpoint: the groups it lacks keep their fresh weights,
    except a twin critic, which starts from the source's critic (``TWIN_FALLBACK``).

    Raises:
        CheckpointError: unreadable checkpoint, unknown mode, or an architecture mismatch (the
            message names the layer). Slot k is unchanged when it raises.
    """
    weights, meta = load_checkpoint(path)
    check_compatible(meta, tuple(learner.cfg.hidden_sizes), str(path))
    layers = learner.transfer_layers(mode)
    learner.load_agent_weights(k, weights, layers=layers, with_targets=False)
    if freeze:
        learner.freeze_layers(k, [n for n in layers if n != OUTPUT_LAYER])
    return meta

"""Policies for the rows of a results table: trained networks from their checkpoints."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from deepmotion.simulator.policy import Policy


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(n)``, restoring the previous count."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def network_policy(
    checkpoint: str | Path,
    name: str | None = None,
    notes: dict | None = None,
    *,
    detour: bool = True,
    decision: dict | None = None,
) -> Policy:
    """The checkpoint's network as a policy (``load_policy``), named ``name`` (default: its
    method); ``detour`` and ``decision`` as for ``load_policy`` (``deepmotion_plus`` goes round
    walls; its decision settings changed).

    If the fast inference path (folded batch norm) cannot be built for this model, the network
    runs as trained instead (same outputs, slower); ``notes["inference"]`` records which.
    """
    from deepmotion.models.checkpoint import load_checkpoint, load_policy
    from deepmotion.models.detour import with_detour
    from deepmotion.models.policy import NetworkPolicy

    try:
        policy = load_policy(checkpoint, name=name, detour=detour, decision=decision)
        mode = "fast"
    except (RuntimeError, ValueError) as err:
        model, meta = load_checkpoint(checkpoint, decision=decision)
        policy = with_detour(
            NetworkPolicy(model, name or meta.method, fast=False), meta.method, detour
        )
        mode = f"plain (fast inference failed: {err})"
    if notes is not None:
        notes["inference"] = mode
    return policy

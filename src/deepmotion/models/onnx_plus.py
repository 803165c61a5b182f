"""``deepmotion_plus`` as its ONNX graph computes it: the same arithmetic as
:class:`~deepmotion.models.plus.PlusNet` in fewer passes over the clearance's large tensors.

The clearance's squared distances ``|p|^2 + |r|^2 - 2 p.r`` (2 kinds x 90 points x 450 robot
positions, at each of the 3 steps of the horizon) are, in PyTorch, a sum, a batched matrix
product added in place and the mask of the other kind added after; exported, that is an Add,
a MatMul, an Add and an Add, each over the 81,000 values. Here the mask is added to ``|p|^2``
before it is broadcast (to 180 values), and the product with its sum is one matrix product of
two matrices (``-2 r`` is the same for both kinds), which ONNX Runtime runs as one Gemm adding
the sum: two passes instead of four. The squared distances to the points that are not masked
are the ONNX graph's own (``(|p|^2 + |r|^2) + p.(-2 r)``); the masked ones (1e6 m^2 further)
round otherwise, but never come near the clipped clearance (1.5 m). Tested
(tests/models/test_onnx_runtime.py): the exported graph's outputs are the PyTorch path's
within the tolerances of the ONNX Runtime step.

Only the export uses it (:func:`deepmotion.models.onnx_export.onnx_bytes`): the PyTorch path
runs :meth:`PlusNet.clearance` as it is.
"""

from __future__ import annotations

import copy

import torch

from deepmotion.models.plus import PlusNet


def graph_clearance(
    net: PlusNet,
    person_prob: torch.Tensor,
    person_velocity_mps: torch.Tensor,
    pooled_m: torch.Tensor,
) -> torch.Tensor:
    """:meth:`PlusNet.clearance` (the same arguments and result) in fewer large passes."""
    nb = net.config.n_beams
    points, points_sq, hide = net.clearance_points(person_prob, person_velocity_mps, pooled_m)
    nearest_sq = None
    for step_points, step_points_sq, robot_sq, robot_cross in zip(
        points.unbind(0), points_sq.unbind(0), net.robot_sq_m2, net.robot_cross_m, strict=True
    ):
        rows = (step_points_sq + hide).reshape(-1, 1)  # (2 B nb, 1): masked before the broadcast
        total = rows + robot_sq[0]  # (2 B nb, nb L)
        # one Gemm: the product of the 2-d matrices with the sum added
        sq = torch.addmm(total, step_points.reshape(-1, 2), robot_cross[0])
        step_sq = sq.reshape(2, -1, nb, sq.shape[-1]).amin(dim=2)
        nearest_sq = step_sq if nearest_sq is None else torch.minimum(nearest_sq, step_sq)
    return net.clearance_from_nearest(nearest_sq)


def export_twin(model: torch.nn.Module) -> torch.nn.Module:
    """The module :func:`~deepmotion.models.onnx_export.onnx_bytes` exports for ``model``: for
    ``deepmotion_plus`` a shallow copy (the same layers and buffers) whose clearance is
    :func:`graph_clearance`; any other network itself."""
    if not isinstance(model, PlusNet):
        return model
    twin = copy.copy(model)

    def clearance(person_prob, person_velocity_mps, pooled_m):
        return graph_clearance(twin, person_prob, person_velocity_mps, pooled_m)

    twin.clearance = clearance
    return twin.eval()

"""Tiny configs of every network, so tests run in seconds."""

from __future__ import annotations

from deepmotion.models.deepmotion_net import DeepMotionConfig
from deepmotion.models.emp import EMPConfig
from deepmotion.models.grp import GRPConfig
from deepmotion.models.plus import PlusConfig

TINY = {
    "deepmotion_lstm": DeepMotionConfig(
        n_conv_layers=3, conv_filters=2, projection_rank=16, lstm_size=8, dense_size=8
    ),
    "deepmotion_conv": DeepMotionConfig(
        recurrent=False,
        n_conv_layers=3,
        conv_filters=2,
        projection_rank=16,
        lstm_size=8,
        dense_size=8,
    ),
    "grp": GRPConfig(n_conv_layers=2, conv_filters=2, branch_filters=1, fc_size=8, dense_size=8),
    "emp": EMPConfig(filters=4, fc_sizes=(16, 16, 8)),
    "deepmotion_plus": PlusConfig(
        history=3,
        beam_pool=4,
        trunk_channels=4,
        trunk_dilations=(1, 2),
        head_channels=(4, 4),
        hidden_size=16,
    ),
}

"""Parameter and multiply-add counts match the architecture's closed form."""

from __future__ import annotations

from deepmotion.models.cost import model_cost
from deepmotion.models.deepmotion_net import DeepMotionConfig
from deepmotion.models.registry import build_model


def test_deepmotion_lstm_multiply_adds_closed_form() -> None:
    c = DeepMotionConfig()
    w = 721
    convs = (
        2 * w * c.conv_filters * 3
        + (c.n_conv_layers - 1) * 2 * w * c.conv_filters * (c.conv_filters + 1) * 3
    )
    features = 2 * c.conv_filters * w + 361
    projection = features * c.projection_rank
    lstms = 2 * 4 * c.lstm_size * (c.projection_rank + c.lstm_size)
    heads = 2 * c.lstm_size * c.dense_size + c.dense_size * 360 + c.dense_size * 1
    skips = 361 * 360 + 361 * 1
    cost = model_cost(build_model("deepmotion_lstm", c))
    assert cost["multiply_adds_per_step"] == convs + projection + lstms + heads + skips


def test_bottleneck_is_what_makes_the_lstm_cheap() -> None:
    full = model_cost(build_model("deepmotion_lstm", DeepMotionConfig(projection_rank=0)))
    low = model_cost(build_model("deepmotion_lstm"))
    assert full["multiply_adds_per_step"] > 3 * low["multiply_adds_per_step"]
    assert full["parameters"] > 5 * low["parameters"]

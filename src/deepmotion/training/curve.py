"""The training curve figure: losses per epoch and the test direction accuracy.

Every series has markers, so a run of a single epoch still shows its points; the x axis has
whole epochs (rounds) only.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from deepmotion.io import write_atomic

# The imitation loss has no physical unit: cross-entropy of the direction bins (nats) plus the
# squared speed error (m²/s²), summed (deepmotion.training.loss).
LOSS_LABEL = "loss (cross-entropy + speed MSE)"


def plot_training_curve(
    history: list[dict[str, Any]], path: str | Path, *, title: str = ""
) -> Path:
    """Train / validation / test loss (left axis) and test accuracy within +/-10 deg (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    epochs = [row["epoch"] for row in history]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(epochs, [r["train_loss"] for r in history], "o-", label="train loss")
    if any(r["val_loss"] is not None for r in history):
        ax.plot(
            epochs,
            [np.nan if r["val_loss"] is None else r["val_loss"] for r in history],
            "s--",
            label="validation loss",
        )
    ax.plot(epochs, [r["test_loss"] for r in history], "^:", label="test loss")
    ax.set_xlabel("epoch")
    ax.set_ylabel(LOSS_LABEL)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    if epochs:  # whole epochs only, also for a single one (no 0.945-1.050 ticks)
        ax.set_xlim(min(epochs) - 0.5, max(epochs) + 0.5)
    acc = ax.twinx()
    acc.plot(
        epochs,
        [100 * r["test_direction_acc_10deg"] for r in history],
        "kD-.",
        ms=4,
        label="test acc. (+/-10 deg)",
    )
    acc.set_ylabel("test direction accuracy within +/-10 deg (%)")
    lines = ax.get_legend_handles_labels()
    more = acc.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="center right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return write_atomic(path, buffer.getvalue())


def plot_plus_curve(history: list[dict[str, Any]], path: str | Path, *, title: str = "") -> Path:
    """``deepmotion_plus`` per round: training loss (left) and the validation closed-loop
    figures (right: goal rate, contacts per episode, path deviation in m)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rounds = [row["round"] for row in history]
    fig, (left, right) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    left.plot(
        rounds, [r.get("train_loss", float("nan")) for r in history], "o-", label="train loss"
    )
    from matplotlib.ticker import MaxNLocator

    left.set_xlabel("round")
    left.set_ylabel("training loss (dimensionless)")
    left.xaxis.set_major_locator(MaxNLocator(integer=True))
    left.legend(fontsize=8)
    for key, label, style in (
        ("val_goal_rate", "goal rate (fraction)", "o-"),
        ("val_contacts", "contacts per episode", "s--"),
        ("val_path_deviation_m", "path deviation (m)", "^:"),
    ):
        if any(key in r for r in history):
            right.plot(rounds, [r.get(key, float("nan")) for r in history], style, label=label)
    right.set_xlabel("round")
    right.set_ylabel("validation, closed loop (units in the legend)")
    right.xaxis.set_major_locator(MaxNLocator(integer=True))
    right.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return write_atomic(path, buffer.getvalue())

"""The keys of a results table's rows: the non-learned methods, and how the row of a method
evaluated with other LiDAR settings is named (``deepmotion_lstm@6m``, ``emp@blind``).

Imports nothing, so that the command line can list the keys in its help without loading the
simulator. :func:`deepmotion.evaluation.results.row_rank` orders the rows these keys make.
"""

from __future__ import annotations

# The non-learned methods, each a row of reproduce's table (evaluation.baselines builds them).
BASELINES = ("dwa", "sfm", "straight_line", "straight_line_oracle", "human_replay")
BLIND = "blind"
# The people every row of an ``evaluate`` table runs on: a split's test side, or everyone.
SPLIT_SIDES = ("test", "all")


def range_key(method: str, range_m: float) -> str:
    """The row key of ``method`` evaluated with a LiDAR of ``range_m`` (``deepmotion_lstm@6m``)."""
    return f"{method}@{range_m:g}m"


def blind_key(method: str) -> str:
    """The row key of ``method`` evaluated with a people-blind LiDAR (``emp@blind``)."""
    return f"{method}@{BLIND}"


def labelled_key(key: str, label: str) -> str:
    """The key of one of several rows that would all be ``key`` (two checkpoints of the same
    method), told apart by ``label`` (the file's name or folder: ``deepmotion_lstm@run_b``)."""
    return f"{key}@{label}"


def distinct_labels(parts: list[tuple[str, ...]]) -> list[str]:
    """A label for each of several sources given as path-like parts (folders, then the file's
    stem): the last part at which they all differ (``runs/a/best.pt``, ``runs/b/best.pt``:
    ``a``, ``b``; ``lstm_1.pt``, ``lstm_2.pt``: ``lstm_1``, ``lstm_2``), each character that a
    row key cannot hold replaced by ``_``; their numbers 1, 2, ... if no part tells them apart."""

    def clean(text: str) -> str:
        return "".join(c if c.isascii() and (c.isalnum() or c in "_.-") else "_" for c in text)

    for back in range(1, max((len(p) for p in parts), default=0) + 1):
        labels = [clean(p[-back]) if len(p) >= back else "" for p in parts]
        if all(labels) and len(set(labels)) == len(labels):
            return labels
    return [str(i) for i in range(1, len(parts) + 1)]

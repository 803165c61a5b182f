"""The ablation of ``deepmotion_plus``: what each part of its design adds, in closed loop.

    python examples/plus_ablation.py --data $DEEPMOTION_DATA/seq_eth $DEEPMOTION_DATA/seq_hotel \\
        --out runs/ablation [--reuse runs/reproduce/runs/deepmotion_plus/best.pt] \\
        [--reuse-full-view OLD_RUN/runs/deepmotion_plus/best.pt]

Trains the variants below on the seeded split that ``reproduce`` makes (seed 0), evaluates
each on the split's test people in the replay simulator (30 m LiDAR), and writes
``ablation.json`` and ``ablation.md`` (DTW, SPD, contacts, goal reached, and the paired DTW
difference to ``straight_line`` with its 95 % interval). Variants, each adding one thing:

1. ``goal frame``: the network (reading its scans up to 6 m, as every row but the last
   trained one) trained on the recorded states only, its heading taken as is;
2. ``+ perturbed states``: with two displaced copies of every recorded state;
3. ``+ rollout rounds``: and two rounds of its own closed-loop states (DAgger);
4. ``+ clearance decision`` (= ``deepmotion_plus``): the perception head's clearance in the
   decision, during the rollouts and at test time;
5. ``- 6 m view``: ``deepmotion_plus`` trained and tested reading its whole 30 m scans
   (``view_range_m=None``, what it was before the view; ``--reuse-full-view`` takes such a
   checkpoint, e.g. one written before ``view_range_m`` existed);

plus two rows of the full planner's checkpoint: ``- clearance at test`` (its decision
switched off at test time only) and ``@blind`` (people erased from its scans). ``--reuse``
takes the full planner's checkpoint from a ``reproduce`` run instead of training it again.
Nothing here is tuned on the test people: every choice was made on the validation people of the
training side.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from deepmotion.data.scene import load_scenes, pooled_mean_speed_mps
from deepmotion.data.split import split_people
from deepmotion.evaluation.baselines import baseline_method
from deepmotion.evaluation.comparison import paired_difference
from deepmotion.evaluation.runner import ClosedLoop, evaluate
from deepmotion.io import write_atomic, write_json
from deepmotion.models.checkpoint import load_checkpoint
from deepmotion.models.plus import PlusConfig
from deepmotion.models.policy import NetworkPolicy
from deepmotion.pipeline.plus import train_plus_run
from deepmotion.pipeline.policies import torch_threads
from deepmotion.simulator.config import SimConfig
from deepmotion.training.plus_train import PlusTrainConfig

NO_SAFETY = {"safety_weight": 0.0}
VARIANTS = {
    "goal frame": ({"perturbed_copies": 0, "round_epochs": (6,)}, NO_SAFETY),
    "+ perturbed states": ({"round_epochs": (6,)}, NO_SAFETY),
    "+ rollout rounds": ({}, NO_SAFETY),
    "+ clearance decision (deepmotion_plus)": ({}, {}),
    "- 6 m view (reads 30 m)": ({}, {"view_range_m": None}),
}
FULL = "+ clearance decision (deepmotion_plus)"
FULL_VIEW = "- 6 m view (reads 30 m)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", nargs="+", required=True, help="scene folders")
    parser.add_argument("--out", required=True, help="output folder (new)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reuse", help="the full planner's best.pt (e.g. from reproduce)")
    parser.add_argument("--reuse-full-view", help="a best.pt of the planner reading 30 m")
    parser.add_argument(
        "--only", nargs="*", default=None, help="train and evaluate only these variants"
    )
    args = parser.parse_args()
    out = Path(args.out)
    scenes = load_scenes(args.data)
    split = split_people(scenes, seed=args.seed)
    sim = SimConfig()
    speed = pooled_mean_speed_mps(scenes, list(split.train))
    with torch_threads(1):
        line = evaluate(baseline_method("straight_line", train_speed_mps=speed), scenes, split, sim)
    rows = {"straight_line": _row(line, line)}
    checkpoints = {}
    for name, (train_changes, model_changes) in VARIANTS.items():
        if args.only is not None and name not in args.only:
            continue
        reuse = {FULL: args.reuse, FULL_VIEW: args.reuse_full_view}.get(name)
        if reuse:
            checkpoints[name] = Path(reuse)
            _check_view(checkpoints[name], PlusConfig(**model_changes).view_range_m)
        else:
            config = PlusTrainConfig(seed=args.seed, **train_changes)
            folder = out / "runs" / name.strip("+ ").split(" (")[0].replace(" ", "_")
            checkpoints[name] = train_plus_run(
                config, scenes, folder, split=split, model_config=PlusConfig(**model_changes)
            )
        rows[name] = _evaluate(checkpoints[name], scenes, split, sim, line, {})
    if FULL in checkpoints:
        rows["- clearance at test"] = _evaluate(
            checkpoints[FULL], scenes, split, sim, line, NO_SAFETY
        )
        blind = dataclasses.replace(sim, lidar_sees_people=False)
        rows["@blind"] = _evaluate(checkpoints[FULL], scenes, split, blind, line, {})
    write_json(out / "ablation.json", rows)
    write_atomic(out / "ablation.md", _table(rows))
    print(_table(rows))


def _check_view(checkpoint: Path, view_range_m: float | None) -> None:
    """A reused checkpoint must be the variant it stands for (its view range)."""
    got = load_checkpoint(checkpoint)[1].model_config.view_range_m
    if got != view_range_m:
        raise SystemExit(f"{checkpoint}: reads up to {got} m, this row needs {view_range_m}")


def _evaluate(checkpoint, scenes, split, sim, line, decision_changes):
    model, meta = load_checkpoint(checkpoint)
    model.config = dataclasses.replace(model.config, **decision_changes)
    with torch_threads(1):
        ev = evaluate(ClosedLoop(NetworkPolicy(model, meta.method)), scenes, split, sim)
    return _row(ev, line)


def _row(ev, line) -> dict:
    s = ev.summary
    diff = paired_difference(ev.records, line.records, metrics=("dtw",))
    return {
        "dtw": s["dtw"],
        "spd": s["spd"],
        "collisions": s["collisions"],
        "collisions_ci95": s["ci95"]["collisions"],
        "target": s["target"],
        "dtw_minus_straight_line": {"mean": diff["dtw"], "ci95": diff["ci95"]["dtw"]},
        "n": s["n"],
    }


def _table(rows: dict) -> str:
    lines = [
        "| variant | DTW (m) | DTW - straight_line (m) [95 % CI] | SPD (m²) | contacts [95 % CI] | target |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        d = r["dtw_minus_straight_line"]
        lo, hi = r["collisions_ci95"]
        lines.append(
            f"| {name} | {r['dtw']:.2f} | {d['mean']:+.2f} [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}] "
            f"| {r['spd']:.1f} | {r['collisions']:.3f} [{lo:.3f}, {hi:.3f}] "
            f"| {100 * r['target']:.1f} % |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()

"""``evaluate``: closed-loop figures of one trained network (checkpoint or ONNX) or one
non-learned method, on a split's test people or on everyone, written as a results folder
(``results.json``, ``results.md``, ``episodes.json``, ``report.html``, ``figures/``)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from deepmotion import __version__
from deepmotion.data.scene import Scene, pooled_mean_speed_mps
from deepmotion.data.split import Split, split_people
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import baseline_method
from deepmotion.evaluation.comparison import REFERENCE, add_comparisons
from deepmotion.evaluation.results import (
    build_results,
    episode_rows,
    write_episodes,
    write_results,
)
from deepmotion.evaluation.runner import (
    ClosedLoop,
    EpisodeSource,
    Evaluation,
    evaluate,
    run_method,
)
from deepmotion.models.detour import detour_key, detour_record, with_detour
from deepmotion.pipeline.policies import network_policy, torch_threads
from deepmotion.report.html import write_report
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.crowd import CrowdConfig

SPLIT_SIDES = ("test", "all")


@dataclass(frozen=True)
class EvaluateRequest:
    """What to evaluate: exactly one of ``checkpoint``, ``onnx`` and ``method`` (a baseline).

    ``split_side`` "test" uses the checkpoint's saved test people (an ONNX file or a baseline:
    the split ``split_people(scenes, seed=seed)``, the one ``train`` and ``reproduce`` make with
    that seed); "all" every usable person of the scenes. ``seed`` also seeds the bootstrap.
    """

    checkpoint: str | None = None
    onnx: str | None = None
    method: str | None = None
    split_side: str = "test"
    seed: int = 0
    sim: SimConfig = field(default_factory=SimConfig)
    n_figure_people: int = 6
    figures: bool = True
    # False: deepmotion_plus's network alone, row deepmotion_plus@nodetour (models.detour)
    detour: bool = True

    def __post_init__(self) -> None:
        given = [x for x in (self.checkpoint, self.onnx, self.method) if x]
        if len(given) != 1:
            raise DeepMotionError("give exactly one of --checkpoint, --onnx and --method")
        if self.split_side not in SPLIT_SIDES:
            raise DeepMotionError(f"--split must be one of {', '.join(SPLIT_SIDES)}")


@dataclass(frozen=True)
class EvaluatePlan:
    """What :func:`run_evaluate` runs: the row key, the method and the split (None for
    ``--split all`` without a checkpoint)."""

    key: str
    method: EpisodeSource
    split: Split | None


def plan_evaluate(request: EvaluateRequest, scenes: list[Scene]) -> EvaluatePlan:
    """Load the checkpoint, ONNX file or baseline of ``request``: every input error is raised
    here, before an output folder is made (the straight-line floor's speed too)."""
    plan = EvaluatePlan(*_what_to_run(request, scenes))
    straight_line_speed_mps(scenes, plan.split)
    return plan


def _what_to_run(
    request: EvaluateRequest, scenes: list[Scene]
) -> tuple[str, EpisodeSource, Split | None]:
    """The row key, the method and the split (None for ``--split all`` without a checkpoint)."""
    seeded = split_people(scenes, seed=request.seed) if request.split_side == "test" else None
    if request.checkpoint:
        from deepmotion.models.checkpoint import load_checkpoint

        _, meta = load_checkpoint(request.checkpoint)
        if request.split_side == "test" and meta.split is None:
            raise DeepMotionError(
                "the checkpoint holds no split; pass --split all", file=request.checkpoint
            )
        key = detour_key(meta.method, request.detour)
        policy = network_policy(request.checkpoint, key, detour=request.detour)
        return key, ClosedLoop(policy), meta.split
    if request.onnx:
        from deepmotion.models.onnx_policy import OnnxPolicy

        onnx = OnnxPolicy(request.onnx)
        policy = with_detour(onnx, onnx.method, request.detour)
        key = onnx.name if request.detour else f"{detour_key(onnx.method, False)}@onnx"
        return key, ClosedLoop(policy), seeded
    key = str(request.method)
    speed, _ = straight_line_speed_mps(scenes, seeded)
    return key, baseline_method(key, train_speed_mps=speed), seeded


def straight_line_speed_mps(scenes: list[Scene], split: Split | None) -> tuple[float, str]:
    """The ``straight_line`` speed (m/s) and whose mean speed it is: the split's training
    people found in ``scenes``; every usable person of ``scenes`` when there is no split, or
    when none of its training people is in them (a checkpoint evaluated on other scenes)."""
    names = {s.name for s in scenes}
    train = [(name, p) for name, p in (split.train if split else ()) if name in names]
    if train:
        speed, what = pooled_mean_speed_mps(scenes, train), f"the {len(train)} training people"
    else:
        everyone = [(s.name, p) for s in scenes for p in s.usable_people]
        what = "every usable person of the scenes evaluated"
        if split is not None:
            what += " (the checkpoint's training people are in none of them)"
        speed = pooled_mean_speed_mps(scenes, everyone)
    if not speed > 0:
        raise DeepMotionError(
            f"nobody moves: the mean speed of {what} is {speed:g} m/s, and straight_line, the "
            "floor every row is compared with, walks at it; expected scenes where people walk"
        )
    return speed, what


def crowd_record(*sims: SimConfig) -> dict:
    """What results.json's config records of the reactive crowd: its parameters
    (``crowd_model``) when one of ``sims`` has it; nothing in replay."""
    if any(s.crowd == "reactive" for s in sims):
        return {"crowd_model": dataclasses.asdict(CrowdConfig())}
    return {}


def route_note(route: bool) -> str:
    """What a title adds for runs routed on the static map (``SimConfig.route``)."""
    return " (routed on the static map)" if route else ""


def run_evaluate(
    request: EvaluateRequest,
    scenes: list[Scene],
    out: Path,
    *,
    data_folders: list[Path] | None = None,
    plan: EvaluatePlan | None = None,
) -> tuple[dict, Evaluation]:
    """Evaluate, write ``results.json``, ``results.md``, ``episodes.json``, ``report.html`` and
    the path figure into ``out`` (checked by the caller); return the results object and the evaluation.
    ``plan`` defaults to :func:`plan_evaluate`'s."""
    plan = plan or plan_evaluate(request, scenes)
    key, method, split = plan.key, plan.method, plan.split
    if request.split_side == "all":
        people: Split | dict[str, list[int]] = {s.name: s.usable_people for s in scenes}
        split_json = {"side": "all", "people": people}
    else:
        assert split is not None
        people, split_json = split, split.to_json()
    with torch_threads(1):
        ev = evaluate(method, scenes, people, request.sim, key=key, seed=request.seed)
    # The straight-line floor on the same people, for the paired differences.
    speed, speed_of = straight_line_speed_mps(scenes, split)
    reference = None
    if key != REFERENCE:
        floor = baseline_method(REFERENCE, train_speed_mps=speed)
        reference = run_method(floor, scenes, people, request.sim)
    interaction = add_comparisons(
        {key: ev.summary}, {key: ev.records}, scenes, reference_records=reference, seed=request.seed
    )
    results = build_results(
        {key: ev.summary},
        config={
            "command": "evaluate",
            "version": __version__,
            "checkpoint": request.checkpoint,
            "onnx": request.onnx,
            "method": key,
            "split_side": request.split_side,
            "seed": request.seed,
            "sim": dataclasses.asdict(request.sim),
            **crowd_record(request.sim),
            **detour_record([key]),
            "straight_line_speed_mps": speed,
            "straight_line_speed_of": speed_of,
            "data": [str(f) for f in data_folders or []],
        },
        split=split_json,
    )
    title = f"deepmotion evaluate: {key}{route_note(request.sim.route)}"
    write_results(out, results, title=title)
    episodes_file = write_episodes(out, {key: ev.records}, interaction)
    records = {key: ev.records}
    rows = json.loads(episodes_file.read_text())
    if reference is not None:  # shown in the page's viewer and plots, not a row of its table
        records[REFERENCE] = reference
        rows[REFERENCE] = episode_rows(reference, interaction)
    sims = dict.fromkeys(records, request.sim)
    write_report(out, results, records, rows, scenes, sims, title=title)
    if request.figures:
        from deepmotion.report.figures import pick_figure_people, plot_paths

        chosen = pick_figure_people(
            ev.records, request.n_figure_people, request.seed, dt_s=min(s.dt_s for s in scenes)
        )
        plot_paths(
            {s.name: s for s in scenes}, {key: ev.records}, chosen, out / "figures" / "paths.png"
        )
    return results, ev

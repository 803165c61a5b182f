"""``evaluate``: closed-loop figures of one or several rows, each a trained network (a
checkpoint or an ONNX file), a user's own policy (``package.module:Class`` or
``path/to/file.py:Class``) or a non-learned method, all on the same people (a split's test
people or everyone, or a seeded subset of them), in one table with the paired differences to
``straight_line``, written as a results folder (``results.json``, ``results.md``,
``episodes.json``, ``report.html``, ``figures/``)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from deepmotion import __version__
from deepmotion.data.scene import Scene, pooled_mean_speed_mps
from deepmotion.data.split import Split, split_people
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import baseline_method
from deepmotion.evaluation.comparison import REFERENCE, add_comparisons
from deepmotion.evaluation.results import (
    build_results,
    detour_record,
    episode_rows,
    row_rank,
    write_episodes,
    write_results,
)
from deepmotion.evaluation.row_keys import BASELINES, SPLIT_SIDES, distinct_labels
from deepmotion.evaluation.rows import Row, network_row
from deepmotion.evaluation.runner import (
    ClosedLoop,
    EpisodeSource,
    Evaluation,
    evaluate,
    run_method,
)
from deepmotion.models.detour import with_detour
from deepmotion.models.names import RUNTIMES
from deepmotion.models.registry import decision_settings
from deepmotion.pipeline.policies import load_user_policy, network_policy
from deepmotion.report.html import write_report
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.crowd import crowd_parameters
from deepmotion.simulator.crowd_models import crowd_model_of
from deepmotion.simulator.orca_crowd import OrcaConfig
from deepmotion.training.run_folder import torch_threads

# What a row is made from, in the order the rows are given on the command line.
ROW_KINDS = ("checkpoint", "onnx", "policy", "method")


@dataclass(frozen=True)
class EvaluateRequest:
    """What to evaluate: one row per checkpoint, ONNX file, policy spec (``--policy``) and
    non-learned method (``methods``), at least one in all, every row on the same people.

    ``split_side`` "test" uses the first checkpoint's saved test people (without a checkpoint:
    the split ``split_people(scenes, seed=seed)``, the one ``train`` and ``reproduce`` make with
    that seed); "all" every usable person of the scenes. ``test_people`` keeps a seeded subset
    of that many of them (:meth:`Split.test_subset`, as ``reproduce --test-people``: the same
    seed picks the same people). ``seed`` also seeds the bootstrap.
    """

    checkpoints: tuple[str, ...] = ()
    onnx: tuple[str, ...] = ()
    policies: tuple[str, ...] = ()
    methods: tuple[str, ...] = ()
    split_side: str = SPLIT_SIDES[0]
    seed: int = 0
    test_people: int | None = None
    sim: SimConfig = field(default_factory=SimConfig)
    n_figure_people: int = 6
    figures: bool = True
    # False: deepmotion_plus's network alone, row deepmotion_plus@nodetour (models.detour)
    detour: bool = True
    # deepmotion_plus's decision settings other than its checkpoints' ((name, value) pairs of
    # models.plus.DECISION_SETTINGS), for every deepmotion_plus row
    decision: tuple[tuple[str, Any], ...] = ()
    # what runs the checkpoints' networks (models.names.RUNTIMES): PyTorch or ONNX Runtime
    runtime: str = RUNTIMES[0]

    def __post_init__(self) -> None:
        for kind in ("checkpoints", "onnx", "policies", "methods"):
            object.__setattr__(self, kind, tuple(str(x) for x in getattr(self, kind) or ()))
        if not self.sources():
            raise DeepMotionError(
                "nothing to evaluate: give one or more of --checkpoint, --onnx, --policy and "
                "--method"
            )
        if self.split_side not in SPLIT_SIDES:
            raise DeepMotionError(f"--split must be one of {', '.join(SPLIT_SIDES)}")
        if self.test_people is not None and self.test_people < 1:
            raise DeepMotionError(f"--test-people must be >= 1, got {self.test_people}")
        object.__setattr__(self, "decision", tuple((str(k), v) for k, v in self.decision))
        if self.runtime not in RUNTIMES:
            raise DeepMotionError(f"--runtime must be one of {', '.join(RUNTIMES)}")

    def sources(self) -> list[tuple[str, str]]:
        """Every row's ``(kind, source)``: the file, the policy spec or the method's key."""
        given = (self.checkpoints, self.onnx, self.policies, self.methods)
        return [(kind, s) for kind, items in zip(ROW_KINDS, given, strict=True) for s in items]


@dataclass(frozen=True)
class PlannedRow:
    """One row of the table: the row (its key), what it is made from and the method it runs."""

    row: Row
    kind: str  # one of ROW_KINDS
    source: str  # the checkpoint or ONNX file, the --policy spec or the baseline's key
    method: EpisodeSource

    @property
    def key(self) -> str:
        return self.row.key

    @property
    def learned(self) -> bool:
        """Whether the row drives by its LiDAR (every row but the non-learned methods')."""
        return self.kind != "method"


@dataclass(frozen=True)
class EvaluatePlan:
    """What :func:`run_evaluate` runs: the rows in table order, the split in use (None for
    ``--split all`` without a checkpoint), the people every row runs on, and the
    straight-line floor's speed (m/s) and whose mean speed it is."""

    rows: tuple[PlannedRow, ...]
    split: Split | None
    people: dict[str, list[int]]
    speed_mps: float
    speed_of: str

    @property
    def keys(self) -> list[str]:
        return [row.key for row in self.rows]


def plan_evaluate(request: EvaluateRequest, scenes: list[Scene]) -> EvaluatePlan:
    """Load every checkpoint, ONNX file, policy and baseline of ``request`` and choose the
    people: every input error is raised here, before an output folder is made (the
    straight-line floor's speed too)."""
    from deepmotion.models.checkpoint import load_checkpoint

    metas = {path: load_checkpoint(path)[1] for path in request.checkpoints}
    if request.decision and not any(decision_settings(m.method) for m in metas.values()):
        raise DeepMotionError(
            "--plus-setting changes deepmotion_plus's decision settings; give a deepmotion_plus "
            "--checkpoint"
        )
    split = _split_in_use(request, scenes, metas)
    people = _people(request, scenes, split)
    if request.split_side == "test":
        _check_no_leak(metas, people)
    speed, speed_of = straight_line_speed_mps(scenes, split)
    named = []
    for kind, source in request.sources():
        row, method = _row_method(kind, source, request, speed, metas.get(source))
        named.append(PlannedRow(row, kind, source, method))
    rows = _distinct_keys(named)
    rows.sort(key=lambda row: row_rank(row.key))
    return EvaluatePlan(tuple(rows), split, people, speed, speed_of)


def with_sim(row: Row, sim: SimConfig) -> Row:
    """A learned row evaluated with ``sim``: ``@<range>m`` for a LiDAR range other than the
    default one, ``@blind`` for a people-blind LiDAR (reproduce's row names)."""
    short = sim.lidar_range_m if sim.lidar_range_m != SimConfig.lidar_range_m else None
    return dataclasses.replace(row, lidar_range_m=short, sees_people=sim.lidar_sees_people)


def _row_method(
    kind: str, source: str, request: EvaluateRequest, speed_mps: float, meta: object
) -> tuple[Row, EpisodeSource]:
    """The row and the method of one source."""
    if kind == "checkpoint":
        row = network_row(meta.method, request.detour)  # type: ignore[attr-defined]
        decides = bool(decision_settings(meta.method))  # type: ignore[attr-defined]
        decision = dict(request.decision) if decides else None
        policy = network_policy(
            source, row.key, detour=request.detour, decision=decision, runtime=request.runtime
        )
        return with_sim(row, request.sim), ClosedLoop(policy)
    if kind == "onnx":
        from deepmotion.models.onnx_policy import OnnxPolicy

        onnx = OnnxPolicy(source)
        policy = with_detour(onnx, onnx.method, request.detour)
        row = network_row(onnx.method, request.detour, onnx=True)
        return with_sim(row, request.sim), ClosedLoop(policy)
    if kind == "policy":
        from deepmotion.models.onnx_export import METHOD_NAME

        user = load_user_policy(source)
        if not METHOD_NAME.fullmatch(user.name):
            raise DeepMotionError(
                f"--policy {source}: its name {user.name[:40]!r} heads a row of the table; "
                "expected 1 to 64 letters, digits and _ @ . -"
            )
        # the policy's own name heads the row, whole, even if it holds an @
        return with_sim(Row(user.name), request.sim), ClosedLoop(user)
    if source not in BASELINES:
        raise DeepMotionError(
            f"--method takes non-learned methods ({', '.join(BASELINES)}), got {source!r}"
        )
    return Row(source), baseline_method(source, train_speed_mps=speed_mps)


def _source_parts(kind: str, source: str) -> tuple[str, ...]:
    """What tells a row's source from another's: a file's folders and stem (a policy spec's
    file or module, then its class)."""
    if kind == "method":
        return (source,)
    target, attr = source.rpartition(":")[::2] if kind == "policy" else (source, "")
    if kind == "policy" and not target.endswith(".py"):
        return (*target.split("."), attr)
    parts = Path(target).resolve().with_suffix("").parts
    return (*parts, attr) if attr else parts


def _distinct_keys(named: list[PlannedRow]) -> list[PlannedRow]:
    """``named`` with the keys that several rows share told apart by the part of their sources
    that differs (:func:`distinct_labels`); the same source twice is an error."""
    out = list(named)
    for key in dict.fromkeys(row.key for row in named):
        at = [i for i, row in enumerate(named) if row.key == key]
        if len(at) < 2:
            continue
        parts = [_source_parts(named[i].kind, named[i].source) for i in at]
        if len(set(parts)) < len(parts):
            twice = next(
                named[i].source for i, p in zip(at, parts, strict=True) if parts.count(p) > 1
            )
            raise DeepMotionError(f"{twice} is given twice; expected each row once")
        for i, label in zip(at, distinct_labels(parts), strict=True):
            out[i] = dataclasses.replace(named[i], row=named[i].row.labelled(label))
    keys = [row.key for row in out]
    if len(set(keys)) < len(keys):
        raise DeepMotionError(f"two rows share a key ({', '.join(keys)}); expected distinct rows")
    return out


def _split_in_use(request: EvaluateRequest, scenes: list[Scene], metas: dict) -> Split | None:
    """The first checkpoint's split; without a checkpoint the split ``--seed`` makes (None for
    ``--split all``)."""
    if metas:
        path, meta = next(iter(metas.items()))
        if request.split_side == "test" and meta.split is None:
            raise DeepMotionError("the checkpoint holds no split; pass --split all", file=path)
        return meta.split
    return split_people(scenes, seed=request.seed) if request.split_side == "test" else None


def _people(request: EvaluateRequest, scenes: list[Scene], split: Split | None) -> dict:
    """The people every row runs on, ``{scene: [ids]}`` for every scene: the split's test side
    (``--split all``: every usable person), or a seeded subset of ``request.test_people`` of
    them drawn as ``reproduce --test-people`` draws it (:meth:`Split.test_subset`)."""
    if request.split_side == "all":
        everyone = tuple((s.name, p) for s in scenes for p in s.usable_people)
        split = Split(seed=request.seed, train_fraction=0.0, train=(), test=everyone)
    assert split is not None
    chosen = split.test_subset(request.test_people, request.seed)
    names = {s.name for s in scenes}
    people = {s.name: chosen.get(s.name, []) for s in scenes}
    if not any(people.values()):
        raise DeepMotionError(
            f"the split has no test people in the given scenes ({', '.join(sorted(names))}); "
            "was it made for other data?"
        )
    return people


def _check_no_leak(metas: dict, people: dict[str, list[int]]) -> None:
    """Every checkpoint after the first, if it holds a split, was trained on none of the
    test people evaluated (the first checkpoint's test people): a row that was trained on its test
    people would be flattered."""
    tested = {(name, p) for name, ids in people.items() for p in ids}
    for path, meta in list(metas.items())[1:]:
        if meta.split is None:
            continue
        seen = tested & set(meta.split.train + meta.split.validation)
        if seen:
            first = next(iter(metas))
            raise DeepMotionError(
                f"was trained or validated on {len(seen)} of the {len(tested)} people evaluated "
                f"(the test people of {first}); expected checkpoints trained on the same split "
                "(the same --seed and data)",
                file=path,
            )


@dataclass(frozen=True)
class CheckpointScenes:
    """The scenes a checkpoint's split was made of, loaded, and where they were found."""

    scenes: list[Scene]
    folders: list[Path]
    found_in: str


def checkpoint_scenes(checkpoint: str | Path) -> CheckpointScenes:
    """The scenes of the checkpoint's split (train, validation and test), for ``evaluate``
    without ``--data``. Looked for, in this order: the folders the checkpoint records
    (``extra.scene_folders``, written by ``train`` and ``reproduce``), the data of the run it
    belongs to (``OUT/runs/METHOD/best.pt``: ``OUT/results.json``'s ``config.data``, as
    ``reproduce`` and ``demo`` write it), the default data (``$DEEPMOTION_DATA``, the user
    cache); the first that holds every scene of the split is used, only those scenes kept.
    None holding them: one error saying what to pass."""
    from deepmotion.data.paths import resolve_data
    from deepmotion.data.scene import load_scenes
    from deepmotion.models.checkpoint import SCENE_FOLDERS, load_checkpoint

    _, meta = load_checkpoint(checkpoint)
    if meta.split is None:
        raise DeepMotionError(
            "the checkpoint holds no split, so it names no scenes; pass --data with the scenes "
            "to evaluate on (and --split all)",
            file=checkpoint,
        )
    split = meta.split
    wanted = sorted({name for name, _ in split.train + split.validation + split.test})
    candidates: list[tuple[list[Path], str]] = []
    recorded = meta.extra.get(SCENE_FOLDERS)
    if isinstance(recorded, dict):
        candidates.append(([Path(str(f)) for f in recorded.values()], "the checkpoint's record"))
    run_out = Path(checkpoint).resolve().parent.parent
    if run_out.name == "runs":
        results = run_out.parent / "results.json"
        candidates.append((_results_data(results), f"the run's {results}"))
    try:
        candidates.append((resolve_data(None), "the default data ($DEEPMOTION_DATA or the cache)"))
    except DeepMotionError:
        pass
    for folders, found_in in candidates:
        folders = [f for f in folders if f.exists()]
        if not folders:
            continue
        scenes = [s for s in load_scenes(folders) if s.name in wanted]
        if sorted(s.name for s in scenes) == wanted:
            return CheckpointScenes(scenes, folders, found_in)
    looked = "; ".join(f"{w}: {', '.join(map(str, f)) or 'none'}" for f, w in candidates)
    raise DeepMotionError(
        f"its split was made of the scene(s) {', '.join(wanted)}, found in none of the places "
        f"looked at ({looked or 'none'}); pass --data with the folders or files holding them",
        file=checkpoint,
    )


def _results_data(results_file: Path) -> list[Path]:
    """The data folders a results.json's ``config.data`` records (a list, or a mapping of
    lists for the cross-scene protocols); none if the file is missing or unreadable."""
    try:
        data = json.loads(results_file.read_text())["config"]["data"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    items = data.values() if isinstance(data, dict) else [data]
    out: list[Path] = []
    for item in items:
        for f in item if isinstance(item, list) else [item]:
            if isinstance(f, str):
                out.append(Path(f))
    return out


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
    """What results.json's config records of the simulated crowds of ``sims``: the parameters
    of the first (``crowd_model``, :func:`crowd_model_of` its mode), with several simulated
    crowds each one's by mode (``crowd_models``), and ORCA's (``orca_model``) when one of them
    is the ORCA crowd; nothing in replay."""
    modes = list(dict.fromkeys(s.crowd for s in sims if s.simulated_crowd))
    out: dict = {}
    if modes:
        out["crowd_model"] = crowd_parameters(crowd_model_of(modes[0]))
    if len(modes) > 1:
        out["crowd_models"] = {m: crowd_parameters(crowd_model_of(m)) for m in modes}
    if "orca" in modes:
        out["orca_model"] = dataclasses.asdict(OrcaConfig())
    return out


def route_note(route: bool) -> str:
    """What a title adds for runs routed on the static map (``SimConfig.route``)."""
    return " (routed on the static map)" if route else ""


def _one_or_list(items: Sequence[str]) -> str | list[str] | None:
    """results.json's record of the files of one kind: None, the one, or the list."""
    return None if not items else items[0] if len(items) == 1 else list(items)


def evaluate_config(request: EvaluateRequest, plan: EvaluatePlan, data: list[Path]) -> dict:
    """results.json's ``config`` of an ``evaluate`` run. ``checkpoint``, ``onnx``, ``policy``
    and ``method`` are as a single row has them (a file, the row key), lists with several;
    ``rows`` says what each row is made from."""
    keys = plan.keys
    return {
        "command": "evaluate",
        "version": __version__,
        "checkpoint": _one_or_list(request.checkpoints),
        "onnx": _one_or_list(request.onnx),
        "policy": _one_or_list(request.policies),
        "method": keys[0] if len(keys) == 1 else keys,
        "rows": {row.key: {"kind": row.kind, "source": row.source} for row in plan.rows},
        "split_side": request.split_side,
        "seed": request.seed,
        "max_test_people": request.test_people,
        "test_people": plan.people,
        "sim": dataclasses.asdict(request.sim),
        **crowd_record(request.sim),
        **detour_record(keys),
        "straight_line_speed_mps": plan.speed_mps,
        "straight_line_speed_of": plan.speed_of,
        "data": [str(f) for f in data],
        "scenes": sorted(plan.people),
        # only when given (older results read the same)
        **({"plus_decision": dict(request.decision)} if request.decision else {}),
        **({"runtime": request.runtime} if request.runtime != RUNTIMES[0] else {}),
    }


def evaluate_title(keys: Sequence[str], sim: SimConfig) -> str:
    """The title of results.md and report.html: the rows, in table order."""
    return f"deepmotion evaluate: {', '.join(keys)}{route_note(sim.route)}"


def run_evaluate(
    request: EvaluateRequest,
    scenes: list[Scene],
    out: Path,
    *,
    data_folders: list[Path] | None = None,
    plan: EvaluatePlan | None = None,
    on_row: Callable[[Evaluation], None] | None = None,
) -> tuple[dict, dict[str, Evaluation]]:
    """Evaluate every row on the same people, write ``results.json``, ``results.md``,
    ``episodes.json``, ``report.html`` and the path figure into ``out`` (checked by the
    caller); return the results object and each row's evaluation. ``plan`` defaults to
    :func:`plan_evaluate`'s; ``on_row`` is called with each row's evaluation once it is done."""
    plan = plan or plan_evaluate(request, scenes)
    people, sim = plan.people, request.sim
    evaluations: dict[str, Evaluation] = {}
    with torch_threads(1):
        for row in plan.rows:
            ev = evaluate(
                row.method, scenes, people, sim, key=row.key, seed=request.seed, trace=True
            )
            evaluations[row.key] = ev
            if on_row is not None:
                on_row(ev)
    records = {key: ev.records for key, ev in evaluations.items()}
    summaries = {key: ev.summary for key, ev in evaluations.items()}
    for row in plan.rows:  # what reproduce's rows of other LiDAR settings record
        summaries[row.key].update(row.row.sim_record())
    # The straight-line floor on the same people, for the paired differences.
    reference, reference_traces = None, []
    if REFERENCE not in records:
        floor = baseline_method(REFERENCE, train_speed_mps=plan.speed_mps)
        reference = run_method(floor, scenes, people, sim, traces=reference_traces)
    interaction = add_comparisons(
        summaries, records, scenes, reference_records=reference, seed=request.seed
    )
    split_json = (
        plan.split.to_json()
        if request.split_side == "test" and plan.split is not None
        else {"side": "all", "people": people}
    )
    results = build_results(
        summaries, config=evaluate_config(request, plan, data_folders or []), split=split_json
    )
    title = evaluate_title(list(results["methods"]), sim)
    write_results(out, results, title=title)
    episodes_file = write_episodes(out, records, interaction)
    rows = json.loads(episodes_file.read_text())
    shown = dict(records)
    if reference is not None:  # shown in the page's viewer and plots, not a row of its table
        shown[REFERENCE] = reference
        rows[REFERENCE] = episode_rows(reference, interaction)
    traces = {key: ev.traces for key, ev in evaluations.items()} | {REFERENCE: reference_traces}
    write_report(
        out, results, shown, rows, scenes, dict.fromkeys(shown, sim), title=title, traces=traces
    )
    if request.figures:
        from deepmotion.report.figures import pick_figure_people, plot_paths

        first = evaluations[plan.rows[0].key].records
        chosen = pick_figure_people(
            first, request.n_figure_people, request.seed, dt_s=min(s.dt_s for s in scenes)
        )
        plot_paths({s.name: s for s in scenes}, records, chosen, out / "figures" / "paths.png")
    return results, evaluations

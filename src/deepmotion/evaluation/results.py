"""The results file: ``results.json`` and the ``results.md`` table.

``results.json`` is ``{"methods": {KEY: {"spd", "dtw", "proximity", "collisions",
"wall_collisions", "target", "n", "ci95": {metric: [low, high]}, ...}}, "config": {...},
"split": {...}}`` with ``target`` a fraction in [0, 1]; a method entry may carry extras
(``collisions_close``, ``proximity_n``, ``steps``, ``seconds``, ``vs_straight_line`` and
``interaction``: :mod:`deepmotion.evaluation.comparison`; ``disturbance``: what the robot cost
the people near it in a reactive crowd, null in replay). ``results.md`` is the same table for
people, and for ``reproduce`` the paper's Table I beside it with the ratios between rows.

The table of ``methods`` is the one of ``config.sim.crowd``. A ``reproduce`` run in several
worlds (``--crowd replay reactive``, ``--crowd replay reactive power_law orca``) keeps the first
one's table in ``methods`` (replay, when it is one of them) and adds each other crowd's under
its name: ``{"reactive": {"methods": {...}, "sim": {...}}, "power_law": {...}, "orca": {...}}``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.rows import BLIND, Row
from deepmotion.io import json_safe, write_atomic, write_json
from deepmotion.models.names import DETOUR_METHODS, PLUS
from deepmotion.simulator.constants import SIMULATED_CROWDS

# The key of a second table, the reactive crowd's, next to the replay one (reproduce); every
# simulated crowd's table beside the first is under its name (one of SIMULATED_CROWDS).
REACTIVE = "reactive"
# What results.md says of each simulated crowd's table: its section title and what it is.
CROWD_SECTIONS = {
    "reactive": (
        "In a reactive crowd",
        "The same rows with the other people simulated (`--crowd reactive`: they walk from "
        "their recorded starts to their recorded goals and make way for the robot) instead "
        "of replayed.",
    ),
    "power_law": (
        "In the power-law crowd",
        "The same rows with the other people simulated by the social force model with the "
        "time-to-collision power law (`--crowd power_law`: the same people, starts and goals "
        "as the reactive crowd, anticipating collisions seconds ahead) instead of replayed.",
    ),
    "orca": (
        "In the ORCA crowd",
        "The same rows with the other people moved by ORCA (`--crowd orca`: the same people, "
        "starts and goals as the reactive crowd) instead of replayed.",
    ),
}
REQUIRED_KEYS = ("spd", "dtw", "proximity", "collisions", "wall_collisions", "target", "n", "ci95")
CI_KEYS = ("spd", "dtw", "proximity", "collisions", "wall_collisions", "target")

# Table I of the paper (ETH BIWI, 30 m LiDAR) and its 6 m experiment; target as a fraction.
PAPER_TABLE: dict[str, dict[str, float]] = {
    "deepmotion_lstm": {
        "spd": 151,
        "dtw": 39,
        "proximity": 0.31,
        "collisions": 0.67,
        "target": 1.00,
    },
    "deepmotion_conv": {
        "spd": 732,
        "dtw": 131,
        "proximity": 0.25,
        "collisions": 0.89,
        "target": 0.69,
    },
    "sfm": {"spd": 3817, "dtw": 51, "proximity": 0.29, "collisions": 0.26, "target": 1.00},
    "emp": {"spd": 15437, "dtw": 1187, "proximity": 0.001, "collisions": 7.69, "target": 0.32},
    "grp": {"spd": 334, "dtw": 52, "proximity": 0.18, "collisions": 0.78, "target": 0.84},
    "deepmotion_lstm@6m": {"dtw": 47, "collisions": 0.51, "target": 0.97},
}

# Row order of the table: learned methods (ours first), classical baselines, floors and
# references. A row ``KEY@VARIANT`` follows row ``KEY``: the short-range LiDAR rows (``@6m``)
# first, then the people-blind one (``@blind``), then any other.
ROW_ORDER = (
    PLUS,
    "deepmotion_lstm",
    "deepmotion_conv",
    "grp",
    "emp",
    "dwa",
    "sfm",
    "straight_line",
    "straight_line_oracle",
    "human_replay",
)


# The name of each metric, the same in results.md, the terminal's table and report.html.
METRIC_LABELS: dict[str, str] = {
    "spd": "SPD (m²)",
    "dtw": "DTW (m)",
    "proximity": "Proximity (m)",
    "collisions": "Collisions",
    "collisions_close": "Collisions (0.2 m)",
    "wall_collisions": "Wall collisions",
    "target": "Target",  # a percentage: its cells say "%"
    "pace": "Pace",
    "n": "n",
    "seconds": "eval time (s)",
}
# What each metric means, in the same words everywhere (results.md, report.html).
METRIC_TEXT = (
    "SPD: sum of squared distances to the person's path at the same steps (m²); DTW: dynamic "
    "time warping with Euclidean costs (m); Proximity: the closest robot-person gap (centre "
    "distance minus both radii), 0 after any collision, over the episodes in which somebody was "
    "present; Collisions: people contact events per episode (centres within both radii, "
    "0.4 m); Collisions (0.2 m): the same events with centres within 0.2 m (TrajNet++'s "
    "threshold); Target: goal reached (centre within 0.5 m of the person's last position) "
    "within the step limit; Pace: the robot's steps over its person's recorded steps, median "
    "over the episodes (1: the person's own pace, below 1: faster) with the interval of the "
    "median."
)
# Why a ratio to straight_line or a paired difference reads "–" (results.md, report.html).
NO_FLOOR_TEXT = (
    "A ratio to straight_line reads – when this table has no straight_line row: there is no "
    "mean to divide by (deepmotion evaluate runs straight_line on the same people only for the "
    "paired differences)."
)
NO_PAIRED_TEXT = (
    "A difference to straight_line reads – when straight_line was not run on the same people."
)


def validate_results(obj: object, *, source: str = "results.json") -> dict:
    """Check ``obj`` against the results schema; return it, or raise a clear error."""
    if not isinstance(obj, dict) or not {"methods", "config", "split"} <= set(obj):
        raise DeepMotionError("expected an object with methods, config and split", file=source)
    if not isinstance(obj["methods"], dict) or not obj["methods"]:
        raise DeepMotionError("'methods' must be a non-empty object", file=source)
    _validate_methods(obj["methods"], source)
    for crowd in SIMULATED_CROWDS:
        if crowd in obj:
            extra = obj[crowd]
            if not (isinstance(extra, dict) and isinstance(extra.get("methods"), dict)):
                raise DeepMotionError(f"'{crowd}' must be an object with methods", file=source)
            _validate_methods(extra["methods"], source)
    return obj


def _validate_methods(methods: dict, source: str) -> None:
    for key, entry in methods.items():
        missing = [k for k in REQUIRED_KEYS if k not in entry]
        if missing:
            raise DeepMotionError(f"method {key!r} lacks {', '.join(missing)}", file=source)
        if not (0.0 <= entry["target"] <= 1.0):
            raise DeepMotionError(f"method {key!r}: target must be a fraction", file=source)
        if not isinstance(entry["n"], int) or entry["n"] <= 0:
            raise DeepMotionError(f"method {key!r}: n must be a positive integer", file=source)
        for metric in CI_KEYS:
            ci = entry["ci95"].get(metric)
            if not (isinstance(ci, list) and len(ci) == 2):
                raise DeepMotionError(
                    f"method {key!r}: ci95.{metric} must be [low, high]", file=source
                )


def build_results(
    methods: Mapping[str, dict],
    config: dict,
    split: dict,
    *,
    crowds: Mapping[str, tuple[Mapping[str, dict], dict]] | None = None,
) -> dict:
    """The results object, methods in table order; ``crowds`` ({crowd: (methods, sim)}, each
    crowd one of :data:`SIMULATED_CROWDS`) adds each crowd's table, run with its ``sim``,
    under the crowd's name."""
    obj: dict = {"methods": _ordered(methods), "config": config, "split": split}
    for crowd, (table, sim) in (crowds or {}).items():
        if crowd not in SIMULATED_CROWDS:
            raise DeepMotionError(
                f"a further table is a simulated crowd's ({', '.join(SIMULATED_CROWDS)}), "
                f"got {crowd!r}"
            )
        obj[crowd] = {"methods": _ordered(table), "sim": sim}
    return validate_results(json_safe(obj), source="results")


def _ordered(methods: Mapping[str, dict]) -> dict:
    return {k: dict(methods[k]) for k in sorted(methods, key=row_rank)}


def row_rank(key: str) -> tuple[int, str, int, str]:
    """Sort key of a row: its method's place in :data:`ROW_ORDER` (unknown methods after, by
    name), then the plain row, its ``@<range>m`` rows, its ``@blind`` row, other variants."""
    row = Row.parse(key)
    variant = key.partition("@")[2]
    place = ROW_ORDER.index(row.method) if row.method in ROW_ORDER else len(ROW_ORDER)
    if not variant:
        kind = 0
    elif row.parts == (variant,) and row.lidar_range_m is not None:
        kind = 1
    elif variant == BLIND:
        kind = 2
    else:
        kind = 3
    return (place, row.method, kind, variant)


def detour_record(keys: Iterable[str]) -> dict:
    """What results.json's config records of the detour: its settings (``detour``) when one
    of the rows ``keys`` is a detouring method driven with it; nothing otherwise."""
    rows = [Row.parse(k) for k in keys]
    if any(row.method in DETOUR_METHODS and row.detour for row in rows):
        from deepmotion.models.detour import DetourConfig  # numpy: only where it is needed

        return {"detour": dataclasses.asdict(DetourConfig())}
    return {}


def load_results(path: str | Path) -> dict:
    try:
        obj = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:  # JSON and UTF-8 errors are ValueErrors
        raise DeepMotionError(f"cannot read results ({err})", file=path) from None
    return validate_results(obj, source=str(path))


def _fmt(value: float | None, digits: int) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}f}"


def _cell(entry: dict, metric: str, digits: int, *, percent: bool = False) -> str:
    scale = 100.0 if percent else 1.0
    mean = entry.get(metric)
    ci = entry.get("ci95", {}).get(metric) or [None, None]
    if mean is None:
        return "–"
    suffix = " %" if percent else ""
    lo, hi = (None if c is None else c * scale for c in ci)
    return f"{_fmt(mean * scale, digits)}{suffix} [{_fmt(lo, digits)}, {_fmt(hi, digits)}]"


def format_table(results: dict) -> str:
    """Markdown table of our figures: mean [95 % CI] per metric, and n."""
    columns = (
        "spd",
        "dtw",
        "proximity",
        "collisions",
        "collisions_close",
        "wall_collisions",
        "target",
        "pace",
        "n",
        "seconds",
    )
    lines = [
        "| method | " + " | ".join(METRIC_LABELS[c] for c in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    for key, e in results["methods"].items():
        lines.append(
            f"| `{key}` | {_cell(e, 'spd', 1)} | {_cell(e, 'dtw', 1)} | {_cell(e, 'proximity', 2)} "
            f"| {_cell(e, 'collisions', 2)} | {_cell(e, 'collisions_close', 3)} "
            f"| {_cell(e, 'wall_collisions', 2)} "
            f"| {_cell(e, 'target', 1, percent=True)} | {_cell(e, 'pace', 2)} | {e['n']} "
            f"| {_fmt(e.get('seconds'), 1)} |"
        )
    return "\n".join(lines)


def format_disturbance(methods: dict) -> str:
    """What each row's robot cost the people near it (reactive crowd): mean [95 % CI] of the
    extra path and the delay summed over the people near it, and how many they were; empty
    when no row has the figures (replay)."""
    rows = {k: e["disturbance"] for k, e in methods.items() if e.get("disturbance")}
    if not rows:
        return ""
    lines = [
        "| method | extra path of the people near (m) | their delay (s) | people near | n |",
        "|---|---|---|---|---|",
    ]
    for key, d in rows.items():
        lines.append(
            f"| `{key}` | {_cell(d, 'extra_path_m', 2)} | {_cell(d, 'delay_s', 2)} "
            f"| {_cell(d, 'near_people', 1)} | {d['n']} |"
        )
    return "\n".join(lines)


def format_paper_comparison(results: dict, *, reference: str = "deepmotion_lstm") -> str:
    """Our means next to the paper's Table I, and each row's ratio to ``reference``.

    The paper's absolute figures are on another scale (its simulator is unpublished), so the
    comparable quantities are the ratios between rows (e.g. GRP / DeepMoTIon LSTM).
    """
    ours = results["methods"]
    lines = [
        f"| method | SPD ours / paper | DTW ours / paper | Collisions ours / paper | Target ours / paper "
        f"| SPD ÷ `{reference}` ours / paper | DTW ÷ `{reference}` ours / paper "
        f"| Collisions ÷ `{reference}` ours / paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    ref_ours, ref_paper = ours.get(reference, {}), PAPER_TABLE.get(reference, {})

    def ratio(a: dict, b: dict, metric: str) -> str:
        x, y = a.get(metric), b.get(metric)
        if x is None or y is None or y == 0:
            return "–"
        return f"{x / y:.3g}"

    for key in sorted(set(ours) | set(PAPER_TABLE), key=row_rank):
        o, p = ours.get(key, {}), PAPER_TABLE.get(key, {})
        if not o:
            continue

        def pair(metric: str, digits: int, percent: bool = False, o=o, p=p) -> str:
            s = 100.0 if percent else 1.0
            a = o.get(metric)
            b = p.get(metric)
            left = _fmt(None if a is None else a * s, digits)
            right = _fmt(None if b is None else b * s, digits)
            return f"{left} / {right}" + (" %" if percent else "")

        lines.append(
            f"| `{key}` | {pair('spd', 1)} | {pair('dtw', 1)} | {pair('collisions', 2)} "
            f"| {pair('target', 0, True)} | {ratio(o, ref_ours, 'spd')} / {ratio(p, ref_paper, 'spd')} "
            f"| {ratio(o, ref_ours, 'dtw')} / {ratio(p, ref_paper, 'dtw')} "
            f"| {ratio(o, ref_ours, 'collisions')} / {ratio(p, ref_paper, 'collisions')} |"
        )
    return "\n".join(lines)


def _paired_cell(entry: dict, metric: str, digits: int) -> str:
    """``mean [low, high]`` of a row's paired difference to straight_line, or –."""
    paired = entry.get("vs_straight_line")
    if not paired or paired.get(metric) is None:
        return "–"
    lo, hi = paired.get("ci95", {}).get(metric) or [None, None]
    return f"{_fmt(paired[metric], digits)} [{_fmt(lo, digits)}, {_fmt(hi, digits)}]"


def format_floors(results: dict) -> str:
    """Each row's SPD and DTW relative to the ``straight_line`` floor (below 1 beats it) and
    its paired difference to it on the same episodes (an interval below 0 beats it reliably)."""
    floor = results["methods"].get("straight_line") or {}
    if not floor and not any("vs_straight_line" in e for e in results["methods"].values()):
        return ""
    lines = [
        "| method | SPD ÷ straight_line | DTW ÷ straight_line | SPD - straight_line (m²) "
        "| DTW - straight_line (m) |",
        "|---|---|---|---|---|",
    ]
    for key, e in results["methods"].items():
        cells = []
        for metric in ("spd", "dtw"):
            x, y = e.get(metric), floor.get(metric)
            cells.append("–" if x is None or not y else f"{x / y:.3g}")
        lines.append(
            f"| `{key}` | {cells[0]} | {cells[1]} | {_paired_cell(e, 'spd', 1)} "
            f"| {_paired_cell(e, 'dtw', 2)} |"
        )
    return "\n".join(lines)


def format_interaction(results: dict) -> str:
    """Each row on the interaction subset: n, SPD, DTW, both collision counts, and the paired
    differences to straight_line on the same subset; empty if no row has the subset."""
    rows = {k: e["interaction"] for k, e in results["methods"].items() if e.get("interaction")}
    if not rows:
        return ""
    lines = [
        "| method | n | SPD (m²) | DTW (m) | Collisions | Collisions (0.2 m) "
        "| SPD - straight_line (m²) | DTW - straight_line (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, sub in rows.items():
        if not sub.get("n"):
            lines.append(f"| `{key}` | 0 | – | – | – | – | – | – |")
            continue
        lines.append(
            f"| `{key}` | {sub['n']} | {_cell(sub, 'spd', 1)} | {_cell(sub, 'dtw', 1)} "
            f"| {_cell(sub, 'collisions', 2)} | {_cell(sub, 'collisions_close', 3)} "
            f"| {_paired_cell(sub, 'spd', 1)} | {_paired_cell(sub, 'dtw', 2)} |"
        )
    return "\n".join(lines)


DISTURBANCE_TEXT = (
    "Per episode, the people who came within 2 m (centre distance) of the robot, each compared "
    "with themselves in the same crowd simulated without the robot, from entering to leaving: "
    "the metres they walked more and the seconds they took longer, summed over them; means "
    "over the episodes with 95 % bootstrap intervals."
)


def format_markdown(results: dict, *, title: str, paper: bool = False) -> str:
    """The whole ``results.md``: our table, the floors, and (``paper=True``) Table I beside it."""
    cfg = results.get("config", {})
    parts = [
        f"# {title}",
        "",
        "Means over the test people with 95 % bootstrap intervals. " + METRIC_TEXT,
        "",
        format_table(results),
        "",
    ]
    floors = format_floors(results)
    if floors:
        parts += [
            "## Against the straight-line floor",
            "",
            "Ratios of the means, and the paired differences: per episode, the row's value minus "
            "straight_line's on the same person, mean and 95 % paired bootstrap interval (an "
            "interval below 0: reliably better than walking straight at the goal).",
            "",
            floors,
            "",
        ]
        if "| –" in floors:
            parts += [f"{NO_FLOOR_TEXT} {NO_PAIRED_TEXT}", ""]
    interaction = format_interaction(results)
    if interaction:
        within = next(
            (
                e["interaction"].get("within_m")
                for e in results["methods"].values()
                if e.get("interaction")
            ),
            None,
        )
        parts += [
            "## Interaction subset",
            "",
            f"The episodes whose recorded person came within {_fmt(within, 1)} m (centre distance) "
            "of somebody else: the same people for every row. Means with 95 % bootstrap "
            "intervals; the differences to straight_line are paired, on the same subset.",
            "",
            interaction,
            "",
        ]
    disturbance = format_disturbance(results["methods"])
    if disturbance:
        parts += [
            "## What the robot costs the people near it",
            "",
            DISTURBANCE_TEXT,
            "",
            disturbance,
            "",
        ]
    for crowd in SIMULATED_CROWDS:
        if crowd in results:
            parts += _crowd_section(crowd, {"methods": results[crowd]["methods"]})
    if paper:
        parts += [
            "## Next to the paper's Table I (ETH BIWI, 30 m LiDAR)",
            "",
            "The paper's simulator is unpublished and its absolute figures are on another scale; "
            "compare the ratios between rows (right-hand columns).",
            "",
            format_paper_comparison(results),
            "",
        ]
    if cfg:
        parts += ["## Configuration", "", "```json", json.dumps(cfg, indent=2), "```", ""]
    return "\n".join(parts)


def _crowd_section(crowd: str, extra: dict) -> list[str]:
    """results.md's section of a further crowd's table (:data:`CROWD_SECTIONS`)."""
    title, text = CROWD_SECTIONS[crowd]
    what = "reactive" if crowd == REACTIVE else crowd
    parts = [f"## {title}", "", text, "", format_table(extra), ""]
    floors = format_floors(extra)
    if floors:
        parts += [f"### Against the straight-line floor ({what})", "", floors, ""]
    disturbance = format_disturbance(extra["methods"])
    if disturbance:
        parts += ["### What the robot costs the people near it", "", DISTURBANCE_TEXT, ""]
        parts += [disturbance, ""]
    return parts


def write_results(
    out_dir: str | Path, results: dict, *, title: str = "Results", paper: bool = False
) -> tuple[Path, Path]:
    """Write ``results.json`` and ``results.md`` into ``out_dir`` atomically; return both paths."""
    out_dir = Path(out_dir)
    validate_results(results, source=str(out_dir / "results.json"))
    js = write_json(out_dir / "results.json", results)
    md = write_atomic(out_dir / "results.md", format_markdown(results, title=title, paper=paper))
    return js, md


def episode_rows(records: list, interaction: set | None = None) -> list[dict]:
    """Per-episode figures of a method (for ``episodes.json``): who, how it ended, the metrics,
    and (given the interaction subset's ``(scene, person)`` pairs) whether it belongs to it."""
    from deepmotion.evaluation.metrics import dtw, pace_ratio, proximity_m, spd

    rows = []
    for r in records:
        prox = proximity_m(r)
        rows.append(
            {
                "scene": r.scene,
                "person_id": r.person_id,
                "end": r.end,
                "steps": r.steps,
                "pace": pace_ratio(r),
                "spd": spd(r.path_xy_m, r.human_xy_m),
                "dtw": dtw(r.path_xy_m, r.human_xy_m),
                "proximity": prox if math.isfinite(prox) else None,
                "collisions": r.contacts,
                "collisions_close": r.close_contacts,
                "wall_collisions": r.wall_contacts,
                "disturbance": None
                if r.disturbance is None
                else {
                    "extra_path_m": r.disturbance.extra_path_m,
                    "delay_s": r.disturbance.delay_s,
                    "near_people": r.disturbance.near_people,
                },
            }
        )
        if interaction is not None:
            rows[-1]["interaction"] = (r.scene, int(r.person_id)) in interaction
    return rows


def write_episodes(
    out_dir: str | Path,
    records_by_method: Mapping[str, list],
    interaction: set | None = None,
    *,
    name: str = "episodes.json",
) -> Path:
    """``episodes.json`` (or ``name``): ``{method: [per-episode row, ...]}`` next to
    results.json (each row flagged ``interaction`` when the subset is given)."""
    return write_json(
        Path(out_dir) / name,
        {key: episode_rows(list(recs), interaction) for key, recs in records_by_method.items()},
    )

"""One colour and dash per method, everywhere: keyed by the method's name (not a row's place),
human_replay black, a variant a lighter shade of its method with its own dash, no two known
methods alike, an unknown method a stable spare colour; the PNG legends show what is drawn."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.colors
import matplotlib.figure
import numpy as np
import pytest

from deepmotion.evaluation.baselines import make_baseline
from deepmotion.evaluation.results import ROW_ORDER
from deepmotion.evaluation.runner import run_episodes
from deepmotion.report.figures import plot_paths, plot_training_curves
from deepmotion.report.html_data import report_data
from deepmotion.report.palette import MARKS, METHOD_STYLES, SPARE_COLOURS, style
from deepmotion.report.render import EpisodeCanvas
from deepmotion.simulator.config import SimConfig
from tests.report.small_run import SmallRun, small_run

VARIANTS = ("6m", "blind", "nodetour", "onnx", "3.5m")


def luminance(hex_colour: str) -> float:
    r, g, b = matplotlib.colors.to_rgb(hex_colour)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


@pytest.fixture(scope="module")
def run(synthetic_scene, tmp_path_factory: pytest.TempPathFactory) -> SmallRun:
    return small_run(synthetic_scene, tmp_path_factory.mktemp("palette") / "out")


def test_every_known_method_of_the_table_has_its_own_style() -> None:
    assert set(ROW_ORDER) <= set(METHOD_STYLES)
    colours = [style(m).colour.upper() for m in ROW_ORDER]
    assert len(set(colours)) == len(colours)  # no two known methods share a colour
    dashes = [style(m).dashes for m in ROW_ORDER]
    assert len(set(dashes)) == len(dashes)  # nor a dash pattern
    marks = {MARKS[k].upper() for k in ("start", "goal", "crowd")}
    assert not marks & set(colours)  # start, goal and crowd: colours no method uses


def test_human_replay_is_black() -> None:
    assert style("human_replay").colour == "#000000"


@pytest.mark.parametrize("method", [m for m in ROW_ORDER if m != "human_replay"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_a_variant_is_a_lighter_shade_of_its_method_with_its_own_dash(method, variant) -> None:
    parent, child = style(method), style(f"{method}@{variant}")
    assert luminance(child.colour) > luminance(parent.colour) + 0.05
    # the same hue: the lighter shade is the parent's colour mixed with some white
    p = np.array(matplotlib.colors.to_rgb(parent.colour))
    c = np.array(matplotlib.colors.to_rgb(child.colour))
    widest = int(np.argmax(1 - p))
    share = (c[widest] - p[widest]) / (1 - p[widest])
    assert 0.2 < share < 0.8
    assert np.abs(p + share * (1 - p) - c).max() <= 2 / 255
    assert child.dashes != parent.dashes
    known = {style(m).colour for m in ROW_ORDER}
    assert child.colour not in known


def test_an_unknown_method_gets_a_stable_spare_colour() -> None:
    known = {style(m).colour for m in ROW_ORDER}
    for name in ("my_planner", "first", "second", "rl_agent", "x"):
        a = style(name)
        assert a == style(name)  # stable (a CRC of the name, not Python's salted hash)
        assert a.colour in SPARE_COLOURS and a.colour not in known
    # the same on every machine and every run (pinned)
    assert style("my_planner").to_json() == {"colour": "#44AA99", "dash": [8.0, 2.0, 2.0, 2.0]}


def test_a_method_keeps_its_colour_in_two_reports_of_other_row_orders(
    run: SmallRun, synthetic_scene
) -> None:
    rows = json.loads((run.out / "episodes.json").read_text())

    def styles(order: list[str]) -> dict:
        records = {k: run.records[k] for k in order}
        data = report_data(
            run.results,
            records,
            {k: rows[k] for k in order},
            [synthetic_scene],
            run.sims,
            title="t",
            ray_budget_bytes=0,
        )
        assert data["methods"] == order
        return data["styles"]

    keys = list(run.records)
    first, second = styles(keys), styles(keys[::-1])
    assert first == second
    for key in keys:
        assert first[key] == style(key).to_json()


def lines_by_label(fig: matplotlib.figure.Figure) -> dict[str, list]:
    out: dict[str, list] = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            out.setdefault(line.get_label(), []).append(line)
    return out


def same_look(a, b) -> bool:
    colour = matplotlib.colors.to_hex(a.get_color()) == matplotlib.colors.to_hex(b.get_color())
    pattern = a._unscaled_dash_pattern == b._unscaled_dash_pattern  # (offset, on-off lengths)
    return colour and pattern and a.get_linestyle() == b.get_linestyle()


def test_the_path_figures_legend_shows_what_is_drawn(
    saved_figures, synthetic_scene, tmp_path: Path
) -> None:
    ids = synthetic_scene.people[:2]
    records = {
        key: run_episodes(make_baseline(key.split("@")[0]), synthetic_scene, ids)
        for key in ("sfm", "dwa", "sfm@6m")
    }
    people = [(synthetic_scene.name, p) for p in ids]
    plot_paths({synthetic_scene.name: synthetic_scene}, records, people, tmp_path / "p.png")
    (fig,) = saved_figures
    (legend,) = fig.legends
    drawn = lines_by_label(fig)
    labels = [t.get_text() for t in legend.get_texts()]
    for handle, label in zip(legend.legend_handles, labels, strict=True):
        if label in records:
            assert matplotlib.colors.to_hex(handle.get_color()) == style(label).colour.lower()
            assert all(same_look(handle, line) for line in drawn[label]), label
    assert {"sfm", "dwa", "sfm@6m", "start", "goal"} <= set(labels)


def test_the_training_curves_legend_shows_what_is_drawn(saved_figures, tmp_path: Path) -> None:
    runs = {}
    for key, losses in (("deepmotion_lstm", [3.0]), ("grp", [4.0])):
        runs[key] = tmp_path / f"{key}.json"
        runs[key].write_text(json.dumps({"train_loss": losses}))
    plot_training_curves(runs, tmp_path / "c.png")
    (fig,) = saved_figures
    (ax,) = fig.axes
    legend = ax.get_legend()
    drawn = lines_by_label(fig)
    for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
        key = text.get_text()
        assert matplotlib.colors.to_hex(handle.get_color()) == style(key).colour.lower()
        assert all(same_look(handle, line) for line in drawn[key])
    # One epoch: whole-epoch ticks only, and the axis names no row it does not draw.
    assert [t for t in ax.get_xticks() if 0.5 <= t <= 1.5] == [1.0]
    assert ax.get_xlabel() == "epoch"


def test_the_gif_frame_draws_the_method_in_its_colour_with_the_legend_off_the_map(
    synthetic_scene,
) -> None:
    track = synthetic_scene.track(synthetic_scene.people[0])
    canvas = EpisodeCanvas(
        synthetic_scene,
        goal_xy_m=track.goal_xy_m,
        human_xy_m=track.xy_m,
        config=SimConfig(),
        method="grp",
    )
    (legend,) = canvas.figure.legends
    texts = [t.get_text() for t in legend.get_texts()]
    handles = dict(zip(texts, legend.legend_handles, strict=True))
    assert matplotlib.colors.to_hex(handles["grp"].get_color()) == style("grp").colour.lower()
    assert matplotlib.colors.to_hex(canvas.path.get_color()) == style("grp").colour.lower()
    canvas.canvas.draw()
    renderer = canvas.canvas.get_renderer()
    box, map_box = legend.get_window_extent(renderer), canvas.ax.get_window_extent(renderer)
    assert box.x0 >= map_box.x1  # the legend is beside the map, not over it
    frame = canvas.figure.get_window_extent(renderer)
    label = canvas.ax.xaxis.label.get_window_extent(renderer)
    assert label.y0 >= frame.y0 and label.x1 <= frame.x1  # "x (m)" inside the frame

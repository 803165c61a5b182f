"""Animations of one episode: the map, the people, the robot's LiDAR rays, its goal and the
replaced person's real path, drawn with matplotlib (Agg) and written as a GIF with Pillow.

In a reactive crowd (``SimConfig(crowd="reactive")``) the people drawn are the simulated ones,
and the same people's recorded positions at that frame are drawn beside them as hollow rings,
so that one sees who made way and how far.

A GIF of an episode of ``T`` steps has ``T + 1`` frames: the starting state, then one frame
after every step. Every frame is shown for ``scene.dt_s`` (0.4 s) unless ``fps`` is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_with
from deepmotion.simulator.accounting import EpisodeRecord
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.lidar import beam_directions
from deepmotion.simulator.policy import Observation, Policy
from deepmotion.simulator.replay import ReplayBatch

# The longest episode rendered (steps): every frame stays in memory until the GIF is written
# (about 0.25 MB each); 1,001 frames play for 6.7 minutes at 2.5 frames per second.
MAX_RENDER_STEPS = 1000


def check_render_steps(max_steps: int) -> None:
    """A one-line error for an episode step limit a GIF cannot hold (before any work)."""
    if not 1 <= max_steps <= MAX_RENDER_STEPS:
        raise DeepMotionError(
            f"--max-steps must be in [1, {MAX_RENDER_STEPS:,}] for an animation (every frame is "
            f"kept in memory until the GIF is written), got {max_steps:,}; evaluate longer "
            "episodes with deepmotion evaluate"
        )


@dataclass(frozen=True)
class Snapshot:
    """What one frame shows (world metres): robot, its scan, the people present, its path."""

    step: int
    robot_xy_m: np.ndarray  # (2,)
    scan_m: np.ndarray  # (n_beams,), current scan
    people_xy_m: np.ndarray  # (P, 2), present people only
    path_xy_m: np.ndarray  # (t + 1, 2), the robot's path so far
    # (R, 2): the recorded positions of the others at this frame (reactive crowd), else (0, 2).
    recorded_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def snapshot(
    obs: Observation,
    path_xy_m: np.ndarray,
    n_beams: int,
    index: int = 0,
    *,
    recorded_frame: int | None = None,
) -> Snapshot:
    """The ``index``-th robot of a simulator observation as a :class:`Snapshot`; with
    ``recorded_frame``, the others' recorded positions at that frame too (reactive crowd)."""
    present = obs.people_present[index]
    recorded = np.zeros((0, 2))
    if recorded_frame is not None:
        ids, xy = obs.scene.positions_at(int(recorded_frame))
        recorded = xy[ids != obs.person_ids[index]]
    return Snapshot(
        step=int(obs.step),
        robot_xy_m=obs.robot_xy_m[index].copy(),
        scan_m=obs.state[index, 1, :n_beams].astype(np.float64),
        people_xy_m=obs.people_xy_m[index][present].copy(),
        path_xy_m=np.asarray(path_xy_m, dtype=np.float64).copy(),
        recorded_xy_m=recorded,
    )


def obstacle_raster(scene: Scene, lo_m: np.ndarray, hi_m: np.ndarray, cell_m: float) -> np.ndarray:
    """Occupancy (rows, cols) of a world-aligned grid of ``cell_m`` cells; row 0 is ``lo_m[1]``."""
    xs = np.arange(lo_m[0], hi_m[0], cell_m) + cell_m / 2
    ys = np.arange(lo_m[1], hi_m[1], cell_m) + cell_m / 2
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    return scene.obstacle_map.is_occupied(grid)


class EpisodeCanvas:
    """A reusable figure for one episode; :meth:`draw` returns an RGB frame (H, W, 3) uint8.

    ``ray_step`` draws every ``ray_step``-th beam (1 = all 360); beams that hit nothing (at
    the range) are drawn fainter.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        goal_xy_m: np.ndarray,
        human_xy_m: np.ndarray,
        config: SimConfig,
        title: str = "",
        size_in: tuple[float, float] = (6.4, 4.8),
        dpi: int = 80,
        ray_step: int = 2,
    ):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure

        self.config = config
        self.title = title
        self.dt_s = scene.dt_s
        self.ray_step = max(int(ray_step), 1)
        self.directions = beam_directions(config.n_beams)[:: self.ray_step]
        self.figure = Figure(figsize=size_in, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        ax = self.figure.add_axes((0.06, 0.06, 0.92, 0.86))
        self.ax = ax
        lo, hi = scene.world_bounds_m()  # the map's footprint, or the tracks' box without one
        pts = np.vstack([human_xy_m, goal_xy_m[None, :]])
        lo = np.minimum(lo, pts.min(axis=0) - 1.0)
        hi = np.maximum(hi, pts.max(axis=0) + 1.0)
        cell_m = max(float(np.max(hi - lo)) / 400.0, 0.02)
        occ = obstacle_raster(scene, lo, hi, cell_m)
        ax.imshow(
            occ,
            origin="lower",
            extent=(lo[0], lo[0] + occ.shape[1] * cell_m, lo[1], lo[1] + occ.shape[0] * cell_m),
            cmap="Greys",
            vmin=0,
            vmax=1.6,
            interpolation="nearest",
        )
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        self.home_m = (np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        ax.plot(*human_xy_m.T, "--", color="tab:green", lw=1.2, label="real person")
        ax.plot(*goal_xy_m, marker="*", color="tab:green", ms=14, ls="none", label="goal")
        self.rays_hit = LineCollection([], colors="tab:orange", linewidths=0.5, alpha=0.6)
        self.rays_free = LineCollection([], colors="tab:orange", linewidths=0.3, alpha=0.15)
        ax.add_collection(self.rays_free)
        ax.add_collection(self.rays_hit)
        people = "people (simulated)" if config.crowd == "reactive" else "people"
        (self.people,) = ax.plot([], [], "o", color="tab:blue", ms=6, ls="none", label=people)
        (self.recorded,) = ax.plot(
            [], [], "o", mfc="none", mec="tab:blue", alpha=0.45, ms=6, ls="none"
        )
        if config.crowd == "reactive":
            self.recorded.set_label("people (recorded)")
        (self.path,) = ax.plot([], [], "-", color="tab:red", lw=1.5, label="robot")
        (self.robot,) = ax.plot([], [], "o", color="tab:red", ms=8, ls="none")
        self.text = ax.set_title("", fontsize=9)
        ax.legend(loc="upper right", fontsize=6, framealpha=0.7)

    def view_m(self, robot_xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The shown world box (lower, upper corners, m): the map's extent while the robot is in
        it, else a box of the same size centred on the robot (the view follows it)."""
        lo, hi = self.home_m
        xy = np.asarray(robot_xy_m, dtype=np.float64)
        if np.all(xy >= lo) and np.all(xy <= hi):
            return lo, hi
        half = (hi - lo) / 2
        return xy - half, xy + half

    def draw(self, snap: Snapshot) -> np.ndarray:
        scan = snap.scan_m[:: self.ray_step]
        ends = snap.robot_xy_m + scan[:, None] * self.directions
        starts = np.broadcast_to(snap.robot_xy_m, ends.shape)
        segments = np.stack([starts, ends], axis=1)
        hit = scan < self.config.lidar_range_m - 1e-6
        self.rays_hit.set_segments(list(segments[hit]))
        self.rays_free.set_segments(list(segments[~hit]))
        self.people.set_data(snap.people_xy_m[:, 0], snap.people_xy_m[:, 1])
        self.recorded.set_data(snap.recorded_xy_m[:, 0], snap.recorded_xy_m[:, 1])
        self.path.set_data(snap.path_xy_m[:, 0], snap.path_xy_m[:, 1])
        self.robot.set_data([snap.robot_xy_m[0]], [snap.robot_xy_m[1]])
        lo, hi = self.view_m(snap.robot_xy_m)
        self.ax.set_xlim(lo[0], hi[0])
        self.ax.set_ylim(lo[1], hi[1])
        head = f"{self.title}  " if self.title else ""
        away = "" if lo is self.home_m[0] else "  (view follows the robot off the map)"
        self.text.set_text(f"{head}step {snap.step}  t = {snap.step * self.dt_s:.1f} s{away}")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def run_recorded_episode(
    policy: Policy, scene: Scene, person_id: int, config: SimConfig | None = None
) -> tuple[EpisodeRecord, list[Snapshot]]:
    """Run one closed-loop episode and keep a :class:`Snapshot` of every state (steps + 1)."""
    config = config or SimConfig()
    batch = ReplayBatch(scene, [int(person_id)], config)
    reactive = config.crowd == "reactive"
    policy.reset(1)
    obs = batch.reset()
    path = [obs.robot_xy_m[0].copy()]

    def snap() -> Snapshot:
        frame = int(batch.frames()[0]) if reactive else None
        return snapshot(obs, np.array(path), config.n_beams, recorded_frame=frame)

    snaps = [snap()]
    while not batch.done:
        obs = batch.step(policy.act(obs))
        path.append(obs.robot_xy_m[0].copy())
        snaps.append(snap())
    return batch.records()[0], snaps


# The frame rates a GIF can show: frames last whole hundredths of a second and browsers show
# frames shorter than 20 ms at 100 ms, so 50 frames per second at most; 0.1 (10 s a frame) at
# least.
MIN_FPS, MAX_FPS = 0.1, 50.0


def check_fps(fps: float | None) -> float | None:
    """``fps`` (None: the default) if it is a number in [:data:`MIN_FPS`, :data:`MAX_FPS`];
    else a DeepMotionError."""
    if fps is None:
        return None
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not MIN_FPS <= fps <= MAX_FPS:
        raise DeepMotionError(
            f"--fps must be a number from {MIN_FPS:g} to {MAX_FPS:g} frames per second (a GIF "
            f"shows at most {MAX_FPS:g}; default 2.5, real time), got {fps}"
        )
    return float(fps)


def write_gif(path: str | Path, frames: list, *, fps: float) -> Path:
    """Write frames (RGB arrays or palette images) as a looping GIF at ``fps`` frames per
    second (:func:`check_fps`), atomically."""

    check_fps(fps)
    if not frames:
        raise DeepMotionError("no frames to write", file=path)
    images = [f if not isinstance(f, np.ndarray) else _palette(f) for f in frames]
    duration_ms = max(int(round(1000.0 / fps)), 20)

    def writer(fh) -> None:
        images[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=duration_ms,
            loop=0,
            disposal=1,
            optimize=False,
        )

    return write_with(path, writer)


def render_episode(
    policy: Policy,
    scene: Scene,
    person_id: int,
    out_path: str | Path,
    *,
    config: SimConfig | None = None,
    fps: float | None = None,
    ray_step: int = 2,
) -> tuple[EpisodeRecord, int]:
    """Run ``policy`` on one episode and write its animation; returns (record, frame count).

    The frame count is ``record.steps + 1``. ``fps`` defaults to the dataset's rate,
    ``1 / scene.dt_s`` (2.5 frames per second, real time); given, it must be in
    [:data:`MIN_FPS`, :data:`MAX_FPS`] (checked before the episode runs).
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".gif":
        raise DeepMotionError(
            "the animation is written as a GIF; give a path ending in .gif", file=out_path
        )
    check_fps(fps)
    config = config or SimConfig()
    check_render_steps(config.max_steps)
    record, snaps = run_recorded_episode(policy, scene, person_id, config)
    canvas = EpisodeCanvas(
        scene,
        goal_xy_m=record.human_xy_m[-1],
        human_xy_m=record.human_xy_m,
        config=config,
        title=f"{getattr(policy, 'name', 'policy')} | {scene.name} person {person_id}",
        ray_step=ray_step,
    )
    frames = [_palette(canvas.draw(s)) for s in snaps]  # a third of an RGB frame's memory
    write_gif(out_path, frames, fps=fps or 1.0 / scene.dt_s)
    return record, len(frames)


def _palette(frame: np.ndarray):
    """An RGB frame as the palette image the GIF stores."""
    from PIL import Image

    return Image.fromarray(frame).convert("P", palette=Image.Palette.ADAPTIVE)

"""Big scenes: the frame table is bounded up front, the neighbours of ``data check`` come
from a spatial index (the same people as the pairwise distances), and the vectorised reading
of four-column files gives the same tables and the same errors as reading line by line."""

from __future__ import annotations

import random
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.data import four_column
from deepmotion.data.check import people_near_others
from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.parsing import read_text
from deepmotion.data.scene import MAX_FRAME_TABLE_CELLS, Scene, Track

SRC = str(Path(four_column.__file__).parents[2])


def _run_capped(code: str, limit_gb: float) -> subprocess.CompletedProcess:
    """``code`` in a new interpreter whose address space is capped at ``limit_gb``."""
    prelude = textwrap.dedent(
        f"""
        import resource, sys
        sys.path.insert(0, {SRC!r})
        import numpy, scipy.spatial  # (their libraries mapped before the cap)
        cap = int({limit_gb} * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        """
    )
    return subprocess.run(
        [sys.executable, "-c", prelude + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.slow
def test_a_frame_table_too_big_is_refused_up_front_in_one_line(tmp_path: Path) -> None:
    # The reporter's shape: one person over 400,000 frames, 5,000 people at two frames (a
    # padded table of 2e9 cells, 80 GB); refused before anything of that size is allocated.
    path = tmp_path / "long.txt"
    lines = [f"{10 * f} 0 {f * 1e-4:.4f} 1\n" for f in range(400_000)]
    lines += [f"{f} {p} {p * 0.01:.2f} {f * 0.05:.2f}\n" for p in range(1, 5001) for f in (0, 10)]
    path.write_text("".join(lines))
    run = _run_capped(
        f"""
        from deepmotion.cli.main import main
        sys.exit(main(["data", "check", {str(path)!r}]))
        """,
        limit_gb=1.5,
    )
    assert run.returncode == 1, run.stderr[-2000:]
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert f"{path}: 400,000 annotated frames and up to 5,001 people in one frame" in run.stderr
    assert f"expected at most {MAX_FRAME_TABLE_CELLS:,}" in run.stderr


def _scene(rows: np.ndarray) -> Scene:
    """A scene of rows ``frame, person, x, y`` (velocities 0)."""
    tracks = {}
    for pid in np.unique(rows[:, 1]).astype(int):
        mine = rows[rows[:, 1] == pid]
        mine = mine[np.argsort(mine[:, 0])]
        tracks[pid] = Track(
            pid, mine[:, 0].astype(np.int64), mine[:, 2:4], np.zeros((len(mine), 2))
        )
    return Scene("s", Path("s.txt"), 0.4, 1, tracks, ObstacleMap.empty())


def _near_by_pairs(scene: Scene, within_m: float) -> set[int]:
    """Every pair of people at every frame (the definition)."""
    found = set()
    table = scene.frame_table
    for ids, xy in zip(table.ids, table.xy_m, strict=True):
        keep = ids >= 0
        ids, xy = ids[keep], xy[keep]
        gap = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        np.fill_diagonal(gap, np.inf)
        found |= {int(p) for p in ids[(gap <= within_m).any(axis=1)]}
    return found


@pytest.mark.parametrize("seed", range(4))
def test_the_spatial_index_finds_the_people_every_pair_finds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 600
    # positions on a 0.5 m grid (many pairs exactly 1 m apart, some at the same point) and
    # random ones, over 30 frames
    grid = rng.integers(0, 12, size=(n, 2)) * 0.5
    free = rng.uniform(0, 6, size=(n, 2))
    xy = np.where(rng.random((n, 1)) < 0.5, grid, free)
    frames = rng.integers(0, 30, n)
    people = rng.permutation(n)  # one annotation per person, some people alone in a frame
    scene = _scene(np.column_stack([frames, people, xy]))
    for within in (0.5, 1.0, 1.5):
        assert people_near_others(scene, within) == _near_by_pairs(scene, within)


@pytest.mark.slow
def test_many_people_in_one_frame_need_no_square_memory() -> None:
    # 20,000 people at two frames: pairwise distances would take 3.2 GB per frame
    run = _run_capped(
        """
        import numpy as np
        from pathlib import Path
        from deepmotion.data.check import people_near_others
        from deepmotion.data.obstacles import ObstacleMap
        from deepmotion.data.scene import Scene, Track
        rng = np.random.default_rng(0)
        xy = rng.uniform(0, 400, size=(20000, 2))
        tracks = {
            p: Track(p, np.array([0, 1]), np.stack([xy[p], xy[p] + 0.1]), np.zeros((2, 2)))
            for p in range(20000)
        }
        scene = Scene("crowd", Path("crowd.txt"), 0.4, 1, tracks, ObstacleMap.empty())
        print(len(people_near_others(scene)))
        """,
        limit_gb=1.5,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert 0 < int(run.stdout) < 20000


def test_the_real_scenes_keep_their_people_near_others(ewap_root: Path) -> None:
    for name, expected in (("seq_eth", 260), ("seq_hotel", 252)):
        scene = load_scene(ewap_root / name)
        assert people_near_others(scene) == _near_by_pairs(scene, 1.0)
        assert len(people_near_others(scene)) == expected


def test_students001_keeps_its_people_near_others_and_its_table(ucy_root: Path) -> None:
    path = ucy_root / "students001.txt"
    scene = load_scene(path)
    assert people_near_others(scene) == _near_by_pairs(scene, 1.0)
    assert len(people_near_others(scene)) == 400
    fast = four_column.read_four_column_lines(path)
    slow = four_column._read_line_by_line(path, read_text(path).splitlines())
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------- the vectorised reading

VALID = [
    "0 1 0 0\n10 1 1 0\n",
    "0\t1\t1.5\t-2.25\n10\t1\t2.\t.5\n\n\n20 1 +3 -0\n",
    "  0 1 0 0  \n\t\n10 1 1e-3 7.8e+02\n20 1 1E2 -.5e1",
    "0,1,0.25,0\n10, 1 ,1,0\n",
    "0 1 0 0\r\n10 1 1 0\r\n",
    "0 1 0 0\r10 1 1 0\r\r20 1 2 0",
    "10.0 1.0 11.4282554527 3.22190729613\n20.0 1.0 0.1234567890123456789 1e-400\n",
    "0 1 99999.999999999999 -100000\n10 1 123456789012345 1234567890123456\n",
    "0 2 0 0\n0 1 5 5\n10 2 1 0\n10 1 5 6\n",
    "# not a comment line, but: \n",  # line by line: refused, the same error
]
INVALID = [
    "0 1 0 0\n10 1 1\n",
    "0 1 0 0\n10 1 1 0 0\n",
    "0 1 0 0\n10 1.5 1 0\n",
    "0 1 0 0\n10 -1 1 0\n",
    "0 1 0 0\n10 1 1e400 0\n",
    "0 1 0 0\n10 1 nan 0\n",
    "0 1 0 0\n10 1 1e 0\n",
    "0 1 0 0\n10 1 1.2.3 0\n",
    "0 1 0 0\n10 1 -+1 0\n",
    "0 1 0 0\n10 1 1_0 0\n",
    "0 1 0 0\n10 1 0x10 0\n",
    "0 1 0 0\n10 1 100001 0\n",
    "0 1 0 0\n10 1 1 0\n0 1 2 2\n",
    "0 1 0 0\n10 1 1 0\n,,\n",
    "0 1 0 0\n10 1 1 0\n20 1 \u00e9 0\n",
    "0 1 0 0\n3e9 1 1 0\n",
    "0 1 0 0\n10 1 1 0\n10 1 1 0\n20 1 x 0\n",
    "0 1 0 0\n\x0c10 1 1 0\n10 1 1 0\n",
    "\n\n  \n",
    "",
]


def _both(path: Path) -> tuple[object, object]:
    """What the vectorised and the line-by-line readings give: tables and lines, or errors."""
    out = []
    for read in (
        four_column.read_four_column_lines,
        lambda p: four_column._read_line_by_line(p, read_text(p).splitlines()),
    ):
        try:
            out.append(read(path))
        except DeepMotionError as err:
            out.append(str(err))
    return out[0], out[1]


@pytest.mark.parametrize("block_chars", [1, 7, 1 << 20])
@pytest.mark.parametrize("text", VALID + INVALID)
@pytest.mark.slow
def test_the_vectorised_reading_gives_what_reading_line_by_line_gives(
    tmp_path: Path, monkeypatch, text: str, block_chars: int
) -> None:
    monkeypatch.setattr(four_column, "_BLOCK_CHARS", block_chars)
    path = tmp_path / "scene.txt"
    path.write_bytes(text.encode())
    fast, slow = _both(path)
    if isinstance(slow, str):
        assert fast == slow
    else:
        assert not isinstance(fast, str), fast
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_array_equal(a, b)


def test_numbers_read_in_blocks_are_the_floats_python_reads(tmp_path: Path) -> None:
    rnd = random.Random(0)
    tokens = []
    for _ in range(20000):
        kind = rnd.randrange(5)
        value = rnd.uniform(-1e5, 1e5)
        if kind == 0:
            tokens.append(repr(value))  # up to 17 digits
        elif kind == 1:
            tokens.append(f"{value:.{rnd.randrange(0, 12)}f}")
        elif kind == 2:
            tokens.append(f"{value:.{rnd.randrange(1, 16)}e}")
        elif kind == 3:
            tokens.append(
                str(rnd.randrange(0, 10**5)) + "." + str(rnd.randrange(10 ** rnd.randrange(1, 14)))
            )
        else:
            tokens.append(rnd.choice(["+", "-", ""]) + "." + str(rnd.randrange(10**14)))
    rows = [f"{i} 1 {tokens[i]} 0" for i in range(len(tokens))]
    path = tmp_path / "numbers.txt"
    path.write_text("\n".join(rows))
    table, _ = four_column.read_four_column_lines(path)
    expected = np.array([float(t) for t in tokens])
    np.testing.assert_array_equal(table[:, 2], expected)
    assert np.array_equal(np.signbit(table[:, 2]), np.signbit(expected))

"""Shared fixtures: a synthetic scene (no data needed), the real ETH sequences (through
``DEEPMOTION_DATA``) and the two UCY scenes (through ``DEEPMOTION_UCY_DATA``), if given."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

from deepmotion.data.scene import Scene, load_scene
from deepmotion.data.synthetic import write_synthetic_scene


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    """One torch thread: CI has 2 cores, and the tests' small tensors gain nothing from more."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def synthetic_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_scene(tmp_path_factory.mktemp("synthetic") / "synthetic", seed=0)


@pytest.fixture(scope="session")
def synthetic_scene(synthetic_dir: Path) -> Scene:
    return load_scene(synthetic_dir)


def _ewap_root() -> Path | None:
    root = os.environ.get("DEEPMOTION_DATA")
    if root and (Path(root) / "seq_eth" / "obsmat.txt").is_file():
        return Path(root)
    return None


@pytest.fixture(scope="session")
def ewap_root() -> Path:
    root = _ewap_root()
    if root is None:
        pytest.skip("DEEPMOTION_DATA does not point at the ETH BIWI sequences")
    return root


@pytest.fixture(scope="session")
def seq_eth(ewap_root: Path) -> Scene:
    return load_scene(ewap_root / "seq_eth")


@pytest.fixture(scope="session")
def seq_hotel(ewap_root: Path) -> Scene:
    return load_scene(ewap_root / "seq_hotel")


def _ucy_root() -> Path | None:
    root = os.environ.get("DEEPMOTION_UCY_DATA")
    if root and (Path(root) / "zara01" / "obsmat.txt").is_file():
        return Path(root)
    return None


@pytest.fixture(scope="session")
def ucy_root() -> Path:
    root = _ucy_root()
    if root is None:
        pytest.skip(
            "DEEPMOTION_UCY_DATA does not point at the UCY scenes (zara01/, students001.txt)"
        )
    return root


@pytest.fixture(scope="session")
def zara01(ucy_root: Path) -> Scene:
    return load_scene(ucy_root / "zara01")


@pytest.fixture(scope="session")
def students001(ucy_root: Path) -> Scene:
    return load_scene(ucy_root / "students001.txt")

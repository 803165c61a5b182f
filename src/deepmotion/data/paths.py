"""Where the data is: ``--data`` if given, else ``$DEEPMOTION_DATA``, else the user's cache."""

from __future__ import annotations

import os
from pathlib import Path

from platformdirs import user_cache_dir

from deepmotion.errors import DeepMotionError

ENV_VAR = "DEEPMOTION_DATA"
# The help of every command's --data (light: the command line imports this module to show it).
DATA_HELP = (
    "scenes: EWAP folders, four-column files or folders of them (default: "
    f"${ENV_VAR}, else the user cache that 'deepmotion data download' fills)"
)


def default_data_dir() -> Path:
    """The folder ``deepmotion data download`` writes to by default."""
    return Path(user_cache_dir("deepmotion")) / "ewap"


def resolve_data(folders: list[str] | None) -> list[Path]:
    """The scene folders to use, or a clear error saying what was looked for."""
    if folders:
        from deepmotion.data.parsing import NOT_REGULAR  # numpy: not at --help time

        for folder in map(Path, folders):
            if folder.exists() and not (folder.is_dir() or folder.is_file()):
                raise DeepMotionError(
                    f"{NOT_REGULAR}; expected a scene folder in the EWAP layout, a four-column "
                    "text file or a folder of them",
                    file=folder,
                )
        return [Path(f) for f in folders]
    looked = []
    env = os.environ.get(ENV_VAR)
    if env:
        if Path(env).is_dir():
            return [Path(env)]
        looked.append(f"${ENV_VAR}={env} (not a folder)")
    else:
        looked.append(f"${ENV_VAR} (not set)")
    cache = default_data_dir()
    if cache.is_dir() and any(cache.iterdir()):
        return [cache]
    looked.append(f"{cache} (empty or missing)")
    raise DeepMotionError(
        "no data found; looked at " + ", ".join(looked) + ". Get the ETH BIWI sequences with "
        "'deepmotion data download', or pass --data PATH (a scene folder in the EWAP layout, a "
        "four-column file, or a folder of them)"
    )

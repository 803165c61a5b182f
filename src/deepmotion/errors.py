"""The one error type the project raises for bad input."""

from __future__ import annotations

from pathlib import Path


class DeepMotionError(Exception):
    """Bad input or a failed precondition, with a message that says how to fix it.

    ``file`` and ``line`` (1-based) name where the problem is, when there is such a place.
    The command-line interface prints the message of this error and exits non-zero,
    without a traceback.
    """

    def __init__(self, message: str, *, file: str | Path | None = None, line: int | None = None):
        self.file = None if file is None else str(file)
        self.line = line
        self.reason = message
        where = ""
        if self.file is not None:
            where = self.file if line is None else f"{self.file}, line {line}"
            where += ": "
        super().__init__(where + message)


class DeepMotionWarning(UserWarning):
    """Input that loads but is probably not what the user meant (e.g. a map that is all
    obstacle, or a scene where nobody moves). ``file`` and ``line`` as for
    :class:`DeepMotionError`; the command-line interface prints it as one line
    ``deepmotion: warning: ...``.
    """

    def __init__(self, message: str, *, file: str | Path | None = None, line: int | None = None):
        self.file = None if file is None else str(file)
        self.line = line
        self.reason = message
        where = ""
        if self.file is not None:
            where = self.file if line is None else f"{self.file}, line {line}"
            where += ": "
        super().__init__(where + message)
